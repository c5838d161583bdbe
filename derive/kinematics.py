"""Symbolic kinematics of planar serial arms with deflection variables (thesis IV.2-IV.3).

Forward kinematics is a product of homogeneous transforms, one joint rotation, one link
translation and one deviation matrix per link (eqs. 4.3-4.11), in the signs of
../shared/spec/conventions.md (dth clockwise, D along the link normal), not the thesis'.

The inverse kinematics is *derived* here from those FK expressions, not typed in:
- the orientation equation is solved for the last joint (3 links), which leaves a wrist point;
- the wrist position equations are linear in (cos q1, sin q1): solving them and imposing
  cos^2 + sin^2 = 1 (a polynomial reduction) leaves one equation a*cos(b) + b*sin(b) = k in the
  relative elbow angle, solved as a phasor product (one atan2; its cos and sin need no library
  call) with the reachability discriminant a^2+b^2-k^2 checked before its square root;
- q1 then follows from the linear solve as one atan2.
Arms of 4-6 links are redundant for a planar pose (n - 3 free joints): `redundant_ik_plan`
places the first n - 3 links one by one, each in the arc of directions from which the rest of
the chain still reaches the wrist (an annulus test, closed form), solves the last three joints
with the 3-link derivation above in the frame the free links leave, and refines the free joints
towards the seed by a fixed number of Gauss-Newton steps on the null space, every candidate an
exact solution (see docs/adr/0009-redundant-arms-ik.md).

Lengths stay symbols (L1..Ln) so the derivation is done once per link count; the backends
print their numeric values.
"""
from __future__ import annotations

import functools
import random
from dataclasses import dataclass

import sympy as sp

from flexarm import tolerances as tol
from flexarm.derive.ir import Assign, Barrier, Function, Guard, Select, Wrap, WrapInput

MAX_LINKS = 6
CLOSED_FORM_LINKS = (1, 2, 3)
REDUNDANT_LINKS = (4, 5, 6)

# Tolerances stay symbols in the IR: each backend prints the value for its precision.
REACH_REL = sp.Symbol("IK_REACH_REL", positive=True)
ONE_LINK_RADIUS_REL = sp.Symbol("IK_ONE_LINK_RADIUS_REL", positive=True)
TINY = sp.Symbol("IK_TINY", positive=True)
EFFECT_TOL = sp.Symbol("IK_EFFECT_TOL", positive=True)   # flexarm.derive.effects' iterations
MAX_ANGLE = sp.Symbol("IK_MAX_ANGLE", positive=True)
ARC_MARGIN = sp.nsimplify(tol.IK_ARC_MARGIN)


def tolerance_constants(precision: str = "double") -> dict:
    if precision == "float":
        return {REACH_REL: tol.IK_REACH_REL_FLOAT, ONE_LINK_RADIUS_REL: tol.IK_ONE_LINK_RADIUS_REL_FLOAT,
                TINY: tol.IK_TINY_FLOAT, MAX_ANGLE: tol.IK_MAX_ANGLE, EFFECT_TOL: tol.IK_EFFECT_TOL_FLOAT}
    return {REACH_REL: tol.IK_REACH_REL, ONE_LINK_RADIUS_REL: tol.IK_ONE_LINK_RADIUS_REL,
            TINY: tol.IK_TINY, MAX_ANGLE: tol.IK_MAX_ANGLE, EFFECT_TOL: tol.IK_EFFECT_TOL}


@dataclass(frozen=True)
class ArmSymbols:
    n: int
    q: tuple
    D: tuple
    T: tuple            # dth_i, clockwise tip rotations
    L: tuple
    x: sp.Symbol
    y: sp.Symbol
    phi: sp.Symbol
    branch: sp.Symbol


@functools.cache
def arm_symbols(n: int) -> ArmSymbols:
    if not 1 <= n <= MAX_LINKS:
        raise ValueError(f"planar arms of 1..{MAX_LINKS} links are supported, not {n}")
    real = dict(real=True)
    return ArmSymbols(
        n=n,
        q=sp.symbols(f"q1:{n + 1}", **real),
        D=sp.symbols(f"D1:{n + 1}", **real),
        T=sp.symbols(f"T1:{n + 1}", **real),
        L=sp.symbols(f"L1:{n + 1}", positive=True),
        x=sp.Symbol("x", real=True), y=sp.Symbol("y", real=True),
        phi=sp.Symbol("phi", real=True), branch=sp.Symbol("branch", real=True),
    )


# ----------------------------------------------------------------- homogeneous transforms (2D)

