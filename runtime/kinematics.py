"""The generated kinematics of one arm behind one calling convention (no SymPy here).

`flexarm.generated.<name>.kinematics` gives `fk(q, D, T)` and `ik(x, y[, phi], D, T, branch)`;
two-link arms have no orientation argument. `Kinematics` hides that difference: poses are
always (x, y, phi) and a two-link arm ignores phi when solving.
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

    def fk(self, q, D, T) -> np.ndarray:
        x, y, phi = self.module.fk(q, D, T)
        return np.stack([x, y, phi], axis=-1)

    def ik(self, pose, D, T, branch, seed=None) -> np.ndarray:
        """seed: joint angles a redundant arm (4-6 links) stays near (its default otherwise);
        closed-form arms ignore it."""
        pose = np.asarray(pose, dtype=float)
        args = (pose[..., 0], pose[..., 1]) + ((pose[..., 2],) if self.orientation else ())
        if self.module.IK_METHOD == "closed-form":
            q, status = self.module.ik_batch(*args, D, T, branch)
        else:
            q, status = self.module.ik_batch(*args, D, T, seed=seed, branch=branch)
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
