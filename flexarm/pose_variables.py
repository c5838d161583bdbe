"""The per-pose variables of the term grammar, in one table with one naming scheme.

A term (arm-file spec *Terms*, docs/adr/0016) is a function of q1..qn (deg, the encoder angles),
tau1..taun (the joint torques), phi1..phin (deg, the links' absolute orientation from the encoder
angles), dir1..dirn (the side each joint came from), `payload`, `sample` and the recording's own
columns. The plant evaluates terms on this table (flexarm.sim.plant), and the diagnosis builds
its dictionary of terms, the values it evaluates them on, the variables its structure test
smooths over and those a residual may follow from it (flexarm.diagnose: dictionary,
open_search, model), so a variable is computed and spelled one way everywhere: by
`flexarm.vocabulary.TERM_VARIABLES` (`TermVariable.name`; reports print it by
`flexarm.vocabulary.shown`, a torque as conventions.md's tau_j).
"""
from __future__ import annotations

import numpy as np

from flexarm.conventions import absolute_angles_deg
from flexarm.vocabulary import TERM_VARIABLES

Q, TAU, PHI, DIR = (TERM_VARIABLES[p] for p in ("q", "tau", "phi", "dir"))


def pose_variables(q_deg, *, tau=None, phi: bool = True, history: dict | None = None, payload=None,
                   sample=None, columns: dict | None = None) -> dict[str, np.ndarray]:
    """Per pose, by name: q (always), tau (given: (..., n)), phi (unless `phi` is False), dir
    (`history`: dir{j} -> values), payload, sample, then `columns` (which replace a variable of
    the same name, `sample` or a `dir{j}` say), in that order; every value given is broadcast to
    the poses' shape, `q_deg`'s without its last axis (n joints)."""
    q_deg = np.asarray(q_deg, dtype=float)
    lead, n = q_deg.shape[:-1], q_deg.shape[-1]

    def each(v):
        return np.broadcast_to(np.asarray(v, dtype=float), lead)

    out = {Q.name(j + 1): q_deg[..., j] for j in range(n)}
    if tau is not None:
        out.update(torques(np.asarray(tau, dtype=float)))
    if phi:
        angles = absolute_angles_deg(q_deg)
        out.update({PHI.name(j + 1): angles[..., j] for j in range(n)})
    for j in range(n) if history else ():
        if DIR.name(j + 1) in history:
            out[DIR.name(j + 1)] = each(history[DIR.name(j + 1)])
    if payload is not None:
        out["payload"] = each(payload)
    if sample is not None:
        out["sample"] = each(sample)
    for k, v in (columns or {}).items():
        out[k] = each(v)
    return out


def torques(tau) -> dict[str, np.ndarray]:
    """tau1..taun of the joint torques (..., n): the table's torques alone, which the plant puts
    in while its equilibrium iterates."""
    return {TAU.name(j + 1): tau[..., j] for j in range(tau.shape[-1])}


def joint_angles(values: dict) -> list[str]:
    """The names of the joint angles among `values` (q1..qn), in the table's order."""
    return [k for k in values if k.startswith(Q.prefix) and k[len(Q.prefix):].isdigit()]