@dataclass(frozen=True)
class Transform:
    """A planar homogeneous transform [[R(angle), p], [0, 1]] kept as (angle, p).

    Composing keeps the angle a plain sum, so the chain needs no trigsimp to read off
    phi_i = q_1 + ... + q_i - (dth_1 + ... + dth_{i-1}); `matrix` gives the 3x3 form.
    """
    angle: sp.Expr
    px: sp.Expr
    py: sp.Expr

    def __mul__(self, other: "Transform") -> "Transform":
        c, s = sp.cos(self.angle), sp.sin(self.angle)
        return Transform(self.angle + other.angle,
                         self.px + c * other.px - s * other.py,
                         self.py + s * other.px + c * other.py)

    def matrix(self) -> sp.Matrix:
        c, s = sp.cos(self.angle), sp.sin(self.angle)
        return sp.Matrix([[c, -s, self.px], [s, c, self.py], [0, 0, 1]])


IDENTITY = Transform(sp.Integer(0), sp.Integer(0), sp.Integer(0))


def rotation(angle) -> Transform:
    """Joint (eqs. 4.4, 4.5, 4.7): rotation about the joint axis."""
    return Transform(angle, sp.Integer(0), sp.Integer(0))


def translation(dx, dy) -> Transform:
    return Transform(sp.Integer(0), dx, dy)


def deviation(D, dth) -> Transform:
    """Nominal tip frame -> deflected tip frame (eqs. 4.6, 4.8, 4.10, in conventions.md signs):
    D along the link normal (local -y), then dth clockwise."""
    return translation(0, -D) * rotation(-dth)


def chain(syms: ArmSymbols, upto: int | None = None) -> Transform:
    """Base -> deflected tip frame of link `upto` (eq. 4.11 for the whole arm)."""
    upto = syms.n if upto is None else upto
    H = IDENTITY
    for i in range(upto):
        H = H * rotation(syms.q[i]) * translation(syms.L[i], 0) * deviation(syms.D[i], syms.T[i])
    return H


@functools.cache
def forward(n: int) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """(x, y, phi) of the end-effector as expressions in q, D, T, L."""
    H = chain(arm_symbols(n))
    return H.px, H.py, H.angle


def root_angles(n: int) -> tuple:
    s = arm_symbols(n)
    out, acc = [], 0
    for i in range(n):
        acc = acc + s.q[i] - (s.T[i - 1] if i else 0)
        out.append(acc)
    return tuple(out)


# ------------------------------------------------------------------------------ closed-form IK

def _trig_linear_solution(a, b, k, branch):
    """Solution of a*cos(t) + b*sin(t) = k as a phasor: t = arg(re + i*im) with
    re + i*im = (a + i*b) * (k + i*branch*sqrt(a^2+b^2-k^2)).

    a*cos t + b*sin t = r*cos(t - alpha) with r = |(a, b)|, alpha = arg(a + i*b); the angle
    whose cosine is k/r is arg(k + i*sqrt(r^2 - k^2)) (no acos, exact to rounding where k/r is
    near +-1), and adding angles is multiplying phasors. So cos t and sin t are re and im over
    |re + i*im| = r*sqrt(k^2 + root^2): no atan2 + atan2 for t and no cos/sin of it afterwards.
    The discriminant is returned separately for the reachability guard.
    """
    disc = a**2 + b**2 - k**2
    return disc, (lambda root: (a * k - branch * b * root, b * k + branch * a * root))


