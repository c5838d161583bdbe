"""Quasi-static equilibrium of a planar arm under gravity, solved on the deflected geometry.

The one implementation of the arm's statics (docs/adr/0003-plant-statics-and-controller.md). The plant
(flexarm.sim.plant) builds a `StaticModel` from an arm file and the effect vocabulary and calls
`equilibrium`; the predictive controller calls it with the nominal model of the arm's generated
params (flexarm.runtime.params.Params.static_model) and an estimated payload. Both take the
beam's numbers (compliance, own weight, C33) from flexarm.derive.beam. Plain numpy, no sympy: numbers in, numbers out, vectorised over poses.

Per link i (conventions.md): root angle phi_i, normal n_i, c_i = g . n_i. Everything beyond the
tip of link i (links i+1.., lumped weights, the payload) loads that tip with the transverse force
Ft_i = W_beyond * c_i and the sagging moment M0_i = -((R - W_beyond P_i) x g), R the first
moment of those weights about the origin and P_i the tip. The deflections are linear in
(Ft, M0, c) through the link's compliance; the lever arms depend on the deflections, so the two
are iterated to a fixed point (a contraction: deflections are a small share of the lengths).

A link's own weight is placed on its deflected shape: its first moment is
W_j * root_j + A_j * t_j + B_j * n_j, with A_j = integral G (L - l) dl and
B_j = integral G(l) y(l) dl, the weight-weighted sag. B_j is the displacement work-conjugate to
the self-weight share c (Maxwell-Betti), so B_j = (C13, C23, C33) . (Ft, M0, c) with
C33 = integral W(l)^2 / EI dl; `cw` below holds that row.

Second order (`StaticModel.grids` set, the arm file's `statics: second-order`): each link is an
inextensible elastica on its collocation nodes (flexarm.derive.beamgrid). In the link's root
frame (t, n), with theta(s) the clockwise tangent angle at arc length s from the root,

    x(s) = int_0^s cos theta,  y(s) = int_0^s sin theta,  theta(s) = int_0^s M / EI,
    M(s) = (x_L - x) Ft - (y_L - y) Fa + M0 + int_s^L G(r) [(x(r) - x) c - (y(r) - y) a] dr,

M the sagging moment, Fa = W_beyond * a the axial tip force, a = g . t (tension > 0): the axial
term is the beam-column effect, x_L < L the foreshortened chord. Each pass of the fixed point
below takes one pass of this iteration too, so both converge together. The link's own weight
sits on the same shape (its first moment int G (x t + y n) ds), and the gauges read the
moment there: eps = U M(H) / EI(H).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from flexarm import conventions as cv
from flexarm import tolerances as tol


@dataclass(frozen=True)
class StaticModel:
    """Numbers of the statics of an n-link arm (length, force units of the arm file; rad)."""
    lengths: np.ndarray          # (n,) kinematic lengths
    gravity: np.ndarray          # (2,) unit direction
    compliance: np.ndarray       # (n, 2, 3): rows (D, dth), columns (Ft, M0, c)
    cw: np.ndarray               # (n, 3): B = cw . (Ft, M0, c), the self-weight's sag moment
    weight: np.ndarray           # (n,) a link's own total weight
    moment: np.ndarray           # (n,) A: its first moment about the root along the link
    tip_weight: np.ndarray       # (n,) lumped weight at each tip (payload not included)
    shear: np.ndarray = None     # (n,) 1/(kappa G A): extra D = shear * integral V dl
    joint_offset: np.ndarray = None       # (n,) rad: true angle = encoder + offset
    joint_compliance: np.ndarray = None   # (n,) rad per torque, yields clockwise under tau > 0
    joint_backlash: np.ndarray = None     # (n,) rad total play
    # Corrections that vary from pose to pose (terms of the arm file or of the diagnosis): each a
    # function of the joint torques (..., n) giving (..., n), iterated with the equilibrium.
    joint_term: object = None             # rad added to the true joint angle
    length_term: object = None            # added to the kinematic lengths
    grids: tuple = None          # (n,) LinkGrid: second-order statics; None: linear (the thesis')

    def __post_init__(self):
        n = len(self.lengths)
        for name in ("shear", "joint_offset", "joint_compliance", "joint_backlash"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(n))

    @property
    def n(self) -> int:
        return len(self.lengths)

    def with_(self, **kw) -> "StaticModel":
        return replace(self, **kw)


@dataclass
class Equilibrium:
    """The converged state; arrays carry the poses' leading shape, then links."""
    q_true: np.ndarray           # (..., n) joint angles the arm actually takes
    D: np.ndarray                # (..., n)
    dth: np.ndarray              # (..., n)
    loads: np.ndarray            # (..., n, 3): (Ft, M0, c) per link
    tau: np.ndarray              # (..., n) joint torques, clockwise positive
    points: np.ndarray           # (..., n+1, 2) base, deflected joints, end-effector
    pose: np.ndarray             # (..., 3) x, y, phi
    iterations: int
    converged: np.ndarray        # (...) bool
    lengths: np.ndarray = None   # (..., n) the chords the pose was solved with: the kinematic
                                 # lengths, less each bent link's foreshortening (second order)
    strains: np.ndarray = None   # (..., n, 2) second order: the gauges' true strains (linear: None)


