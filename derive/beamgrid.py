"""Chebyshev collocation of one link: the numbers of its second-order (large-rotation) statics.

The linear model (flexarm.derive.beam) needs only the Castigliano integrals of M(l)^2 / EI(l).
Under `statics: second-order` the moment at a section also carries the loads' lever arms on the
link's own deflected shape (the axial force times the sag: beam-column), and the chord of the
bent link is shorter than L. Both are integrals along the link of the tangent angle theta(s),
which is itself the integral of M / EI. flexarm.runtime.statics iterates them on the nodes built
here; this module only makes the nodes and the linear operators (plain numbers, no SymPy at
run time).

Nodes: s is the arc length from the root (s = L - l, l the thesis' distance from the free end).
Every piece between two breakpoints of EI(l) or G(l) gets Chebyshev-Lobatto nodes, so a step of
EI is two nodes at one s with the two values; on a smooth piece the cumulative integral of the
interpolating polynomial converges spectrally (exact for polynomials of degree < NODES).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from numpy.polynomial import chebyshev as C

from flexarm import tolerances as tol
from flexarm.derive.expr import l


@dataclass(frozen=True)
class Collocation:
    """One link on its nodes (length and force units of the arm file)."""
    length: float               # the beam's length (its kinematic length may differ by an effect)
    s: np.ndarray               # (N,) arc length from the root, nondecreasing (steps repeat a node)
    Q: np.ndarray               # (N, N) cumulative integral from the root: (Q f)_k = int_0^{s_k} f
    EI: np.ndarray              # (N,) bending stiffness at the nodes (the piece's own value at a step)
    G: np.ndarray               # (N,) weight per length at the nodes
    gauge_rows: np.ndarray      # (g, N) interpolation of a smooth nodal function at each gauge
    gauge_factor: np.ndarray    # (g,) U / EI(H): strain per sagging moment at the gauge


def _lobatto(m):
    """Chebyshev-Lobatto points on [-1, 1] (ascending) and the cumulative integral matrix."""
    x = -np.cos(np.pi * np.arange(m) / (m - 1))
    V = C.chebvander(x, m - 1)                                   # V[k, j] = T_j(x_k)
    Vint = np.column_stack([C.chebval(x, C.chebint(np.eye(m)[j], lbnd=-1.0)) for j in range(m)])
    Vinv = np.linalg.inv(V)
    return x, Vint @ Vinv, Vinv


def _segment_function(profile, a_l, b_l):
    """The numeric function of the profile's segment that covers the l-interval (a_l, b_l)."""
    mid = 0.5 * (a_l + b_l)
    for seg in profile.segments:
        if seg.start <= mid <= seg.end:
            f = sp.lambdify(l, seg.expr, "numpy")
            return lambda v: np.broadcast_to(np.asarray(f(v), dtype=float), np.shape(v)).astype(float)
    raise ValueError("profile does not cover the link")


def collocation(link, nodes: int = tol.SECOND_ORDER_NODES) -> Collocation:
    """Nodes and operators of one `armfile.Link` with EI (gauges optional)."""
    if link.EI is None:
        raise ValueError("second-order statics need the link's EI")
    L = float(link.length)
    cuts_l = sorted({0.0, L, *(sg.end for sg in link.EI.segments), *(sg.end for sg in link.weight.segments)})
    cuts_l = [c for c in cuts_l if 0.0 <= c <= L]
    cuts_s = sorted({L - c for c in cuts_l})
    pieces = list(zip(cuts_s[:-1], cuts_s[1:]))
    x, Qref, Vinv = _lobatto(nodes)
    P, m = len(pieces), nodes
    N = P * m
    s = np.empty(N)
    Q = np.zeros((N, N))
    EI = np.empty(N)
    G = np.empty(N)
    done = np.zeros(N)                                           # integral weights of the pieces so far
    for p, (a, b) in enumerate(pieces):
        h = 0.5 * (b - a)
        sl = slice(p * m, (p + 1) * m)
        s[sl] = a + h * (x + 1.0)
        Q[sl, :] = done[None, :]
        Q[sl, sl] = h * Qref
        done = Q[(p + 1) * m - 1].copy()
        lvals = L - s[sl]
        EI[sl] = _segment_function(link.EI, L - b, L - a)(lvals)
        G[sl] = _segment_function(link.weight, L - b, L - a)(lvals)
    rows, factor = [], []
    for g in link.gauges:
        sg = L - g.at
        p = next(k for k, (a, b) in enumerate(pieces) if a <= sg <= b)
        a, b = pieces[p]
        xg = (2.0 * sg - a - b) / (b - a)
        row = np.zeros(N)
        row[p * m:(p + 1) * m] = C.chebvander(np.array([xg]), m - 1)[0] @ Vinv
        rows.append(row)
        ei = float(_segment_function(link.EI, L - b, L - a)(np.array(g.at)))
        factor.append(g.offset / ei)
    return Collocation(L, s, Q, EI, G, np.array(rows).reshape(len(rows), N), np.array(factor, dtype=float))