def _position_plan(s: ArmSymbols, X, Y, body: list) -> tuple:
    """Statements solving the first two links' position for target (X, Y); returns (q1, q2).

    n = 1 is handled too (then only q1, with a radius guard instead of the discriminant).
    """
    m = min(s.n, 2)
    H = chain(s, m)
    px, py = H.px, H.py
    q1 = s.q[0]
    c1, s1 = sp.symbols("c1 s1", real=True)
    gens = [c1, s1]
    rels = [c1**2 + s1**2 - 1]
    subs = {sp.cos(q1): c1, sp.sin(q1): s1}
    beta = C = S = None
    if m == 2:
        ang = root_angles(s.n)
        beta = sp.Symbol("beta", real=True)      # link 2 relative to link 1's deflected tip
        q2_of_beta = sp.solve(sp.Eq(beta, ang[1] - ang[0]), s.q[1])[0]
        C, S = sp.symbols("cb sb", real=True)
        px, py = (e.subs(s.q[1], q2_of_beta) for e in (px, py))
        gens += [C, S]
        rels.append(C**2 + S**2 - 1)
        subs.update({sp.cos(beta): C, sp.sin(beta): S})
    px, py = (sp.expand(sp.expand_trig(e)).subs(subs) for e in (px, py))
    assert not (px.has(q1) or py.has(q1) or (beta is not None and (px.has(beta) or py.has(beta))))

    # Position is linear in (cos q1, sin q1): p = M u.
    M = sp.Matrix([px, py]).jacobian([c1, s1])
    assert sp.expand(sp.Matrix([px, py]) - M * sp.Matrix([c1, s1])) == sp.zeros(2, 1)
    det = sp.expand(M.det())
    # det = M00^2 + M10^2 >= 0 (M is a scaled rotation): the atan2 below needs no sign fix.
    assert sp.expand(det - M[0, 0]**2 - M[1, 0]**2) == 0
    adj = M.adjugate()
    cnum, snum = adj * sp.Matrix([X, Y])

    # |p|^2 modulo the unit-circle relations: free of q1, linear in (cos beta, sin beta).
    _, r2 = sp.reduced(sp.expand(px**2 + py**2), rels, *gens, order="lex")
    assert not r2.has(c1) and not r2.has(s1)

    Xs, Ys = sp.Symbol("X", real=True), sp.Symbol("Y", real=True)
    body.append(Assign(Xs, X))
    body.append(Assign(Ys, Y))
    cnum, snum = cnum.subs({X: Xs, Y: Ys}), snum.subs({X: Xs, Y: Ys})
    rr = sp.Symbol("rr", real=True)
    body.append(Assign(rr, _squared_norm(X, Y, Xs, Ys)))

    if m == 1:
        # One link reaches a circle only: accept the target if its radius matches.
        rdet = sp.Symbol("rdet", real=True)
        body.append(Assign(rdet, det))
        body.append(Guard(ONE_LINK_RADIUS_REL * rdet - sp.Abs(rr - rdet), "UNREACHABLE"))
        q1v = sp.Symbol("q1v", real=True)
        body.append(Assign(q1v, sp.atan2(snum, cnum)))
        return (q1v,)

    poly = sp.Poly(r2, C, S)
    assert poly.total_degree() <= 1, poly
    a, b = poly.coeff_monomial(C), poly.coeff_monomial(S)
    k = rr - poly.coeff_monomial(1)
    # a + i b = 2 conj(v1) v2 for the links' tip vectors v_i = (L_i, -D_i): r^2 > 0 always.
    L, D = s.L, s.D
    assert sp.expand(a**2 + b**2 - 4 * (L[0]**2 + D[0]**2) * (L[1]**2 + D[1]**2)) == 0
    As, Bs, Ks = sp.symbols("ka kb kk", real=True)
    body += [Assign(As, a), Assign(Bs, b), Assign(Ks, k)]
    disc, solution = _trig_linear_solution(As, Bs, Ks, s.branch)
    dsym, droot = sp.Symbol("disc", real=True), sp.Symbol("droot", real=True)
    r2 = sp.Symbol("rab2", real=True)           # a^2 + b^2, named so later segments reuse it
    body.append(Assign(r2, As**2 + Bs**2))
    body.append(Assign(dsym, disc.subs(As**2 + Bs**2, r2)))
    assert body[-1].expr.has(r2)
    # branch*a and branch*b ahead of the guard (cse inlines within a segment only): the root
    # then reaches the phasor through one multiply-add, not a multiply by the branch first.
    bka, bkb = sp.symbols("bka bkb", real=True)
    body += [Assign(bka, s.branch * As), Assign(bkb, s.branch * Bs)]
    # Rounding puts boundary targets (elbow straight) a hair outside: accept a relative sliver.
    body.append(Guard(dsym + REACH_REL * r2, "UNREACHABLE"))
    body.append(Assign(droot, sp.sqrt(sp.Max(dsym, 0))))
    re_, im_, norm2 = sp.symbols("pre pim pnorm2", real=True)
    re_e, im_e = (e.subs({s.branch * As: bka, s.branch * Bs: bkb}) for e in solution(droot))
    assert not (re_e.has(s.branch) or im_e.has(s.branch)), (re_e, im_e)
    body += [Assign(re_, re_e), Assign(im_, im_e)]
    # |re + i im| = r*sqrt(k^2 + droot^2) is r^2 where disc >= 0 and r*|k| in the accepted
    # sliver (droot = 0, k^2 = r^2 - disc); the mean (r^2 + k^2 + droot^2)/2 is both, to
    # (disc/r^2)^2/8 <= REACH_REL^2/8, far below rounding: the unit phasor without a sqrt.
    # norm2 (twice that mean) >= r^2 > 0, asserted above.
    body.append(Assign(norm2, r2 + Ks**2 + droot**2))
    bsym = sp.Symbol("beta_v", real=True)
    body.append(Assign(bsym, sp.atan2(im_, re_)))
    # q1's atan2 takes (cnum, snum) up to a positive factor: scale both by norm2/2, no division.
    unit = {C: 2 * re_ / norm2, S: 2 * im_ / norm2}
    scaled = adj.applyfunc(lambda e: sp.expand(e.subs(unit) * norm2 / 2))
    cnum, snum = scaled * sp.Matrix([Xs, Ys])
    q1v, q2v = sp.symbols("q1v q2v", real=True)
    body.append(Assign(q1v, sp.atan2(snum, cnum)))
    q2_raw = q2_of_beta.subs(beta, bsym)
    body.append(Assign(q2v, _wrap(q2_raw)))
    _check_branch_convention(s, a, b)
    return q1v, q2v, q2_raw


