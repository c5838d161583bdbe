"""The model of one recording: the plant of the arm file, perturbed by effect values.

`RecordingModel` predicts what a recording should have shown:
- pose: forward kinematics of the *true* joint angles (encoder + offset - yield - play) with
  the deflections from the recorded strains through Z (gains divided out, shear added, which the
  gauges cannot see) or, without strains, from the plant's weight model;
- strain: where the recording has gauges and the payload, the plant's gauge readings.
Residuals (measured - predicted) come back in blocks that share a noise level: `xy` (length),
`phi` (rad), `strain` (dimensionless).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import sympy as sp

from flexarm import conventions as cv
from flexarm.derive.armfile import Profile, Segment
from flexarm.errors import InputError, located
from flexarm.diagnose.recording import RecordingError, encoder_sigma
from flexarm.pose_variables import pose_variables
from flexarm.sim.plant import Physics, Plant, check_term_columns
from flexarm.vocabulary import shown

# A stiffness standing in for "unknown, taken as rigid" on links identified by Z only.
_RIGID_EI = 1e30
# The states of the last few Physics objects solved at the recorded angles (and the nominal one).
STATES_KEPT = 4
ENCODER_STEP = 1e-6             # rad: central differences of the pose in the encoder angles (error ~h^2)


def plant_arm(arm):
    """The arm as the plant can take it, and the links taken as rigid for want of EI."""
    rigid = [i + 1 for i, k in enumerate(arm.links) if k.EI is None]
    if not rigid:
        return arm, rigid
    links = tuple(replace(k, EI=Profile((Segment(0.0, k.length, repr(_RIGID_EI), sp.Float(_RIGID_EI)),)))
                  if k.EI is None else k for k in arm.links)
    return replace(arm, links=links), rigid


class RecordingModel:
    """The nominal model (the arm file and its own `effects`) of one recording."""

    def __init__(self, arm, rec, plant: Plant | None = None, checked: bool = False):
        self.arm, self.rec = arm, rec
        parm, self.rigid_links = plant_arm(arm)
        self.plant = plant if plant is not None else Plant(parm)
        self.base = self.plant.physics
        n = len(arm.links)
        self.n = n
        self.payload_known = rec.payload is not None
        pay = np.full(rec.n, float(arm.payload))
        if rec.payload is not None:
            pay = np.where(np.isfinite(rec.payload), rec.payload, pay)
        self.payload = pay
        self.use_strain_path = rec.has_strain
        if self.use_strain_path:
            self.Z = np.array([b.Z for b in self.plant.beams], dtype=float)      # (n, 6)
        self.strain_rows = (np.isfinite(rec.payload) if rec.payload is not None else np.zeros(rec.n, bool))
        self.gauged = np.array(self.plant.has_gauges, dtype=bool)
        self.has_strain_channel = bool(rec.has_strain and np.any(self.strain_rows) and np.any(self.gauged))
        self.moment = np.array([b.moment for b in self.plant.beams])
        # What terms may use besides q, tau, phi and payload: the recording order, the history
        # it gives (dir1..dirn, from the whole recording: a held-out fold keeps its rows') and
        # the extra columns.
        self.term_values = {"sample": rec.sample, **rec.history, **rec.extra}
        self._states = {}
        if not checked:
            check_term_columns(arm.terms, set(rec.extra), f"recording {rec.path}", arm.path or arm.name)
            self._check_in_range()

    def subset(self, rows) -> "RecordingModel":
        """The model of some of the poses (held-out folds): the whole recording was checked already,
        so its rows are not solved again for the check."""
        return RecordingModel(self.arm, self.rec.subset(rows), plant=self.plant, checked=True)

    def _check_in_range(self):
        """A row the nominal model cannot predict (a payload of 1e300 overflows the statics)
        would drop out of every residual unseen: refused here, by its line."""
        with np.errstate(all="ignore"):
            pose, strains, _ = self.predict(self.base)
        bad = ~np.all(np.isfinite(pose), axis=1)
        if self.has_strain_channel:        # only gauged links have modelled readings
            bad |= ~np.all(np.isfinite(strains[:, self.gauged, :].reshape(self.rec.n, -1)), axis=1)
        if np.any(bad):
            i = int(np.argmax(bad))
            self._refuse_a_term_not_finite_on(i)
            column = "payload" if self.payload_known and np.isfinite(self.rec.payload[i]) else None
            raise RecordingError(self.rec.path, int(self.rec.lines[i]), column,
                                 f"the model predicts no finite pose for this row (payload "
                                 f"{self.payload[i]:g}): the row is beyond the model's range")

    def _refuse_a_term_not_finite_on(self, i: int):
        """A term of the arm file that has no finite value on row i (`1/(sample-1)` on sample
        1) is the reason the row cannot be predicted: named with its place in the arm file."""
        values = pose_variables(np.degrees(self.rec.q[i:i + 1]), tau=np.zeros((1, self.n)),
                                payload=self.payload[i:i + 1],
                                columns={k: np.asarray(v, dtype=float)[i:i + 1] for k, v in self.term_values.items()})
        for t in self.arm.terms:
            if not np.all(np.isfinite(t(values))):
                raise InputError(located(self.arm.path or self.arm.name, t.line, f"{t.where}.expression",
                                         f"{t.expression!r} has no finite value on {self.rec.path} "
                                         f"line {int(self.rec.lines[i])}"))

    def blocks_layout(self) -> dict[str, int]:
        out = {"xy": 2}
        if self.rec.phi is not None:
            out["phi"] = 1
        if self.has_strain_channel:
            out["strain"] = 2 * int(self.gauged.sum())
        return out

    def state(self, physics: Physics, q=None):
        """The plant's equilibrium at the recorded encoder angles (or at `q`, (N, n) rad).

        At the recorded angles, the state of the same Physics object is solved once: a search
        asks for the nominal one and for a fit's several times (its arrays are read-only)."""
        if q is not None:
            return self.plant.with_physics(physics).solve(q, self.payload, self.term_values)
        hit = self._states.get(id(physics))
        if hit is not None and hit[0] is physics:
            return hit[1]
        st = self.plant.with_physics(physics).solve(self.rec.q, self.payload, self.term_values)
        for v in vars(st).values():
            if isinstance(v, np.ndarray):
                v.flags.writeable = False
        if len(self._states) >= STATES_KEPT:
            # one step each (the list, the pop): the fits of a search that take turns
            # (flexarm.sim.lockstep) share this model
            old = [k for k, v in list(self._states.items()) if v[0] is not self.base]
            self._states.pop(old[0] if old else None, None)
        self._states[id(physics)] = (physics, st)      # the Physics kept: its id is not reused
        return st

    def predict(self, physics: Physics, q=None):
        """(pose (N, 3), strain readings (N, n, 2), state); `q` in place of the recorded angles."""
        st = self.state(physics, q)
        if self.use_strain_path:
            e = (self.rec.eps - st.gauge_offset) / (1.0 + physics.gauge_gain)
            Z = self.Z
            c = st.loads[..., 2]
            D = Z[:, 0] * e[..., 0] + Z[:, 1] * e[..., 1] + Z[:, 2] * c
            dth = Z[:, 3] * e[..., 0] + Z[:, 4] * e[..., 1] + Z[:, 5] * c
            # The gauges read bending only: the shear deflection comes from the loads.
            D = D + physics.shear * (st.loads[..., 0] * self.plant.model.lengths + c * self.moment)
            x, y, ph = cv.forward(st.q_true, D, dth, st.lengths)
            pose = np.stack([x, y, ph], axis=-1)
        else:
            pose = st.pose
        return pose, st.strains, st

    def encoder_covariance(self, physics: Physics) -> dict[str, np.ndarray] | None:
        """What the declared encoder noise (`q`, `q2` of the noise line) adds to the noise of the
        predicted pose: {"xy": (N, 2, 2), "phi": (N,)} variances, carried through the kinematics
        and through the deflections the angles change (the weights' share c = g . n moves with
        them), by central differences of the prediction; None when no encoder noise is declared."""
        sq = encoder_sigma(self.rec.noise, self.n)
        if not np.any(sq > 0):
            return None
        N = self.rec.n
        xy, ph = np.zeros((N, 2, 2)), np.zeros(N)
        for j in np.flatnonzero(sq > 0):
            h = np.zeros(self.n)
            h[j] = ENCODER_STEP
            up, _, _ = self.predict(physics, self.rec.q + h)
            down, _, _ = self.predict(physics, self.rec.q - h)
            d = (up - down) / (2.0 * ENCODER_STEP)                 # (N, 3) per rad of joint j
            xy += sq[j] ** 2 * d[:, :2, None] * d[:, None, :2]
            ph += sq[j] ** 2 * d[:, 2] ** 2
        return {"xy": xy, "phi": ph}

    def residuals(self, physics: Physics) -> dict[str, np.ndarray]:
        """Measured - predicted, per block; each block is (N, m) with one row per pose."""
        pose, strains, _ = self.predict(physics)
        rec = self.rec
        out = {"xy": np.stack([rec.x - pose[:, 0], rec.y - pose[:, 1]], axis=1)}
        if rec.phi is not None:
            d = rec.phi - pose[:, 2]
            out["phi"] = ((d + math.pi) % (2 * math.pi) - math.pi)[:, None]
        if self.has_strain_channel:
            r = (rec.eps - strains)[:, self.gauged, :].reshape(rec.n, -1)
            r[~self.strain_rows] = np.nan
            out["strain"] = r
        return out

    def variables(self, physics: Physics | None = None) -> dict[str, np.ndarray]:
        """Per-pose quantities a residual may follow, named as the report prints them
        (flexarm.vocabulary.shown): the joint angles and torques of the term variables' table,
        the links' angles with their deflections, the shear integrals, the modelled strains,
        payload (when recorded), recording order and reach."""
        st = self.state(self.base if physics is None else physics)
        table = pose_variables(np.degrees(self.rec.q), tau=st.tau, phi=False)
        out = {shown(k): v for k, v in table.items()}
        phi = cv.root_angles(st.q_true, st.dth)
        for i in range(self.n):
            out[f"link {i + 1} angle"] = np.degrees(phi[:, i])
            out[f"shear integral {i + 1}"] = st.loads[:, i, 0] * self.plant.model.lengths[i] + st.loads[:, i, 2] * self.moment[i]
        # Strains and reach as the model predicts them: the measured ones carry the very noise
        # of the residuals, and a residual always "follows" its own noise.
        if self.rec.has_strain:
            for i in range(self.n):
                if self.gauged[i]:
                    for g in range(2):
                        out[f"eps{i + 1}_{g + 1}"] = st.strains[:, i, g] * 1e6
        if self.payload_known:
            out["payload"] = self.payload
        out["sample"] = self.rec.sample
        out["reach"] = np.hypot(st.pose[:, 0], st.pose[:, 1])
        return out
