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




def _cross(a, g0, g1):
    """a x g for the gravity direction g = (g0, g1)."""
    return a[..., 0] * g1 - a[..., 1] * g0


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
    scale = float(np.sum(model.lengths))      # lengths are compared as shares of the reach: any unit
    return _fixed_point(model, np.broadcast_to(q, shape + (n,)), payload, shape, scale, None, max_iter, tolerance)[0]


def together(model: StaticModel) -> bool:
    """Whether `equilibria` takes this model (linear statics, no terms)."""
    return model.grids is None and model.joint_term is None and model.length_term is None


def yields(model: StaticModel) -> bool:
    """Whether a joint of the model yields under torque (compliance or backlash)."""
    return bool(np.any(model.joint_compliance) or np.any(model.joint_backlash))


# The fields of a StaticModel that `equilibria` stacks per pose.
_PER_POSE = ("lengths", "weight", "moment", "tip_weight", "shear", "joint_offset", "joint_compliance",
             "joint_backlash")


def equilibria(models, qs, payloads, *, max_iter: int = tol.PLANT_MAX_ITERATIONS,
               tolerance: float = tol.PLANT_TOLERANCE) -> list[Equilibrium]:
    """The equilibria of independent problems, model k at the poses qs[k] (N_k, n) with
    payloads[k] (scalar or (N_k,)), in one pass of the fixed point: each problem's rows stop at
    the pass at which its own `equilibrium` would stop, and every operation acts on each pose
    alone, so each result is bitwise that of its own `equilibrium` call; numpy's per-call cost,
    the time of a few poses, is paid once for all. The models are of one arm (the same links
    and gravity), `together`, and either all yield (joint compliance or backlash) or none."""
    first = models[0]
    n = first.n
    qs = [np.asarray(q, dtype=float) for q in qs]
    counts = [len(q) for q in qs]
    for m, q in zip(models, qs):
        if q.ndim != 2 or q.shape[1] != n or m.n != n or not together(m) or yields(m) != yields(first):
            raise ValueError("equilibria takes linear models of one arm, without terms, at (N, n) poses, "
                             "all yielding or none")
    fields = {}
    for name in _PER_POSE:
        values = [getattr(m, name) for m in models]
        if all(v is values[0] for v in values):
            fields[name] = values[0]
        else:
            fields[name] = np.concatenate([np.broadcast_to(v, (c,) + np.shape(v)) for v, c in zip(values, counts)])
    stacked = replace(first, **fields)
    # The compliance is not stacked: a matrix product with one matrix per pose does not add in
    # the order of one matrix for all poses (measured), so each distinct one multiplies its rows.
    products = None
    if any(m.compliance is not first.compliance or m.cw is not first.cw for m in models):
        by = {}
        for m, e, c in zip(models, np.cumsum(counts), counts):
            if (id(m.compliance), id(m.cw)) not in by:
                by[id(m.compliance), id(m.cw)] = (np.concatenate([m.compliance, m.cw[:, None, :]], axis=1), [])
            by[id(m.compliance), id(m.cw)][1].append(np.arange(e - c, e))
        products = [(K, np.concatenate(rows)) for K, rows in by.values()]
    q = np.concatenate(qs)
    payload = np.concatenate([np.broadcast_to(np.asarray(p, dtype=float), (c,)) for p, c in zip(payloads, counts)])
    scales = [float(np.sum(m.lengths)) for m in models]
    scale = scales[0] if all(s == scales[0] for s in scales) else np.repeat(scales, counts)
    ends = np.cumsum(counts)
    groups = [slice(int(e - c), int(e)) for e, c in zip(ends, counts)]
    return _fixed_point(stacked, q, payload, q.shape[:-1], scale, groups, max_iter, tolerance, products)