def _squared_norm(X, Y, Xs, Ys):
    """|(X, Y)|^2 for the wrist point, as a polynomial of degree 1 in the cosine and sine of the
    tool angle (modulo cos^2 + sin^2 = 1) where X, Y depend on it (3 links).

    Mathematically Xs^2 + Ys^2; in this form the wrist angle's sincos reaches the discriminant
    (and so the square root) through one multiply and add each instead of a multiply-add, a
    square and a sum: the critical path from one library call to the next is shorter.
    """
    trig = (X**2 + Y**2).atoms(sp.sin, sp.cos)
    angles = {f.args[0] for f in trig}
    if not angles:
        return Xs**2 + Ys**2
    assert len(angles) == 1, angles
    w = angles.pop()
    cw, sw = sp.symbols("cw sw", real=True)
    e = sp.expand((X**2 + Y**2).subs({sp.cos(w): cw, sp.sin(w): sw}))
    _, rem = sp.reduced(e, [cw**2 + sw**2 - 1], cw, sw, order="lex")
    poly = sp.Poly(rem, cw, sw)
    assert poly.total_degree() <= 1, poly
    out = (poly.coeff_monomial(1) + poly.coeff_monomial(cw) * sp.cos(w)
           + poly.coeff_monomial(sw) * sp.sin(w))
    # The same value as X^2 + Y^2 at rational points of the unit circle (cw, sw) = ((1 - t^2),
    # 2t) / (1 + t^2), the other symbols rational too: exact, no rounding to blur a difference.
    rng = random.Random(0)
    for _ in range(3):
        t = sp.Rational(rng.randint(-99, 99), rng.randint(1, 9))
        pt = {v: sp.Rational(rng.randint(-99, 99), rng.randint(1, 9)) for v in e.free_symbols}
        pt.update({cw: (1 - t**2) / (1 + t**2), sw: 2 * t / (1 + t**2)})
        assert e.subs(pt) == rem.subs(pt)
    return out


def _wrap(angle):
    """Joint angles come back in (-pi, pi]; FK is 2*pi-periodic in each, the controller is not."""
    return Wrap(angle)


def _check_branch_convention(s, a, b):
    """branch=+1 must give q2 >= 0 with zero deflections (alpha = atan2(b, a) = 0 there)."""
    zero = {d: 0 for d in s.D + s.T}
    a0, b0 = sp.simplify(a.subs(zero)), sp.simplify(b.subs(zero))
    assert b0 == 0 and sp.ask(sp.Q.positive(a0)), (a0, b0)


def closed_form_ik_plan(n: int) -> Function:
    """The IK statements for 1-3 links, with guards, before cse."""
    s = arm_symbols(n)
    x, y, phi = forward(n)
    body: list = []
    if n <= 2:
        X, Y = s.x, s.y
        qs = list(_position_plan(s, X, Y, body)[:2])
    else:
        # Orientation fixes the last joint; what it leaves is a two-link wrist problem.
        q3 = sp.solve(sp.Eq(phi, s.phi), s.q[2])[0]
        wx, wy = (sp.expand(sp.expand_trig(e.subs(s.q[2], q3))) for e in (x, y))
        moved_x = sum(t for t in sp.Add.make_args(wx) if not t.has(s.q[0], s.q[1]))
        moved_y = sum(t for t in sp.Add.make_args(wy) if not t.has(s.q[0], s.q[1]))
        X, Y = sp.simplify(s.x - moved_x), sp.simplify(s.y - moved_y)
        H2 = chain(s, 2)
        assert sp.expand(sp.expand_trig(wx - moved_x - H2.px)) == 0
        assert sp.expand(sp.expand_trig(wy - moved_y - H2.py)) == 0
        q1v, q2v, q2_raw = _position_plan(s, X, Y, body)
        q3v = sp.Symbol("q3v", real=True)
        # q2 before its wrap (the same modulo 2*pi): q3 need not wait for that wrap.
        body.append(Assign(q3v, _wrap(q3.subs({s.q[0]: q1v, s.q[1]: q2_raw}))))
        qs = [q1v, q2v, q3v]
    target = (s.x, s.y) if n <= 2 else (s.x, s.y, s.phi)
    inputs = (("pose", target), ("D", s.D), ("T", s.T))
    return _angle_inputs_reduced(Function(name="ik", inputs=inputs, outputs=(("q", tuple(qs)),),
                                          body=tuple(body), branch=s.branch))


