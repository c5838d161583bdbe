"""The effect library of the diagnosis and the model it perturbs.

A `Candidate` is one effect of the vocabulary (../shared/spec/diagnosis.md) at one place, with a
physical parameter in the spec's unit. The diagnosis never adds regression columns: a candidate's
value goes into the plant's `Physics` (flexarm.sim.plant), and the whole nominal model is
evaluated again, the equilibrium on the deflected geometry included.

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
from dataclasses import dataclass, replace

import numpy as np
import sympy as sp

from flexarm import conventions as cv
from flexarm.derive.armfile import Profile, Segment
from flexarm.sim.plant import Physics, Plant
from flexarm.sim.recording import RecordingError

JOINT_EFFECTS = ("joint_offset", "joint_compliance", "joint_backlash")
LINK_EFFECTS = ("link_length", "shear", "tip_weight")
# A stiffness standing in for "unknown, taken as rigid" on links identified by Z only.
_RIGID_EI = 1e30


@dataclass(frozen=True)
class Candidate:
    effect: str
    joint: int | None = None
    link: int | None = None
    gauge: int | None = None

    @property
    def label(self) -> str:
        where = []
        if self.joint:
            where.append(f"joint {self.joint}")
        if self.link:
            where.append(f"link {self.link}")
        if self.gauge:
            where.append(f"gauge {self.gauge}")
        return self.effect + (" at " + ", ".join(where) if where else "")

    def place(self) -> dict:
        return {k: v for k, v in (("joint", self.joint), ("link", self.link), ("gauge", self.gauge)) if v}


def unit(effect: str, units: dict) -> str:
    L, F = units.get("length", "length"), units.get("force", "force")
    return {"joint_offset": "deg", "joint_compliance": f"deg/({F}*{L})", "joint_backlash": "deg",
            "link_length": L, "gauge_gain": "fraction", "shear": f"1/{F}", "tip_weight": F,
            "gravity_tilt": "deg"}[effect]


def candidates(n: int, with_strain: bool) -> list[Candidate]:
    out = [Candidate(e, joint=j) for e in JOINT_EFFECTS for j in range(1, n + 1)]
    out += [Candidate(e, link=k) for e in LINK_EFFECTS for k in range(1, n + 1)]
    if with_strain:
        out += [Candidate("gauge_gain", link=k, gauge=g) for k in range(1, n + 1) for g in (1, 2)]
    out.append(Candidate("gravity_tilt"))
    return out


def with_values(physics: Physics, cands, values) -> Physics:
    """`physics` plus each candidate's value (spec units), as the plant's numbers (radians)."""
    arrays = {f: np.array(getattr(physics, f), dtype=float, copy=True)
              for f in ("joint_offset", "joint_compliance", "joint_backlash", "link_length",
                        "gauge_gain", "shear", "tip_weight")}
    tilt = physics.gravity_tilt
    for c, v in zip(cands, values):
        v = float(v)
        if c.effect == "gravity_tilt":
            tilt += math.radians(v)
        elif c.effect in JOINT_EFFECTS:
            arrays[c.effect][c.joint - 1] += math.radians(v)
        elif c.effect == "gauge_gain":
            arrays["gauge_gain"][c.link - 1, c.gauge - 1] += v
        else:
            arrays[c.effect][c.link - 1] += v
    return Physics(gravity_tilt=tilt, **arrays)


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

    def __init__(self, arm, rec, plant: Plant | None = None):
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
        self.moment = np.array([w.moment for w in self.plant.weights])
        self._check_in_range()

    def _check_in_range(self):
        """A row the nominal model cannot predict (a payload of 1e300 overflows the statics)
        would drop out of every residual unseen: refused here, by its line."""
        with np.errstate(all="ignore"):
            pose, strains, _ = self.predict(self.base)
        bad = ~np.all(np.isfinite(pose), axis=1) | ~np.all(np.isfinite(strains.reshape(self.rec.n, -1)), axis=1)
        if np.any(bad):
            i = int(np.argmax(bad))
            column = "payload" if self.payload_known and np.isfinite(self.rec.payload[i]) else None
            raise RecordingError(self.rec.path, int(self.rec.lines[i]), column,
                                 f"the model predicts no finite pose for this row (payload "
                                 f"{self.payload[i]:g}): the row is beyond the model's range")

    def blocks_layout(self) -> dict[str, int]:
        out = {"xy": 2}
        if self.rec.phi is not None:
            out["phi"] = 1
        if self.has_strain_channel:
            out["strain"] = 2 * int(self.gauged.sum())
        return out

    def state(self, physics: Physics):
        return self.plant.with_physics(physics).solve(self.rec.q, self.payload)

    def predict(self, physics: Physics):
        """(pose (N, 3), strain readings (N, n, 2), state)."""
        st = self.state(physics)
        if self.use_strain_path:
            e = self.rec.eps / (1.0 + physics.gauge_gain)
            Z = self.Z
            c = st.loads[..., 2]
            D = Z[:, 0] * e[..., 0] + Z[:, 1] * e[..., 1] + Z[:, 2] * c
            dth = Z[:, 3] * e[..., 0] + Z[:, 4] * e[..., 1] + Z[:, 5] * c
            # The gauges read bending only: the shear deflection comes from the loads.
            D = D + physics.shear * (st.loads[..., 0] * self.plant.model.lengths + c * self.moment)
            lengths = np.asarray(self.arm.lengths, dtype=float) + physics.link_length
            x, y, ph = cv.forward(st.q_true, D, dth, lengths)
            pose = np.stack([x, y, ph], axis=-1)
        else:
            pose = st.pose
        return pose, st.strains, st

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
        """Per-pose quantities a residual may follow (names as the report prints them)."""
        st = self.state(self.base if physics is None else physics)
        q = self.rec.q
        out = {}
        for j in range(self.n):
            out[f"q{j + 1}"] = np.degrees(q[:, j])
            out[f"tau_{j + 1}"] = st.tau[:, j]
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


def typical_scale(c: Candidate, model: RecordingModel, tau: np.ndarray, shear_int: np.ndarray) -> float:
    """A size of the effect that moves the data visibly (about 0.1 deg or 0.1 % of the arm)."""
    span = float(np.sum(model.arm.lengths))
    if c.effect in ("joint_offset", "joint_backlash", "gravity_tilt"):
        return 0.1
    if c.effect == "joint_compliance":
        m = float(np.max(np.abs(tau[:, c.joint - 1]))) if tau.size else 0.0
        return 0.1 / m if m > 0 else 0.0
    if c.effect == "link_length":
        return 1e-3 * span
    if c.effect == "gauge_gain":
        return 0.01
    if c.effect == "shear":
        m = float(np.max(np.abs(shear_int[:, c.link - 1])))
        return 1e-3 * span / m if m > 0 else 0.0
    if c.effect == "tip_weight":
        total = float(np.sum(model.plant.model.weight)) + float(np.mean(model.payload))
        return 0.02 * total if total > 0 else 0.02
    raise ValueError(c.effect)