@dataclass(frozen=True)
class LinkGrid:
    """One link on its collocation nodes (built by flexarm.derive.beamgrid, numbers only)."""
    length: float                # the beam's own length
    Q: np.ndarray                # (N, N) cumulative integral from the root
    EI: np.ndarray               # (N,)
    G: np.ndarray                # (N,)
    gauge_rows: np.ndarray       # (g, N) interpolation at the gauges
    gauge_factor: np.ndarray     # (g,) U / EI(H)

    @property
    def weights(self) -> np.ndarray:
        return self.Q[-1]

    @property
    def beyond_G(self) -> np.ndarray:
        """int_s^L G on the nodes: the weight beyond each section."""
        return self.weights @ self.G - self.Q @ self.G


def _elastica_pass(grid: LinkGrid, x, y, Ft, Fa, M0, c, a):
    """One pass of the link's elastica: shape (x, y) on the nodes (..., N) -> moment -> theta
    -> new shape. Returns the moment of the shape given, the new theta and the new shape."""
    QT, G, w = grid.Q.T, grid.G, grid.weights
    Gxy = np.stack([G * x, G * y])
    I = (Gxy @ w)[..., None] - Gxy @ QT                       # int_s^L G (x, y), on the nodes
    Gc = grid.beyond_G
    ex = lambda v: np.asarray(v)[..., None]
    M = ((x[..., -1:] - x) * ex(Ft) - (y[..., -1:] - y) * ex(Fa) + ex(M0)
         + ex(c) * (I[0] - x * Gc) - ex(a) * (I[1] - y * Gc))
    theta = (M / grid.EI) @ QT
    xy = np.stack([np.cos(theta), np.sin(theta)]) @ QT
    return M, theta, xy[0], xy[1]




def _cross(a, g):
    return a[..., 0] * g[1] - a[..., 1] * g[0]


def _suffix_sum(a, axis):
    """Sum from each entry to the end along `axis` (-1 or -2). The same additions in the same
    order as a cumulative sum of the reversed axis; indexing, not moveaxis: the plant's fixed point
    calls this on small arrays, where numpy's per-call cost is the time."""
    if axis == -1:
        return a[..., ::-1].cumsum(axis=-1)[..., ::-1]
    return a[..., ::-1, :].cumsum(axis=-2)[..., ::-1, :]


