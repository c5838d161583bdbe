"""The one status enumeration of flexarm's kinematics and controller, in Python and in C.

The generated kinematics (every backend: `<NAME>_<status>` in <name>.h, `STATUS_<status>` in
kinematics.py, the CasADi status output) print their subset from `KINEMATICS` below; the Python
controller's `Status` is this enum; runtime/c/controller.h's `fa_status` carries the same values
(tests/test_c_controller.py compiles it beside every generated header and checks each name).
So a status means one thing everywhere, and the C controller passes the kinematics' codes on by
name, not by a number of its own.
"""
from __future__ import annotations

import enum


class Status(enum.IntEnum):
    CONVERGED = 0            # controller: the pose is within the tolerance
    OK = 0                   # kinematics: solved (the same code: nothing failed)
    MOVE = 1                 # controller: a new joint command was issued; sense and step again
    UNREACHABLE = 2          # the target is outside the workspace for these deflections
    NONFINITE = 3            # NaN or inf in an input, or a result overflowed
    NO_CONVERGENCE = 4       # an iteration ran out (the loop's commands, a numeric IK)
    BAD_ARGUMENT = 5         # a branch not +1/-1, n outside 1..FA_MAX_LINKS, a missing function


# What the generated kinematics can return, in the order their headers list them.
KINEMATICS = ("OK", "UNREACHABLE", "NONFINITE", "NO_CONVERGENCE", "BAD_ARGUMENT")


def kinematics_codes() -> dict[str, int]:
    return {name: int(Status[name]) for name in KINEMATICS}
