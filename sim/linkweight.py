"""Weight integrals of one link that the beam model does not give, by Gauss-Legendre quadrature.

For the statics on the deflected geometry (flexarm.runtime.statics) a link's own weight needs
its total W_tot = integral G dl, its first moment about the root A = integral G (L - l) dl
(= W(L)), and C33 = integral W(l)^2 / EI(l) dl, which makes (C13, C23, C33) . (Ft, M0, c) the
weight-weighted sag integral G y dl. Profiles are piecewise smooth between their breakpoints,
so a fixed Gauss rule on every piece is exact to rounding for the polynomial profiles of the
thesis arms, and W(x) at each node is a second Gauss rule on [0, x].
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NODES = 40


@dataclass(frozen=True)
class LinkWeight:
    total: float
    moment: float          # A, about the root, along the link
    c33: float | None      # None when EI is unknown


def _pieces(link):
    cuts = {0.0, link.length, *(s.end for s in link.weight.segments)}
    if link.EI is not None:
        cuts |= {s.end for s in link.EI.segments}
    cuts = sorted(c for c in cuts if 0.0 <= c <= link.length)
    return list(zip(cuts[:-1], cuts[1:]))


def _rule(pieces):
    x0, w0 = np.polynomial.legendre.leggauss(NODES)
    xs, ws = [], []
    for a, b in pieces:
        xs.append(0.5 * (b - a) * x0 + 0.5 * (a + b))
        ws.append(0.5 * (b - a) * w0)
    return np.concatenate(xs), np.concatenate(ws)


def link_weight(link) -> LinkWeight:
    pieces = _pieces(link)
    x, w = _rule(pieces)
    G = np.asarray(link.weight(x), dtype=float)
    total = float(np.sum(w * G))
    moment = float(np.sum(w * G * (link.length - x)))
    if link.weight.is_zero or link.EI is None:
        return LinkWeight(total, moment, 0.0 if link.EI is not None else None)
    # W(x) = integral_0^x G(t) (x - t) dt, one Gauss rule over the pieces below every node.
    inner = []
    for xi in x:
        sub = [(a, min(b, xi)) for a, b in pieces if a < xi]
        t, wt = _rule(sub)
        inner.append((t, wt, xi))
    ts = np.concatenate([t for t, _, _ in inner])
    Gt = np.asarray(link.weight(ts), dtype=float)
    W = np.empty_like(x)
    k = 0
    for i, (t, wt, xi) in enumerate(inner):
        m = len(t)
        W[i] = np.sum(wt * Gt[k:k + m] * (xi - t))
        k += m
    EI = np.asarray(link.EI(x), dtype=float)
    return LinkWeight(total, moment, float(np.sum(w * W * W / EI)))