def equilibrium(model: StaticModel, q, payload, *, max_iter: int = tol.PLANT_MAX_ITERATIONS,
                tolerance: float = tol.PLANT_TOLERANCE) -> Equilibrium:
    """Deflected equilibrium for encoder angles q (..., n) and payload (scalar or (...))."""
    q = np.asarray(q, dtype=float)
    n = model.n
    if q.shape[-1:] != (n,):
        raise ValueError(f"q must have {n} entries on its last axis, got shape {q.shape}")
    payload = np.asarray(payload, dtype=float)
    shape = np.broadcast_shapes(q.shape[:-1], payload.shape)
    q = np.broadcast_to(q, shape + (n,))
    g = np.asarray(model.gravity, dtype=float)
    # rows D, dth, B per link: one matrix product per iteration
    K = np.concatenate([model.compliance, model.cw[:, None, :]], axis=1)
    shear_A = model.shear * model.moment
    tw = np.broadcast_to(model.tip_weight, shape + (n,)).copy()
    tw[..., -1] += payload
    Wt = model.weight
    Wsum = _suffix_sum(Wt + tw, -1)               # everything from link i's root outwards
    Wb = Wsum - Wt                                # everything beyond link i's tip
    yielding = bool(np.any(model.joint_compliance) or np.any(model.joint_backlash))
    jterm, lterm = model.joint_term, model.length_term
    scale = float(np.sum(model.lengths))      # lengths are compared as shares of the reach: any unit
    tau = np.zeros(shape + (n,))
    L = model.lengths if lterm is None else model.lengths + lterm(tau)

    D = np.zeros(shape + (n,))
    dth = np.zeros(shape + (n,))
    B = np.zeros(shape + (n,))
    short = np.zeros(shape + (n,))                # foreshortening of each bent link's chord
    A = np.broadcast_to(model.moment, shape + (n,))
    grids = model.grids
    shapes = strains = None
    if grids is not None:
        # each link's shape on its nodes, straight to begin with: (x, y) = (s, 0)
        shapes = [[np.broadcast_to(gr.Q @ np.ones(len(gr.EI)), shape + (len(gr.EI),)),
                   np.zeros(shape + (len(gr.EI),))] for gr in grids]
        strains = np.full(shape + (n, 2), np.nan)
    q_offset = q + model.joint_offset
    q_true = q_offset
    if jterm is not None:
        q_true = q_true + jterm(tau)
    g0, g1 = float(g[0]), float(g[1])
    loads = np.zeros(shape + (n, 3))
    converged = np.zeros(shape, dtype=bool)
    it = 0
    # The loop runs thousands of times in a diagnosis on arrays of a few poses: numpy's per-call
    # cost is its time, so sin and cos are taken once for t and n (conventions.link_tangent,
    # link_normal) and the methods are called directly; the arithmetic is the same.
    for it in range(1, max_iter + 1):
        phi = cv.root_angles(q_true, dth)
        sin, cos = np.sin(phi), np.cos(phi)
        t = np.stack([cos, sin], axis=-1)
        nrm = np.stack([sin, -cos], axis=-1)
        c = nrm @ g                               # conventions.transverse_share, n computed once
        step = (L - short)[..., None] * t + D[..., None] * nrm
        tips = step.cumsum(axis=-2)
        roots = tips - step
        own = Wt[:, None] * roots + A[..., None] * t + B[..., None] * nrm
        from_root = _suffix_sum(own + tw[..., None] * tips, -2)
        beyond = from_root - own
        Ft = Wb * c
        M0 = -_cross(beyond - Wb[..., None] * tips, (g0, g1))
        tau = -_cross(from_root - Wsum[..., None] * roots, (g0, g1))
        loads = np.stack([Ft, M0, c], axis=-1)
        if grids is None:
            lin = (K @ loads[..., None])[..., 0]
            D_new, dth_new, B, short_new = lin[..., 0], lin[..., 1], lin[..., 2], short
        else:
            a = t @ g                                 # axial share of gravity, tension > 0
            D_new, dth_new, short_new, A, B = _links_second_order(grids, shapes, strains, Ft, Wb * a, M0, c, a)
        D_new = D_new + model.shear * L * Wb * c + shear_A * c
        q_new = q_offset
        if yielding:
            q_new = q_new - model.joint_compliance * tau - 0.5 * model.joint_backlash * np.sign(tau)
        if jterm is not None:
            q_new = q_new + jterm(tau)
        change = np.maximum(np.maximum(np.abs(D_new - D), np.abs(short_new - short)).max(axis=-1) / scale,
                            np.maximum(np.abs(dth_new - dth).max(axis=-1),
                                       np.abs(q_new - q_true).max(axis=-1)))
        if lterm is not None:
            L_new = model.lengths + lterm(tau)
            change = np.maximum(change, np.abs(L_new - L).max(axis=-1) / scale)
            L = L_new
        D, dth, q_true, short = D_new, dth_new, q_new, short_new
        converged = change <= tolerance
        if (converged | ~np.isfinite(change)).all():
            break
    # The final geometry with the converged deflections (the loads above lag one step).
    chord = L - short
    points = cv.joint_points(q_true, D, dth, chord)
    x, y, phi_e = cv.forward(q_true, D, dth, chord)
    pose = np.stack([x, y, phi_e], axis=-1)
    return Equilibrium(q_true, D, dth, loads, tau, points, pose, it, converged,
                       lengths=np.broadcast_to(chord, shape + (n,)), strains=strains)


def _links_second_order(grids, shapes, strains, Ft, Fa, M0, c, a):
    """One elastica pass of every link (shapes and strains updated in place); the tip
    deflection, rotation, foreshortening and the own weight's first moment (t, n) of each."""
    out = np.empty((5,) + Ft.shape)
    for i, gr in enumerate(grids):
        x, y = shapes[i]
        M, theta, x, y = _elastica_pass(gr, x, y, Ft[..., i], Fa[..., i], M0[..., i], c[..., i], a[..., i])
        shapes[i] = [x, y]
        w = gr.weights * gr.G
        out[:, ..., i] = (y[..., -1], theta[..., -1], gr.length - x[..., -1], x @ w, y @ w)
        k = len(gr.gauge_factor)
        strains[..., i, :k] = gr.gauge_factor * (M @ gr.gauge_rows.T)
    return tuple(out)
