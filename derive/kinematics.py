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
Arms of 4-6 links are redundant for a planar pose: they get a numeric IK, least change from a
seed (`ik_method`; the backends build it on `jacobian_plan`).

Lengths stay symbols (L1..Ln) so the derivation is done once per link count; the backends
print their numeric values.
"""
from __future__ import annotations

import functools
import random
from dataclasses import dataclass

import sympy as sp

from flexarm import tolerances as tol
from flexarm.derive.ir import Assign, Function, Guard, Wrap

MAX_LINKS = 6
CLOSED_FORM_LINKS = (1, 2, 3)

# Tolerances stay symbols in the IR: each backend prints the value for its precision.
REACH_REL = sp.Symbol("IK_REACH_REL", positive=True)
ONE_LINK_RADIUS_REL = sp.Symbol("IK_ONE_LINK_RADIUS_REL", positive=True)


def tolerance_constants(precision: str = "double") -> dict:
    if precision == "float":
        return {REACH_REL: tol.IK_REACH_REL_FLOAT, ONE_LINK_RADIUS_REL: tol.IK_ONE_LINK_RADIUS_REL_FLOAT}
    return {REACH_REL: tol.IK_REACH_REL, ONE_LINK_RADIUS_REL: tol.IK_ONE_LINK_RADIUS_REL}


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
    return Function(name="ik", inputs=inputs, outputs=(("q", tuple(qs)),), body=tuple(body),
                    branch=s.branch)


def fk_plan(n: int) -> Function:
    s = arm_symbols(n)
    x, y, phi = forward(n)
    return Function(name="fk", inputs=(("q", s.q), ("D", s.D), ("T", s.T)),
                    outputs=(("pose", (x, y, phi)),), body=())


def jacobian_plan(n: int) -> Function:
    """d(x, y, phi)/dq, for the numeric IK of redundant arms."""
    s = arm_symbols(n)
    J = sp.Matrix(forward(n)).jacobian(s.q)
    return Function(name="jacobian", inputs=(("q", s.q), ("D", s.D), ("T", s.T)),
                    outputs=(("J", tuple(J)),), body=())


def ik_method(n: int) -> str:
    """What IK an n-link arm gets: 'closed-form' (1-3 links) or 'numeric' (4-6, redundant)."""
    arm_symbols(n)
    return "closed-form" if n in CLOSED_FORM_LINKS else "numeric"
