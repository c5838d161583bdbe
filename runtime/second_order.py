"""Second-order compensation: the controller of an arm whose statics is `second-order`.

The linear controller (flexarm.runtime.controller) reads each link's deflections from its two
strains through the Castigliano Z constants and puts them on chords of the link's length. An
elastica link differs twice: the gauges read the moment on the bent shape, which carries the
axial force times the sag (beam-column), and the bent chord is shorter than the link. On feng3
that leaves 2.8e-3 in at 10 lbf and 1.0e-2 in at 20 lbf. Here each link's statics is solved from
its strains instead (docs/adr/0012): per link, on its nodes (flexarm.derive.link_statics),

    M(s) = Ft (x_L - x) - Fa (y_L - y) + M0 + c int_s^L G (x(r) - x) dr - a int_s^L G (y(r) - y) dr
    theta = int_0^s M / EI,   x = int_0^s cos theta,   y = int_0^s sin theta,

the plant's elastica (flexarm.runtime.statics) read backwards: the two gauges fix the
transverse tip force Ft and the tip moment M0 on the current shape (a 2x2 solve), the new shape
follows, and so on to a fixed point. The axial tip force Fa = (P + K_i) a_i is the weight beyond
the tip (K_i known, P the payload) along the link; P is the least-squares payload of all links'
Ft = (P + K_i) c_i, so a link near vertical (c_i ~ 0, where its own Ft says nothing of the
weight) still gets its axial force. The links are solved from the base out (a link's root angle
needs the tip rotations before it), all in one fixed point with P.

Then D = y_L, dth = theta_L and the shortening L - x_L of every link. The generated kinematics
keep chords of length L, so the pose is FK(q, D, dth) - sum_i short_i t_i, and the command is
IK(target + sum_i short_i t_i, D, dth) with the tangents t_i at the measured angles: the same
stand-in of the current deflections for those at the command as in the thesis' loop, exact at
convergence (command = measured angles).

runtime/c/second_order.c is the same in C99 (tests drive both with the same strains).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexarm import tolerances as tol
from flexarm.errors import InputError
from flexarm.runtime.controller import Controller, Status, Step


@dataclass(frozen=True)
class LinkState:
    """The link statics read from one set of strains (one entry per link)."""
    D: np.ndarray
    dth: np.ndarray
    shortening: np.ndarray       # L - chord of each bent link
    phi: np.ndarray              # root angles
    payload: float               # least-squares payload behind the axial forces
    passes: int
    converged: bool

    def shift(self) -> np.ndarray:
        """sum_i short_i t_i: what chords of length L overshoot the bent ones by (x, y)."""
        return np.array([float(np.sum(self.shortening * np.cos(self.phi))),
                         float(np.sum(self.shortening * np.sin(self.phi)))])


@dataclass(frozen=True)
class LinkStatics:
    """The numbers of SECOND_ORDER in generated/<name>/params.py, as arrays (n links, N nodes)."""
    Q: np.ndarray                # (n, N, N)
    tail_G: np.ndarray           # (n, N, N)
    beyond: np.ndarray           # (n, N)
    flexibility: np.ndarray      # (n, N)
    s: np.ndarray                # (n, N)
    gauge: np.ndarray            # (n, 2, N)
    length: np.ndarray           # (n,) beam lengths
    beyond_tip: np.ndarray       # (n,) weight beyond each tip, payload not included
    gravity: np.ndarray          # (2,)
    payload: float               # where the payload estimate starts (the arm file's)
    max_passes: int = tol.SECOND_ORDER_LINK_MAX_PASSES
    tolerance: float = tol.SECOND_ORDER_LINK_TOLERANCE

    @property
    def n(self) -> int:
        return len(self.length)

    @classmethod
    def from_params(cls, params) -> "LinkStatics":
        so = params.second_order
        if not so or not so.get("nodes"):
            why = (so or {}).get("reason") or "its params carry no second-order link statics (derived before them)"
            raise InputError(f"arm {params.name}: no second-order controller: {why}")
        arr = {k: np.array(so[k], dtype=float) for k in
               ("Q", "tail_G", "beyond", "flexibility", "s", "gauge", "length")}
        own = np.asarray(params.weight, dtype=float) + np.asarray(params.tip_weight, dtype=float)
        # K_i = tip weight of link i + everything of the links after it
        beyond_tip = np.asarray(params.tip_weight, dtype=float) + (np.cumsum(own[::-1])[::-1] - own)
        return cls(**arr, beyond_tip=beyond_tip, gravity=np.asarray(params.gravity, dtype=float),
                   payload=float(params.payload))

    def solve(self, q, strains) -> LinkState:
        q = np.asarray(q, dtype=float)
        strains = np.asarray(strains, dtype=float)
        n, g0, g1 = self.n, float(self.gravity[0]), float(self.gravity[1])
        x = [self.s[i].copy() for i in range(n)]
        y = [np.zeros_like(self.s[i]) for i in range(n)]
        rows = self.gauge.sum(axis=-1)                       # (n, 2): gauge . 1, the M0 column
        D, dth, short, phis = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        P = self.payload
        scale = max(1.0, float(np.sum(self.length)))
        change = math.inf
        p = 0
        for p in range(1, self.max_passes + 1):
            phi, change, num, den = 0.0, 0.0, 0.0, 0.0
            for i in range(n):
                phi += q[i] - (dth[i - 1] if i else 0.0)
                sn, cs = math.sin(phi), math.cos(phi)
                c = g0 * sn - g1 * cs                        # g . n
                a = g0 * cs + g1 * sn                        # g . t, tension > 0
                Fa = (P + self.beyond_tip[i]) * a
                xi, yi, Bg = x[i], y[i], self.beyond[i]
                mF = xi[-1] - xi
                rest = (-Fa * (yi[-1] - yi) + c * (self.tail_G[i] @ xi - xi * Bg)
                        - a * (self.tail_G[i] @ yi - yi * Bg))
                u = self.gauge[i]
                A11, A21 = float(u[0] @ mF), float(u[1] @ mF)
                A12, A22 = float(rows[i, 0]), float(rows[i, 1])
                r1 = float(strains[i, 0] - u[0] @ rest)
                r2 = float(strains[i, 1] - u[1] @ rest)
                det = A11 * A22 - A12 * A21
                Ft = (r1 * A22 - A12 * r2) / det
                M0 = (A11 * r2 - A21 * r1) / det
                th = self.Q[i] @ ((Ft * mF + M0 + rest) * self.flexibility[i])
                if not np.all(np.abs(th) <= tol.SECOND_ORDER_MAX_ROTATION):   # C: before any sine
                    bad = np.full(n, np.nan) if not np.all(np.isfinite(th)) else D
                    return LinkState(bad, dth, short, phis, float(P), p, False)
                x[i] = self.Q[i] @ np.cos(th)
                y[i] = self.Q[i] @ np.sin(th)
                d_new, t_new, s_new = float(y[i][-1]), float(th[-1]), float(self.length[i] - x[i][-1])
                change = max(change, abs(d_new - D[i]), abs(s_new - short[i]),
                             self.length[i] * abs(t_new - dth[i]))
                D[i], dth[i], short[i], phis[i] = d_new, t_new, s_new, phi
                num += c * (Ft - self.beyond_tip[i] * c)
                den += c * c
            if den >= tol.SECOND_ORDER_PAYLOAD_MIN_C2:
                P = num / den
            if not change > self.tolerance * scale:          # NaN falls through to the check below
                break
        converged = bool(change <= self.tolerance * scale)
        return LinkState(D, dth, short, phis, float(P), p, converged)


class SecondOrderController(Controller):
    """Fig. 13 with the link statics above in place of the Z constants: the linear Controller's
    step and loop (statuses, iteration count), its `read` of the strains replaced. `last`: the
    LinkState of the last step (shortenings, payload estimate, passes)."""

    def __init__(self, kinematics, links: LinkStatics, branch=-1, **kw):
        """`kw`: the linear Controller's (tolerance, max_iterations)."""
        if links.n != kinematics.n:
            raise ValueError(f"link statics of {links.n} links for an arm of {kinematics.n}")
        super().__init__(kinematics, np.zeros((kinematics.n, 6)), tuple(links.gravity), branch=branch, **kw)
        self.links = links
        self.last = None

    @classmethod
    def from_params(cls, kinematics, params, predictive: bool = False, **kw) -> "SecondOrderController":
        if predictive:
            raise InputError(f"arm {params.name}: the predictive variant models linear statics only; "
                             f"the second-order controller reads each step's link statics from the strains")
        kw.pop("statics", None)
        kw.setdefault("tolerance", params.tolerance)
        return cls(kinematics, LinkStatics.from_params(params), **kw)

    def read(self, q_meas, strains):
        with np.errstate(all="ignore"):
            st = (self._effects_links(q_meas, strains) if self.kin.has_effects
                  else self.links.solve(q_meas, strains))
        self.last = st
        if not (np.all(np.isfinite(st.D)) and np.all(np.isfinite(st.dth)) and np.all(np.isfinite(st.shortening))):
            nan = np.full(self.kin.n, np.nan)
            return Step(Status.NONFINITE, q_meas, math.nan, np.full(3, np.nan), nan, nan)
        if not st.converged:            # strains no equilibrium of the links answers (beyond buckling)
            return Step(Status.NO_CONVERGENCE, q_meas, math.nan, np.full(3, np.nan), st.D, st.dth)
        return st.D, st.dth, st.shift()

    def _effects_links(self, q_meas, strains) -> LinkState:
        """The link statics of an arm with effects: the readings' terms and gains come off first,
        and the links hang at the true joint angles, which depend on the torques and so on the
        deflections (Controller._effects_fixed_point). C: effects_links in second_order.c."""
        return self._effects_fixed_point(q_meas, strains, self._inputs(), self.links.solve)