def _angle_inputs_reduced(fn: Function) -> Function:
    """The IK with its angle inputs (phi, dth_i) bounded and reduced to (-pi, pi] first.

    Every result depends on them modulo 2*pi, but a sum like phi + dth_n at phi = 1e15 loses
    dth_n whole, and a float variant's sin(phi) at 1e3 rad is off by 1e-4: answers marked OK
    that miss. Reduced first (ir.WrapInput: in double to |a| * 4e-17, in float to an ulp by a
    three-part 2*pi), the rest of the
    arithmetic sees angles below pi; beyond IK_MAX_ANGLE even that reduction would miss, and
    the IK says BAD_ARGUMENT instead."""
    s = arm_symbols(len(dict(fn.inputs)["T"]))
    used = set().union(*(st.condition.free_symbols if isinstance(st, Guard) else st.expr.free_symbols
                         for st in fn.body if not isinstance(st, Barrier)),
                       *(e.free_symbols for _, exprs in fn.outputs for e in exprs))
    angles = [a for a in (s.phi, *s.T) if a in used]
    reduced = {a: sp.Symbol(f"{a}_r", real=True) for a in angles}
    head = [Guard(MAX_ANGLE - sp.Abs(a), "BAD_ARGUMENT") for a in angles]
    head += [Assign(reduced[a], WrapInput(a)) for a in angles]
    body = [Guard(st.condition.xreplace(reduced), st.status) if isinstance(st, Guard)
            else st if isinstance(st, Barrier) else Assign(st.target, st.expr.xreplace(reduced))
            for st in fn.body]
    outputs = tuple((g, tuple(e.xreplace(reduced) for e in exprs)) for g, exprs in fn.outputs)
    return Function(fn.name, fn.inputs, outputs, tuple(head + body), fn.branch)


def fk_plan(n: int) -> Function:
    s = arm_symbols(n)
    x, y, phi = forward(n)
    return Function(name="fk", inputs=(("q", s.q), ("D", s.D), ("T", s.T)),
                    outputs=(("pose", (x, y, phi)),), body=())


def ik_method(n: int) -> str:
    """What IK an n-link arm gets: 'closed-form' (1-3 links) or 'redundant' (4-6: closed form for
    the last three joints, the n - 3 free ones chosen in their feasible arcs, nearest the seed)."""
    arm_symbols(n)
    return "closed-form" if n in CLOSED_FORM_LINKS else "redundant"


# --------------------------------------------------------------- redundant arms (4-6 links)

def _sym(name):
    return sp.Symbol(name, real=True)


def _max(a, b):
    return Select(a - b, a, b)


def _cmul(a, b):
    """(re, im) of the product of two phasors given as (re, im)."""
    return a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]


def _conj(a):
    return a[0], -a[1]


class _Plan:
    """Statements of the redundant IK, with a fresh name for every value (stages are repeated)."""

    def __init__(self):
        self.body: list = []

    def let(self, name, expr):
        s = _sym(name)
        self.body.append(Assign(s, expr))
        return s

    def barrier(self):
        self.body.append(Barrier())


def _tail_plan():
    """The 3-link closed form (closed_form_ik_plan(3)) without its guard: the free links leave the
    last three a target that the annulus test proved reachable, so only rounding can put the
    discriminant below zero (by ~1e-16 of its scale), and the root clamps it to 0."""
    f = closed_form_ik_plan(3)
    return [st for st in f.body if isinstance(st, Assign)], f.outputs[0][1]


