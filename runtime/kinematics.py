"""The generated kinematics of one arm behind one calling convention (no SymPy here).

`flexarm.generated.<name>.kinematics` gives `fk(q, D, T)` and `ik(x, y[, phi], D, T, branch)`;
two-link arms have no orientation argument. `Kinematics` hides that difference: poses are
always (x, y, phi) and a two-link arm ignores phi when solving.

An arm derived with effects (flexarm.derive.effects) takes its run-time inputs (`inputs`, e.g.
payload and a recording column such as temperature) as keywords of fk, ik, readings and joints;
its q are encoder angles. A nominal arm has no inputs, no readings correction (`has_effects`).
"""
from __future__ import annotations

import numpy as np

from flexarm.runtime import locate


class Unreachable(ValueError):
    """The target is outside the workspace for the given deflections."""


class NonFinite(ValueError):
    pass


class NoConvergence(ValueError):
    """An iteration stopped before its tolerance (kept for the status; no generated IK iterates)."""


class Kinematics:
    def __init__(self, module):
        self.module = module
        self.n = int(module.N_LINKS)
        self.lengths = tuple(float(v) for v in module.LENGTHS)
        self.orientation = self.n >= 3      # a pose has phi as a controlled coordinate
        self.inputs = tuple(getattr(module, "INPUTS", ()))
        self.has_effects = hasattr(module, "readings")
        self.readings_need_tau = bool(getattr(module, "READINGS_NEED_TAU", False))
        self.default_payload = float(getattr(module, "PAYLOAD", 0.0))

    def fk(self, q, D, T, **inputs) -> np.ndarray:
        """(x, y, phi), phi in (-pi, pi] as the generated fk wraps it (exactly: the C fk's bits)."""
        x, y, phi = self.module.fk(q, D, T, **inputs)
        return np.stack(np.broadcast_arrays(x, y, phi), axis=-1)

    def readings(self, q, strains, **inputs) -> np.ndarray:
        """The strains the Z constants take, from the gauges' readings (the arm's effects)."""
        if not self.has_effects:
            return np.asarray(strains, dtype=float)
        return self.module.readings(q, strains, **inputs)

    def joints(self, q, D, T, **inputs):
        """(q_true, tau) at encoder angles q: the arm's joint map and torques (nominal: q, None)."""
        if not self.has_effects:
            return np.asarray(q, dtype=float), None
        return self.module.joints(q, D, T, **inputs)

    def ik(self, pose, D, T, branch, seed=None, **inputs) -> np.ndarray:
        """seed: joint angles a redundant arm (4-6 links) stays near (its default otherwise);
        closed-form arms ignore it."""
        pose = np.asarray(pose, dtype=float)
        args = (pose[..., 0], pose[..., 1]) + ((pose[..., 2],) if self.orientation else ())
        if self.module.IK_METHOD == "closed-form":
            q, status = self.module.ik_batch(*args, D, T, branch, **inputs)
        else:
            q, status = self.module.ik_batch(*args, D, T, seed=seed, branch=branch, **inputs)
        status = np.asarray(status)
        if np.any(status == self.module.STATUS_NONFINITE):
            raise NonFinite("ik: non-finite input")
        if np.any(status == self.module.STATUS_NO_CONVERGENCE):
            raise NoConvergence("ik: not converged")
        if np.any(status == getattr(self.module, "STATUS_BAD_ARGUMENT", -1)):
            raise ValueError("ik: an angle input (phi, dth) beyond the generated IK's bound")
        if np.any(status != self.module.STATUS_OK):
            raise Unreachable("ik: target outside the workspace for these deflections")
        return q


def load(path_or_name, arm_sha256: str | None = None) -> Kinematics:
    """The generated kinematics of one arm, from wherever `flexarm derive` wrote them: its folder
    (`generated/my_arm`) or its name (./generated/<name>/, else flexarm.generated.<name>);
    see flexarm.runtime.locate (a folder of the file system only with an intact manifest, and
    given arm_sha256, derived from that arm file)."""
    return Kinematics(locate.import_part(path_or_name, "kinematics", arm_sha256))


derived = locate.derived          # every arm `load` finds by name
