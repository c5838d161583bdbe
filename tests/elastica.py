"""An exact planar elastica of a whole arm by shooting: the tests' independent second-order reference.

Nothing here comes from the plant: the arm is one inextensible Kirchhoff rod from the base to the
end-effector, integrated in the world frame with scipy's DOP853 along the arc length,

    p' = (cos psi, sin psi),   psi' = -M / EI(s),   M' = (p' x g) Wb(s),   Wb' = -G(s),

psi the world tangent angle, M the sagging (clockwise) bending moment, Wb the weight still beyond
s (gravity is uniform, so the internal force is Wb g whatever the shape). A joint turns psi by
its angle q_i and drops its lumped tip weight from Wb; the bending moment passes through it (the
joints are held). The one unknown, the moment at the base, is found by root finding so that the
moment at the end-effector is zero (the payload is a point force there, inside Wb).
Large rotations, the axial force on the bending and the foreshortening are all in the equations;
no small-deflection assumption is made anywhere.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

RTOL = ATOL = 1e-12


def _pieces(link):
    """(s0, s1, EI(s), G(s)) on every smooth piece, s from the link's root."""
    L = link.length
    cuts = sorted({0.0, L, *(L - sg.end for sg in link.EI.segments), *(L - sg.end for sg in link.weight.segments)})
    cuts = [c for c in cuts if 0.0 <= c <= L]
    out = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        mid = L - 0.5 * (a + b)                 # l of the piece's middle: its own segment
        ei_seg = next(sg for sg in link.EI.segments if sg.start <= mid <= sg.end)
        g_seg = next(sg for sg in link.weight.segments if sg.start <= mid <= sg.end)
        out.append((a, b, _fn(ei_seg, L), _fn(g_seg, L)))
    return out


def _fn(seg, L):
    import sympy as sp
    from flexarm.derive.expr import l
    f = sp.lambdify(l, seg.expr, "math")
    return lambda s: float(f(L - s))


def total_weight(link) -> float:
    return sum(quad(G, a, b, epsabs=0, epsrel=1e-13)[0] for a, b, _, G in _pieces(link))


class ArmElastica:
    """links: armfile.Link sequence (EI required); gravity a unit vector."""

    def __init__(self, links, gravity=(0.0, -1.0)):
        self.links = list(links)
        self.g = np.asarray(gravity, dtype=float)
        self.pieces = [_pieces(k) for k in self.links]
        self.own = [total_weight(k) for k in self.links]

    def _shoot(self, m0, q, payload, keep=False):
        gx, gy = self.g
        Wb = sum(self.own) + sum(k.tip_weight for k in self.links) + payload
        y = np.array([0.0, 0.0, q[0], m0, Wb])
        path, sols = [], []
        for i, (link, pieces) in enumerate(zip(self.links, self.pieces)):
            if i:
                y[2] += q[i]
            for a, b, EI, G in pieces:
                def rhs(s, u, EI=EI, G=G):
                    c, sn = math.cos(u[2]), math.sin(u[2])
                    return [c, sn, -u[3] / EI(s), (c * gy - sn * gx) * u[4], -G(s)]
                sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=RTOL, atol=ATOL, dense_output=keep)
                y = sol.y[:, -1].copy()
                sols.append((i, a, b, sol))
            y[4] -= link.tip_weight
            path.append(y.copy())
        return (y, path, sols) if keep else y[3]

    def solve(self, q, payload=0.0):
        """Joint angles q (rad) -> dict(pose=(x, y, phi), joints=[(x, y, psi, M) at each tip], m0)."""
        q = [float(v) for v in q]
        # the rigid arm's base moment brackets the root: deflections change it by a few per cent
        rigid = self._rigid_moment(q, payload)
        span = 0.3 * abs(rigid) + 1e-6
        lo, hi = rigid - span, rigid + span
        f_lo, f_hi = self._shoot(lo, q, payload), self._shoot(hi, q, payload)
        while f_lo * f_hi > 0:
            span *= 2
            lo, hi = rigid - span, rigid + span
            f_lo, f_hi = self._shoot(lo, q, payload), self._shoot(hi, q, payload)
        m0 = brentq(lambda m: self._shoot(m, q, payload), lo, hi, xtol=1e-14, rtol=1e-15, maxiter=200)
        y, path, sols = self._shoot(m0, q, payload, keep=True)
        return {"pose": np.array([y[0], y[1], y[2]]), "joints": [p[:4] for p in path], "m0": m0,
                "_sols": sols}

    def moment(self, result, link, l):
        """Sagging bending moment of a solved arm in link `link` (0-based) at l from its free end."""
        s = self.links[link].length - l
        for i, a, b, sol in result["_sols"]:
            if i == link and a <= s <= b:
                return float(sol.sol(s)[3])
        raise ValueError("no such section")

    def _rigid_moment(self, q, payload):
        """Sagging moment at the base of the undeflected arm (the shooting's first guess)."""
        p, psi, M = np.zeros(2), 0.0, 0.0
        for i, (link, pieces) in enumerate(zip(self.links, self.pieces)):
            psi += q[i]
            t = np.array([math.cos(psi), math.sin(psi)])
            for a, b, _, G in pieces:
                w = quad(G, a, b)[0]
                if w:
                    sm = quad(lambda s: G(s) * s, a, b)[0] / w
                    M += self._lever(p + sm * t) * w
            p = p + link.length * t
            M += self._lever(p) * link.tip_weight
        return M + self._lever(p) * payload

    def _lever(self, r):
        return -(r[0] * self.g[1] - r[1] * self.g[0])