def _fixed_point(model, q, payload, shape, scale, groups, max_iter, tolerance, products=None) -> list[Equilibrium]:
    """The fixed point of `equilibrium` (its loop and final geometry); `model`'s fields may carry
    the poses' leading shape. With `groups` (slices of the poses), each group is one problem:
    its rows' state is taken at the pass at which all of them converged, as if solved alone."""
    n = q.shape[-1]
    g = np.asarray(model.gravity, dtype=float)
    # rows D, dth, B per link: one matrix product per iteration
    K = np.concatenate([model.compliance, model.cw[:, None, :]], axis=1)
    shear_A = model.shear * model.moment
    tw = np.broadcast_to(model.tip_weight, shape + (n,)).copy()
    tw[..., -1] += payload
    Wt = model.weight
    Wsum = _suffix_sum(Wt + tw, -1)               # everything from link i's root outwards
    Wb = Wsum - Wt                                # everything beyond link i's tip
    yielding = yields(model)
    jterm, lterm = model.joint_term, model.length_term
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
    # cost is its time. So everything the passes share is computed once before it (the angles'
    # cumulative sum while no joint yields, the chords while linear, the shear's factor), t, n
    # and the loads are written into buffers instead of stacked, and a comparison with a
    # quantity that cannot change is left out (a maximum with |0 - 0| = 0 of numbers >= 0 or
    # NaN). The arithmetic of every entry is the same, in the same order, as that of the
    # conventions' functions named on the lines (outputs bitwise unchanged on 80 varied models:
    # docs/notes/2026-12-18/issue21f.md).
    q_moves = yielding or jterm is not None
    linear = grids is None
    cum_q = None if q_moves else q_true.cumsum(axis=-1)
    q_change = None if q_moves else np.abs(q_offset - q_offset).max(axis=-1)
    shifted = np.zeros(shape + (n,))              # (0, dth_1, .., dth_n-1): root_angles' shift
    t = np.empty(shape + (n, 2))                  # (cos, sin)
    nrm = np.empty(shape + (n, 2))                # (sin, -cos)
    Wt_col, tw_col, Wb_col, Wsum_col = Wt[..., None], tw[..., None], Wb[..., None], Wsum[..., None]
    chord_col = (L - short)[..., None] if linear and lterm is None else None
    shear_W = model.shear * L * Wb if lterm is None else None
    half_play = 0.5 * model.joint_backlash
    A_col = A[..., None]
    stops = {}                                    # group -> its state at the pass it stopped
    for it in range(1, max_iter + 1):
        shifted[..., 1:] = dth[..., :-1]
        phi = (q_true.cumsum(axis=-1) if q_moves else cum_q) - shifted.cumsum(axis=-1)   # cv.root_angles
        sin, cos = np.sin(phi), np.cos(phi)
        t[..., 0] = cos                           # cv.link_tangent
        t[..., 1] = sin
        nrm[..., 0] = sin                         # cv.link_normal
        np.negative(cos, out=nrm[..., 1])
        c = nrm @ g                               # cv.transverse_share, n computed once
        step = ((L - short)[..., None] if chord_col is None else chord_col) * t + D[..., None] * nrm
        tips = step.cumsum(axis=-2)
        roots = tips - step
        if not linear:
            A_col = A[..., None]
        own = Wt_col * roots + A_col * t + B[..., None] * nrm
        from_root = _suffix_sum(own + tw_col * tips, -2)
        beyond = from_root - own
        loads = np.empty(shape + (n, 3))          # (Ft, M0, c); returned: one per pass
        np.multiply(Wb, c, out=loads[..., 0])
        np.negative(_cross(beyond - Wb_col * tips, g0, g1), out=loads[..., 1])
        loads[..., 2] = c
        tau = -_cross(from_root - Wsum_col * roots, g0, g1)
        if products is not None:
            lin = np.empty(shape + (n, 3))
            for Kp, rows in products:
                lin[rows] = (Kp @ loads[rows][..., None])[..., 0]
            D_new, dth_new, B, short_new = lin[..., 0], lin[..., 1], lin[..., 2], short
        elif linear:
            lin = (K @ loads[..., None])[..., 0]
            D_new, dth_new, B, short_new = lin[..., 0], lin[..., 1], lin[..., 2], short
        else:
            a = t @ g                                 # axial share of gravity, tension > 0
            D_new, dth_new, short_new, A, B = _links_second_order(grids, shapes, strains, loads[..., 0], Wb * a,
                                                                  loads[..., 1], c, a)
        D_new = D_new + (model.shear * L * Wb if shear_W is None else shear_W) * c + shear_A * c
        q_new = q_offset
        if yielding:
            q_new = q_new - model.joint_compliance * tau - half_play * np.sign(tau)
        if jterm is not None:
            q_new = q_new + jterm(tau)
        dD = np.abs(D_new - D)
        if not linear:
            dD = np.maximum(dD, np.abs(short_new - short))
        dq = np.abs(q_new - q_true).max(axis=-1) if q_moves else q_change
        change = np.maximum(dD.max(axis=-1) / scale, np.maximum(np.abs(dth_new - dth).max(axis=-1), dq))
        if lterm is not None:
            L_new = model.lengths + lterm(tau)
            change = np.maximum(change, np.abs(L_new - L).max(axis=-1) / scale)
            L = L_new
        D, dth, q_true, short = D_new, dth_new, q_new, short_new
        converged = change <= tolerance
        done = converged | ~np.isfinite(change)
        if groups is None:
            if done.all():
                break
            continue
        # every array of a pass is new (none is written into later): the stopped state is kept as is
        for k, rows in enumerate(groups):
            if k not in stops and done[rows].all():
                stops[k] = (it, D, dth, q_true, loads, tau, converged)
        if len(stops) == len(groups):
            break
    if groups is None:
        return [_final(q_true, D, dth, loads, tau, L - short, it, converged, shape, strains)]
    state = (it, D, dth, q_true, loads, tau, converged)
    parts = [[x[rows] for x in stops.get(k, state)[1:]] for k, rows in enumerate(groups)]
    D, dth, q_true, loads, tau, converged = (np.concatenate(f) for f in zip(*parts))
    whole = _final(q_true, D, dth, loads, tau, L - short, it, converged, shape, None)
    return [Equilibrium(whole.q_true[rows], whole.D[rows], whole.dth[rows], whole.loads[rows], whole.tau[rows],
                        whole.points[rows], whole.pose[rows], stops.get(k, state)[0], whole.converged[rows],
                        lengths=whole.lengths[rows]) for k, rows in enumerate(groups)]


def _final(q_true, D, dth, loads, tau, chord, it, converged, shape, strains) -> Equilibrium:
    """The final geometry with the converged deflections (the loads lag one pass)."""
    points = cv.joint_points(q_true, D, dth, chord)
    x, y, phi_e = cv.forward(q_true, D, dth, chord)
    pose = np.stack([x, y, phi_e], axis=-1)
    return Equilibrium(q_true, D, dth, loads, tau, points, pose, it, converged,
                       lengths=np.broadcast_to(chord, shape + (q_true.shape[-1],)), strains=strains)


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