def _jacobian_by_tip_vectors(s: ArmSymbols):
    """d(x, y, phi)/dq as sums of the links' tip vectors: joint i turns every link from i on, so
    column i is (-sum_{k>=i} t_k,y, sum_{k>=i} t_k,x, 1), t_k = R(phi_k) (L_k, -D_k) with phi_k
    the root angles. Returned as a function of symbols (c_k, s_k) for cos/sin phi_k, so that a
    plan computes each root angle's sine and cosine once; checked against the Jacobian of
    `forward` at a random point."""
    n = s.n
    cs = sp.symbols(f"jc1:{n + 1}", real=True)
    sn = sp.symbols(f"js1:{n + 1}", real=True)
    tx = [s.L[k] * cs[k] + s.D[k] * sn[k] for k in range(n)]
    ty = [s.L[k] * sn[k] - s.D[k] * cs[k] for k in range(n)]
    J = sp.Matrix(3, n, lambda i, j: (-sum(ty[j:]), sum(tx[j:]), 1)[i])
    rng = random.Random(n)
    pt = {v: sp.Float(rng.uniform(-2, 2)) for v in s.q + s.D + s.T + s.L}
    ref = sp.Matrix(forward(n)).jacobian(s.q).xreplace(pt)
    ang = [a.xreplace(pt) for a in root_angles(n)]
    got = J.xreplace({**pt, **{cs[k]: sp.cos(ang[k]) for k in range(n)},
                      **{sn[k]: sp.sin(ang[k]) for k in range(n)}})
    assert max(abs(float(v)) for v in (got - ref)) < 1e-12
    return J, cs, sn


def _jacobian_values(P: "_Plan", s: ArmSymbols, J, q, tag):
    """J at joint angles q: one sine and cosine per root angle, then the sums."""
    J, cs, sn = J
    vals, acc = {}, 0
    for k, a in enumerate(q):
        acc = acc + a - (s.T[k - 1] if k else 0)
        vals[cs[k]] = P.let(f"jc{k + 1}_{tag}", sp.cos(acc))
        vals[sn[k]] = P.let(f"js{k + 1}_{tag}", sp.sin(acc))
    return J.xreplace(vals)


