"""The numbers of the second-order link statics a controller solves (docs/adr/0012).

Under `statics: second-order` a link is an inextensible elastica: the gauges read the moment on
its bent shape, which carries the axial force times the sag (beam-column), and the chord of the
bent link is shorter than its length. The controller reads each link's tip loads back from its
two strains on that shape (flexarm.runtime.second_order, runtime/c/second_order.c); what it
iterates are integrals along the link, here as linear operators on Chebyshev-Lobatto nodes
(flexarm.derive.beamgrid, with the controller's own node count: the shape is smooth, 10 nodes a
piece reach rounding on feng3's links where the plant uses 24).

Every link gets the same number of nodes N (the largest), so that C can hold them in fixed
arrays: a link with fewer is padded with nodes of zero weight at its tip (rows of Q there are
the full integral, columns zero, G = 1/EI = 0, gauge rows 0), which leaves every integral and
the tip values as they are.

Per link, s the arc length from the root, w = Q[-1] the integration weights:
    Q          (N, N)  cumulative integral from the root: (Q f)_k = int_0^{s_k} f
    tail_G     (N, N)  int_{s_k}^L G f:  (1 w^T - Q) diag(G)
    beyond     (N,)    int_{s_k}^L G: the link's own weight beyond each node
    flexibility (N,)   1 / EI at the nodes
    s          (N,)    the straight shape the iteration starts from
    gauge      (2, N)  strain per sagging moment on the nodes: (U / EI(H)) times the interpolation at gauge H
    length     the beam's length
"""
from __future__ import annotations

import numpy as np

from flexarm import tolerances as tol

KEYS = ("Q", "tail_G", "beyond", "flexibility", "s", "gauge", "length")


def _why_not(link, i: int) -> str:
    if link.EI is None:
        return f"link {i} has no EI (identified Z only)"
    if len(link.gauges) != 2:
        return f"link {i} has {len(link.gauges)} gauges, the link statics read two"
    return ""


def link_operators(link, nodes: int = tol.CONTROLLER_SECOND_ORDER_NODES) -> dict:
    """The operators of one link with EI and two gauges, unpadded."""
    from flexarm.derive.beamgrid import collocation
    c = collocation(link, nodes)
    w = c.Q[-1]
    tail = np.ones((len(w), 1)) * w[None, :] - c.Q
    return {"Q": c.Q, "tail_G": tail * c.G[None, :], "beyond": tail @ c.G,
            "flexibility": 1.0 / c.EI, "s": c.s, "gauge": c.gauge_factor[:, None] * c.gauge_rows,
            "length": c.length}


def _padded(op: dict, N: int) -> dict:
    m = len(op["s"])
    if m == N:
        return op
    Q = np.zeros((N, N))
    Q[:m, :m] = op["Q"]
    Q[m:, :m] = op["Q"][-1]
    tail = np.zeros((N, N))
    tail[:m, :m] = op["tail_G"]

    def vec(v, fill):
        return np.concatenate([v, np.full(N - m, fill)])
    gauge = np.zeros((2, N))
    gauge[:, :m] = op["gauge"]
    return {"Q": Q, "tail_G": tail, "beyond": vec(op["beyond"], 0.0),
            "flexibility": vec(op["flexibility"], 0.0), "s": vec(op["s"], op["length"]),
            "gauge": gauge, "length": op["length"]}


def arm_operators(arm, nodes: int = tol.CONTROLLER_SECOND_ORDER_NODES) -> dict:
    """{"nodes": N, "reason": "", and per key of KEYS one entry per link} when every link can
    be solved (EI, two gauges, N <= SECOND_ORDER_MAX_NODES); else {"nodes": 0, "reason": why}."""
    for i, link in enumerate(arm.links, 1):
        why = _why_not(link, i)
        if why:
            return {"nodes": 0, "reason": why}
    ops = [link_operators(k, nodes) for k in arm.links]
    N = max(len(op["s"]) for op in ops)
    if N > tol.SECOND_ORDER_MAX_NODES:
        return {"nodes": 0, "reason": f"a link needs {N} nodes ({nodes} per piece of its EI and weight "
                                      f"profiles), more than {tol.SECOND_ORDER_MAX_NODES}"}
    ops = [_padded(op, N) for op in ops]
    out = {"nodes": N, "reason": ""}
    for k in KEYS:
        out[k] = [np.asarray(op[k], dtype=float).tolist() for op in ops]
    return out