def redundant_ik_plan(n: int, steps: int = tol.IK_REDUNDANT_STEPS) -> Function:
    """The IK of a 4-6 link arm as straight-line statements (every backend prints them).

    The last link's root angle is fixed by phi (a_n = phi + dth_n), which fixes the wrist W, the
    root of link n. Links 1..n-1 have tip vectors v_i = (L_i, -D_i) of length rho_i, at angles the
    joints choose freely, so the points they reach form the annulus
    max(0, 2 max rho - sum rho) <= |W| <= sum rho: the target is UNREACHABLE exactly when W lies
    outside it (to the relative sliver IK_REACH_REL). Then for k = 1..n-3, link k's tip vector t
    is chosen so that W - t stays in the annulus of links k+1..n-1: |W - t|^2 in [lo^2, hi^2] is
    t . W in [g_lo, g_hi], an arc of directions; the seed's direction is kept when inside, else
    moved to the nearer end of that arc (same side of W). Links n-2..n are then the 3-link closed
    form in the deflected tip frame of link n-3. Branch +1/-1 picks that closed form's branch,
    0 the one nearer the seed. Then `steps` Gauss-Newton steps on min |q - seed|^2 over the free
    joints (the tail follows through dq_tail = -J_tail^-1 J_free dq_free), each candidate solved
    exactly as above and taken only if nearer the seed.
    """
    s = arm_symbols(n)
    if n not in REDUNDANT_LINKS:
        raise ValueError(f"the redundant IK is for {REDUNDANT_LINKS} links, not {n}")
    seed = sp.symbols(f"s1:{n + 1}", real=True)
    L, D, T = s.L, s.D, s.T
    free = n - 3
    P = _Plan()
    rho = [P.let(f"rho{i + 1}", sp.sqrt(L[i]**2 + D[i]**2)) for i in range(n - 1)]
    ca = P.let("ca", sp.cos(s.phi + T[-1]))
    sa = P.let("sa", sp.sin(s.phi + T[-1]))
    wx = P.let("wx", s.x - (L[-1] * ca + D[-1] * sa))
    wy = P.let("wy", s.y - (L[-1] * sa - D[-1] * ca))
    # reach of links k..n-1 (index k-1 onwards): outer radius, inner radius
    hi, lo = [], []
    for k in range(n - 1):
        h = P.let(f"hi{k + 1}", sum(rho[k:]))
        m = rho[k]
        for r in rho[k + 1:]:
            m = _max(m, r)
        lo.append(P.let(f"lo{k + 1}", _max(2 * m - h, 0)))
        hi.append(h)
    w2 = P.let("w2", wx**2 + wy**2)
    P.body.append(Guard(hi[0]**2 * (1 + REACH_REL) - w2, "UNREACHABLE"))
    P.body.append(Guard(w2 - lo[0]**2 + REACH_REL * hi[0]**2, "UNREACHABLE"))
    cT = [P.let(f"cT{i + 1}", sp.cos(T[i])) for i in range(free)]
    sT = [P.let(f"sT{i + 1}", sp.sin(T[i])) for i in range(free)]
    irho2 = P.let("irho2", 1 / (L[free - 1]**2 + D[free - 1]**2))
    tail_body, tail_q = _tail_plan()
    s3 = arm_symbols(3)

    def evaluate(p, branches, tag):
        """Exact solutions for free-joint proposal p, one q tuple per tail branch."""
        Wx, Wy = wx, wy
        psi_seed = 0
        ex = ey = 0
        prev = None
        qs = []
        for k in range(free):
            psi_seed = psi_seed + p[k] - (T[k - 1] if k else 0)
            c = P.let(f"cs{k + 1}_{tag}", sp.cos(psi_seed))
            sn = P.let(f"ss{k + 1}_{tag}", sp.sin(psi_seed))
            tsx, tsy = L[k] * c + D[k] * sn, L[k] * sn - D[k] * c
            W2 = w2 if k == 0 else P.let(f"w2_{k + 1}_{tag}", Wx**2 + Wy**2)
            gs = P.let(f"gs{k + 1}_{tag}", tsx * Wx + tsy * Wy)
            hs = P.let(f"hs{k + 1}_{tag}", tsy * Wx - tsx * Wy)
            base = W2 + rho[k]**2
            glo = P.let(f"glo{k + 1}_{tag}", (base - hi[k + 1]**2) / 2)
            ghi = P.let(f"ghi{k + 1}_{tag}", (base - lo[k + 1]**2) / 2)
            # An arc end where the rest of the chain is stretched (glo) or folded (ghi) is a
            # singular pose of it: a seed outside the arc is moved to ARC_MARGIN of the arc
            # inside the binding end (those within t . W in [-rho|W|, rho|W|]), so that the
            # tail and the Gauss-Newton steps stay well-conditioned (unless the arc is a point:
            # the workspace boundary). A seed inside the arc is kept as it is.
            rw = P.let(f"rw{k + 1}_{tag}", rho[k] * sp.sqrt(W2))
            lo_e = Select(glo + rw, glo, -rw)
            hi_e = Select(rw - ghi, ghi, rw)
            width = P.let(f"wd{k + 1}_{tag}", _max(hi_e - lo_e, 0))
            inside = P.let(f"in{k + 1}_{tag}", Select(gs - glo, ghi - gs, gs - glo))
            glo = P.let(f"gl{k + 1}_{tag}", Select(glo + rw, glo + ARC_MARGIN * width, glo))
            ghi = P.let(f"gh{k + 1}_{tag}", Select(rw - ghi, ghi - ARC_MARGIN * width, ghi))
            g = P.let(f"g{k + 1}_{tag}", Select(gs - glo, Select(ghi - gs, gs, ghi), glo))
            h = P.let(f"h{k + 1}_{tag}", Select(hs, 1, -1) * sp.sqrt(
                _max(rho[k]**2 * W2 - g**2, 0)))
            inv = P.let(f"iw{k + 1}_{tag}", 1 / _max(W2, TINY))
            tx = P.let(f"tx{k + 1}_{tag}", Select(inside, tsx, (g * Wx - h * Wy) * inv))
            ty = P.let(f"ty{k + 1}_{tag}", Select(inside, tsy, (g * Wy + h * Wx) * inv))
            # link k's root-angle phasor, times rho^2: t * conj(v) with v = (L, -D)
            ph = (tx * L[k] - ty * D[k], tx * D[k] + ty * L[k])
            ph = (P.let(f"pc{k + 1}_{tag}", ph[0]), P.let(f"ps{k + 1}_{tag}", ph[1]))
            rel = ph if prev is None else _cmul(_cmul(ph, _conj(prev)), (cT[k - 1], sT[k - 1]))
            qs.append(P.let(f"qf{k + 1}_{tag}", sp.atan2(rel[1], rel[0])))
            prev = ph
            Wx, Wy = P.let(f"wx{k + 2}_{tag}", Wx - tx), P.let(f"wy{k + 2}_{tag}", Wy - ty)
            ex, ey = ex + tx, ey + ty
        # deflected tip frame of link n-3: angle A, phasor (cA, sA), origin E = W - W_{n-2}
        uA = _cmul((prev[0] * irho2, prev[1] * irho2), (cT[free - 1], -sT[free - 1]))
        cA, sA = P.let(f"cA_{tag}", uA[0]), P.let(f"sA_{tag}", uA[1])
        A = P.let(f"A_{tag}", sum(qs) - sum(T[:free]))
        dx, dy = s.x - (wx - Wx), s.y - (wy - Wy)
        local = {s3.x: cA * dx + sA * dy, s3.y: cA * dy - sA * dx, s3.phi: s.phi - A}
        local.update({a: b for a, b in zip(s3.D + s3.T + s3.L, D[free:] + T[free:] + L[free:])})
        # the tool's root angle in the local frame is a_n - A: its cos/sin from the phasors
        trig = {sp.cos(s3.T[2] + s3.phi): ca * cA + sa * sA, sp.sin(s3.T[2] + s3.phi): sa * cA - ca * sA}
        out = []
        for j, branch in enumerate(branches):
            names = {}
            for st in tail_body:
                if j and not st.expr.has(s3.branch) and not (st.expr.free_symbols & set(names)):
                    names[st.target] = shared[st.target]     # the same for either branch
                    continue
                e = st.expr.xreplace(trig).xreplace(names).xreplace({**local, s3.branch: branch})
                names[st.target] = P.let(f"{st.target.name}_{tag}{j}", e)
            shared = names
            out.append(tuple(qs) + tuple(names[q] for q in tail_q))
        return out

    def distance(q, tag):
        return P.let(f"f_{tag}", sum(Wrap(a - b)**2 for a, b in zip(q, seed)))

    P.barrier()
    plus, minus = evaluate(seed, (1, -1), "s")
    fp, fm = distance(plus, "p"), distance(minus, "m")
    b = P.let("bsel", Select(s.branch**2 - sp.Rational(1, 2), s.branch, Select(fm - fp, 1, -1)))
    q = tuple(P.let(f"q{i + 1}_0", Select(b, a, c)) for i, (a, c) in enumerate(zip(plus, minus)))
    f = P.let("f_0", Select(b, fp, fm))
    J = _jacobian_by_tip_vectors(s)
    for it in range(1, steps + 1):
        P.barrier()
        Jv = _jacobian_values(P, s, J, q, it)
        Jt = sp.Matrix(3, 3, lambda i, j: P.let(f"jt{i}{j}_{it}", Jv[i, free + j]))
        Jp = sp.Matrix(3, free, lambda i, j: P.let(f"jp{i}{j}_{it}", Jv[i, j]))
        dJ = P.let(f"dJ_{it}", Jt.det(method="berkowitz").expand())
        Ma = -Jt.adjugate(method="berkowitz") * Jp
        Ma = Ma.applyfunc(lambda e: e.expand())
        Ma = sp.Matrix(3, free, lambda i, j: P.let(f"ma{i}{j}_{it}", Ma[i, j]))
        r = [P.let(f"r{i + 1}_{it}", Wrap(a - c)) for i, (a, c) in enumerate(zip(q, seed))]
        rp, rt = sp.Matrix(r[:free]), sp.Matrix(r[free:])
        H = dJ**2 * sp.eye(free) + Ma.T * Ma
        H = sp.Matrix(free, free, lambda i, j: P.let(f"H{i}{j}_{it}", H[i, j]))
        rhs = dJ * rp + Ma.T * rt
        rhs = [P.let(f"rhs{i}_{it}", e) for i, e in enumerate(rhs)]
        dH = P.let(f"dH_{it}", H.det(method="berkowitz").expand())
        step = -dJ * H.adjugate(method="berkowitz") * sp.Matrix(rhs)
        scale = P.let(f"sc_{it}", Select(dH - TINY, 1 / _max(dH, TINY), 0))
        p = [P.let(f"p{i + 1}_{it}", q[i] + step[i] * scale) for i in range(free)]
        P.barrier()
        cand, = evaluate(p, (b,), f"c{it}")
        fc = distance(cand, f"c{it}")
        take = P.let(f"take_{it}", f - fc)
        q = tuple(P.let(f"q{i + 1}_{it}", Select(take, a, c)) for i, (a, c) in enumerate(zip(cand, q)))
        f = P.let(f"f_{it}", Select(take, fc, f))
    inputs = (("pose", (s.x, s.y, s.phi)), ("D", s.D), ("T", s.T), ("q", seed))
    return _angle_inputs_reduced(Function(name="ik", inputs=inputs, outputs=(("q", q),),
                                          body=tuple(P.body), branch=s.branch))
