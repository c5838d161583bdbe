"""An arm file's `effects:` in the generated kinematics (docs/adr/0014-effects-in-generated-code.md).

The plant (flexarm.sim.plant, flexarm.runtime.statics) applies every named effect and term inside
its equilibrium; the generated code applies the same physics at the same places, so that a
controller built from the derived folder models what the arm does:

- encoder -> joint angle: q_true = q_enc + joint_offset + (joint-angle terms, deg -> rad)
  - joint_compliance * tau - joint_backlash / 2 * sign(tau);
- geometry: L = L_file + link_length + (length terms); shear adds value * (L Wb + A) * c to the
  transverse deflection the gauges do not see;
- tau: the joint torques of the weight model (own weights on the deflected shape, tip weights,
  the payload, the tilted gravity), the plant's formulas at its converged fixed point;
- readings: gauge terms and gauge gains removed before the Z constants (`readings`).

Where a correction depends on the unknown the function solves for, the generated code iterates:
FK (encoder angles given) by a fixed number of fixed-point passes on the torques (a contraction:
a joint yields ~1e-3 rad per rad of pose change), IK by the nominal closed form for the true
joint angles (repeated while lengths or shear depend on the pose) followed by Newton steps on
the encoder angles where a joint-angle term depends on q. Each ends with a guard that reports
NO_CONVERGENCE when the last step still moved more than IK_EFFECT_TOL.

A term in `sample` (the recording order: a drift) has no value at run time and the diagnosis'
`second_order` share is a matter of the statics, not of the kinematics: both are left out, and
`Effects.left_out` says so (manifest.json and params.py record it).

Variables of terms are those of the plant (flexarm.pose_variables): q in degrees (encoder
angles), tau the joint torques, phi_j = q1 + ... + qj (deg, written as that sum: no input),
payload, the history inputs dir{j} and recording columns, which become run-time inputs
(docs/adr/0016).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import sympy as sp

from flexarm import tolerances as tol
from flexarm.errors import InputError
from flexarm.vocabulary import REGISTRY, history_joint
from flexarm.derive import kinematics as K
from flexarm.derive.ir import Assign, Barrier, Function, Guard, Wrap

# Relative convergence test of the effects' iterations (rad; lengths relative to the span),
# printed per precision like the IK's other tolerances (kinematics.tolerance_constants).
EFFECT_TOL = K.EFFECT_TOL

# Torque passes at a redundant arm's seed (its true angles and geometry for the IK's first pass):
# the fixed point contracts by ~1e-2 per pass, and the later passes correct what is left.
SEED_PASSES = 2

# Names a column may not take: the generated functions' own arguments and locals' prefixes.
_RESERVED_INPUTS = frozenset({"q", "D", "T", "pose", "branch", "seed", "criterion", "status",
                              "strains", "inputs", "tau", "x", "y", "phi", "numpy"})
LEFT_OUT_SAMPLE = ("depends on `sample`, the recording order (a drift): no controller knows it at "
                   "run time")
LEFT_OUT_SECOND_ORDER = ("a share of second-order statics: the controller's statics, not its "
                         "kinematics (issue 20 item 3)")
_DEG = sp.Float(math.pi / 180, 53)   # as numpy.radians: one multiply by the double pi/180
_PER_DEG = sp.Float(180 / math.pi, 53)


@dataclass(frozen=True)
class TermIn:
    """A carried term: coefficient-free expression in the plant's variables, at one place."""
    quantity: str
    index: tuple                  # 0-based joint | link | (link, gauge)
    expr: sp.Expr
    record: dict


@dataclass(frozen=True)
class Effects:
    """What of an arm file's effects the generated code carries, as numbers (rad, lengths)."""
    n: int
    offset: tuple
    compliance: tuple
    backlash: tuple
    dlength: tuple
    shear: tuple
    gain: tuple                   # (n, 2)
    tip_weight: tuple             # added to the arm file's
    tilt: float                   # rad, counter-clockwise
    terms: tuple = ()
    carried: tuple = ()
    left_out: tuple = ()
    columns: tuple = ()           # recording columns the carried terms use, sorted
    payload_needed: bool = False
    history: tuple = ()           # history inputs dir{j} the carried terms use, by joint

    @property
    def any(self) -> bool:
        return bool(self.carried)

    @property
    def inputs(self) -> tuple:
        """Run-time inputs of the generated functions, in their order (C `in[]`): payload, the
        history inputs dir{j} (which a controller sets from its own moves), recording columns."""
        return (("payload",) if self.payload_needed else ()) + self.history + self.columns

    def joint_terms(self):
        return [t for t in self.terms if t.quantity == "joint_angle"]

    def length_terms(self):
        return [t for t in self.terms if t.quantity == "link_length"]

    def gauge_terms(self):
        return [t for t in self.terms if t.quantity == "gauge"]

    def _vars(self, terms):
        return set().union(*(t.expr.free_symbols for t in terms)) if terms else set()

    @property
    def needs_tau(self) -> bool:
        """q_true or L depend on the joint torques (so FK iterates)."""
        taus = {sp.Symbol(f"tau{j + 1}", real=True) for j in range(self.n)}
        return (any(self.compliance) or any(self.backlash)
                or bool(self._vars(self.joint_terms() + self.length_terms()) & taus))

    @property
    def readings_need_tau(self) -> bool:
        taus = {sp.Symbol(f"tau{j + 1}", real=True) for j in range(self.n)}
        return bool(self._vars(self.gauge_terms()) & taus)

    @property
    def pose_dependent_geometry(self) -> bool:
        """L or the shear deflection depend on the pose (so IK repeats its closed form)."""
        qs = {sp.Symbol(f"q{j + 1}", real=True) for j in range(self.n)}
        taus = {sp.Symbol(f"tau{j + 1}", real=True) for j in range(self.n)}
        return any(self.shear) or bool(self._vars(self.length_terms()) & (qs | taus))

    @property
    def joint_terms_in_q(self) -> bool:
        qs = {sp.Symbol(f"q{j + 1}", real=True) for j in range(self.n)}
        return bool(self._vars(self.joint_terms()) & qs)

    def manifest(self) -> dict:
        return {"carried": list(self.carried), "left_out": list(self.left_out),
                "inputs": list(self.inputs)}


def _place(e) -> dict:
    return {k: getattr(e, k) for k in ("joint", "link", "gauge") if getattr(e, k, None) is not None}


def effects_of(arm) -> Effects:
    """The arm file's effects and terms, split into carried (as numbers) and left out."""
    n = len(arm.links)
    offset, comp, bl, dl, shear = ([0.0] * n for _ in range(5))
    gain = [[0.0, 0.0] for _ in range(n)]
    tipw = [0.0] * n
    tilt = 0.0
    carried, left_out, terms = [], [], []
    for e in arm.effects:
        kind = REGISTRY[e.effect]
        v = math.radians(float(e.value)) if kind.angle else float(e.value)
        rec = {"effect": e.effect, **_place(e), "value": float(e.value), "unit": kind.unit}
        if e.effect == "second_order":
            left_out.append({**rec, "reason": LEFT_OUT_SECOND_ORDER})
            continue
        j = (e.joint or e.link or 1) - 1
        per_place = {"joint_offset": offset, "joint_compliance": comp, "joint_backlash": bl,
                     "link_length": dl, "shear": shear, "tip_weight": tipw}
        if e.effect in per_place:
            per_place[e.effect][j] += v
        elif e.effect == "gauge_gain":
            gain[j][e.gauge - 1] += v
        elif e.effect == "gravity_tilt":
            tilt += v
        else:       # a new registry entry needs its physics here too
            raise InputError(f"{arm.path}: effect {e.effect}: flexarm derive does not know how "
                             "it enters the kinematics")
        carried.append(rec)
    columns, history = set(), set()
    payload = any(comp) or any(bl) or any(shear)
    for t in arm.terms:
        rec = {"effect": t.effect, "quantity": t.quantity, **_place(t), "expression": t.expression}
        if "sample" in t.variables:
            left_out.append({**rec, "reason": LEFT_OUT_SAMPLE})
            continue
        bad = [c for c in t.columns if c in _RESERVED_INPUTS]
        if bad:
            raise InputError(f"{arm.path}:{t.line}: {t.where}.expression: a recording column named "
                             f"{bad[0]!r} would shadow an argument of the generated functions; "
                             "rename the column")
        clash = [c for c in t.columns for o in columns | set(t.columns)
                 if c != o and c.upper() == o.upper()]
        if clash:
            raise InputError(f"{arm.path}:{t.line}: {t.where}.expression: recording columns "
                             f"{clash[0]!r} and another differ only in case: the C header names "
                             "each input in upper case; rename one")
        columns |= set(t.columns)
        history |= set(t.history)
        payload = payload or "payload" in t.variables or any(v.startswith("tau") for v in t.variables)
        idx = ((t.joint - 1,) if t.quantity == "joint_angle" else (t.link - 1,)
               if t.quantity == "link_length" else (t.link - 1, t.gauge - 1))
        # pi as the double the plant's numpy uses (the backends print numbers, not symbols);
        # phi_j as the sum of the encoder angles it is (deg), so that every dependence on q
        # (the IK's Newton Jacobian, the repeated closed form) sees it
        expr = t.expr.xreplace({sp.pi: sp.Float(math.pi, 53), **_absolute_angles(n)})
        terms.append(TermIn(t.quantity, idx, expr, rec))
        carried.append(rec)
    eff = Effects(n, tuple(offset), tuple(comp), tuple(bl), tuple(dl), tuple(shear),
                  tuple(tuple(g) for g in gain), tuple(tipw), tilt, tuple(terms), tuple(carried),
                  tuple(left_out), tuple(sorted(columns)), False,
                  tuple(sorted(history, key=history_joint)))
    needs_p = payload or eff.needs_tau
    return Effects(**{**eff.__dict__, "payload_needed": bool(needs_p)})


def _absolute_angles(n: int) -> dict:
    """phi_j -> q1 + ... + qj (deg, encoder angles: flexarm.conventions.absolute_angles_deg)."""
    q = [sp.Symbol(f"q{j + 1}", real=True) for j in range(n)]
    return {sp.Symbol(f"phi{j + 1}", real=True): sp.Add(*q[:j + 1]) for j in range(n)}


def tilted(gravity, tilt: float):
    """The arm file's gravity rotated counter-clockwise by `tilt` rad (as the plant's)."""
    if not tilt:
        return tuple(float(g) for g in gravity)
    c, s = math.cos(tilt), math.sin(tilt)
    g = gravity
    return (c * g[0] - s * g[1], s * g[0] + c * g[1])


# ------------------------------------------------------------------------------- symbols

def input_symbol(name: str) -> sp.Symbol:
    """The IR symbol of a run-time input (prefixed: a column may be named like a local)."""
    return sp.Symbol(f"in_{name}", real=True)


@dataclass(frozen=True)
class WeightModel:
    """Numbers of the weight model the torques need (params: weights with tip weights added)."""
    W: tuple
    A: tuple
    cw: tuple                     # (n, 3)
    tw: tuple
    gravity: tuple


def weight_model(params: dict) -> WeightModel:
    n = params["n"]
    C = params["compliance"]
    cw = tuple((C[i][0][2], C[i][1][2], params["c33"][i]) if params["has_compliance"][i]
               else (0.0, 0.0, 0.0) for i in range(n))
    return WeightModel(tuple(params["weight"]), tuple(params["moment"]), cw,
                       tuple(params["tip_weight"]), tuple(params["gravity"]))


def _f(v) -> sp.Float:
    return sp.Float(float(v), 53)


class _Body:
    def __init__(self):
        self.body: list = []

    def let(self, name, expr):
        s = sp.Symbol(name, real=True)
        self.body.append(Assign(s, expr))
        return s

    def barrier(self):
        self.body.append(Barrier())


def _torques(B: _Body, q, D, T, L, P, wm: WeightModel, tag: str):
    """Joint torques (clockwise positive) of the weight model on the deflected geometry, and the
    loads' pieces shear needs (Wb, c per link). The plant's formulas (flexarm.runtime.statics)
    at its fixed point; the own weight's sag moment B_i = cw_i . (Ft_i, M0_i, c_i) depends on the
    links beyond, so it is computed from the tip inwards."""
    n = len(q)
    g = [_f(v) for v in wm.gravity]
    cross = lambda a: a[0] * g[1] - a[1] * g[0]
    acc = 0
    t, nrm, c = [], [], []
    for i in range(n):
        acc = acc + q[i] - (T[i - 1] if i else 0)
        ci = B.let(f"cp{i + 1}_{tag}", sp.cos(acc))
        si = B.let(f"sp{i + 1}_{tag}", sp.sin(acc))
        t.append((ci, si))
        nrm.append((si, -ci))
        c.append(B.let(f"cg{i + 1}_{tag}", si * g[0] - ci * g[1]))
    tips, roots, pos = [], [], (0, 0)
    for i in range(n):
        step = (L[i] * t[i][0] + D[i] * nrm[i][0], L[i] * t[i][1] + D[i] * nrm[i][1])
        roots.append(pos)
        pos = (B.let(f"px{i + 1}_{tag}", pos[0] + step[0]), B.let(f"py{i + 1}_{tag}", pos[1] + step[1]))
        tips.append(pos)
    tw = [_f(v) for v in wm.tw]
    tw[-1] = tw[-1] + P
    W = [_f(v) for v in wm.W]
    Wsum, run = [0] * n, 0
    for i in reversed(range(n)):
        run = run + W[i] + tw[i]
        Wsum[i] = run
    Wb = [Wsum[i] - W[i] for i in range(n)]
    tau = [None] * n
    S = (0, 0)
    for i in reversed(range(n)):
        beyond = (S[0] + tw[i] * tips[i][0], S[1] + tw[i] * tips[i][1])
        Ft = Wb[i] * c[i]
        M0 = -cross((beyond[0] - Wb[i] * tips[i][0], beyond[1] - Wb[i] * tips[i][1]))
        cw = [_f(v) for v in wm.cw[i]]
        Bi = B.let(f"bs{i + 1}_{tag}", cw[0] * Ft + cw[1] * M0 + cw[2] * c[i])
        own = (W[i] * roots[i][0] + _f(wm.A[i]) * t[i][0] + Bi * nrm[i][0],
               W[i] * roots[i][1] + _f(wm.A[i]) * t[i][1] + Bi * nrm[i][1])
        fr = (B.let(f"fx{i + 1}_{tag}", beyond[0] + own[0]), B.let(f"fy{i + 1}_{tag}", beyond[1] + own[1]))
        tau[i] = B.let(f"tau{i + 1}_{tag}", -cross((fr[0] - Wsum[i] * roots[i][0], fr[1] - Wsum[i] * roots[i][1])))
        S = fr
    return tau, Wb, c


def _shear_D(B: _Body, eff: Effects, D, L, Wb, c, wm: WeightModel, tag: str):
    """The transverse deflection the gauges see plus the shear's (plant: shear L Wb c + shear A c)."""
    out = []
    for i in range(eff.n):
        if eff.shear[i]:
            s = _f(eff.shear[i])
            out.append(B.let(f"dt{i + 1}_{tag}", D[i] + s * (L[i] * Wb[i] + _f(wm.A[i])) * c[i]))
        else:
            out.append(D[i])
    return out


class _Vars:
    """Values of the terms' variables: q (deg, of the encoder angles), tau, payload, columns."""

    def __init__(self, n, q_enc, P, columns):
        self.n = n
        self.base = {sp.Symbol(f"q{j + 1}", real=True): q_enc[j] * _PER_DEG for j in range(n)}
        self.base[sp.Symbol("payload", real=True)] = P
        for j in range(n):       # history inputs (only those a carried term uses reach the code)
            self.base[sp.Symbol(f"dir{j + 1}", real=True)] = input_symbol(f"dir{j + 1}")
        for cname in columns:
            self.base[sp.Symbol(cname, real=True)] = input_symbol(cname)

    def at(self, tau):
        v = dict(self.base)
        for j in range(self.n):
            v[sp.Symbol(f"tau{j + 1}", real=True)] = tau[j] if tau is not None else 0
        return v


def _term_value(t: TermIn, vals: dict):
    return t.expr.xreplace(vals)


def _joint_map(eff: Effects, q_enc, tau, vars_: _Vars):
    """q_true of each joint from encoder angles and torques (rad)."""
    vals = vars_.at(tau)
    out = []
    for j in range(eff.n):
        e = q_enc[j] + _f(eff.offset[j])
        if tau is not None:
            if eff.compliance[j]:
                e = e - _f(eff.compliance[j]) * tau[j]
            if eff.backlash[j]:
                e = e - _f(eff.backlash[j] / 2) * sp.sign(tau[j])
        for t in eff.joint_terms():
            if t.index[0] == j:
                e = e + _DEG * _term_value(t, vals)
        out.append(e)
    return out


def _lengths(eff: Effects, L0, tau, vars_: _Vars):
    vals = vars_.at(tau)
    out = []
    for i in range(eff.n):
        e = _f(L0[i] + eff.dlength[i])
        for t in eff.length_terms():
            if t.index[0] == i:
                e = e + _term_value(t, vals)
        out.append(e)
    return out


def _groups(n, eff: Effects):
    s = K.arm_symbols(n)
    ins = tuple(input_symbol(v) for v in eff.inputs)
    P = input_symbol("payload") if eff.payload_needed else sp.Integer(0)
    return s, ins, P


def _state(B: _Body, eff, q_enc, D, T, L0, wm, vars_, P, iterations, tag):
    """The fixed point q_true, L, D_total, tau for encoder angles q_enc (FK's and the torques'):
    `iterations` passes on the torques where q_true or L depend on them, then one more whose
    change is the convergence guard. Returns (qt, L, Dt, tau, guards); tau that of the last pass
    but one (None where nothing needs it)."""
    tau = None
    prev = None
    guards = []
    passes = iterations + 1 if eff.needs_tau else 1
    for k in range(passes):
        kt = f"{tag}{k}"
        L = [B.let(f"L{i + 1}_{kt}", e) for i, e in enumerate(_lengths(eff, L0, tau, vars_))]
        qt = [B.let(f"qt{j + 1}_{kt}", e) for j, e in enumerate(_joint_map(eff, q_enc, tau, vars_))]
        if any(eff.shear):
            _, Wb, c = _torques(B, qt, D, T, L, P, wm, f"w{kt}")
            Dt = _shear_D(B, eff, D, L, Wb, c, wm, kt)
        else:
            Dt = list(D)
        if k == passes - 1:
            if prev is not None:      # the check pass: its change from the last one
                span = _f(sum(L0))
                for j in range(eff.n):
                    guards.append(Guard(EFFECT_TOL - sp.Abs(qt[j] - prev[0][j]), "NO_CONVERGENCE"))
                for i in range(eff.n):
                    if (L[i] - prev[1][i]).free_symbols:
                        guards.append(Guard(EFFECT_TOL * span - sp.Abs(L[i] - prev[1][i]), "NO_CONVERGENCE"))
            return qt, L, Dt, tau, guards
        tau, _, _ = _torques(B, qt, Dt, T, L, P, wm, kt)
        B.barrier()
        prev = (qt, L)


def fk_plan(n: int, eff: Effects, L0, wm: WeightModel) -> Function:
    """FK with effects: encoder angles, the gauges' deflections, run-time inputs -> pose."""
    s, ins, P = _groups(n, eff)
    B = _Body()
    vars_ = _Vars(n, s.q, P, eff.columns)
    qt, L, Dt, _, guards = _state(B, eff, s.q, s.D, s.T, L0, wm, vars_, P,
                                  tol.FK_EFFECT_ITERATIONS, "f")
    B.body += guards
    x, y, phi = K.forward(n)
    sub = {**dict(zip(s.q, qt)), **dict(zip(s.D, Dt)), **dict(zip(s.L, L))}
    pose = tuple(e.xreplace(sub) for e in (x, y, phi))
    pose = pose[:2] + (Wrap(pose[2]),)          # as the nominal fk: phi in (-pi, pi]
    inputs = (("q", s.q), ("D", s.D), ("T", s.T), ("inputs", ins))
    return Function("fk", inputs, (("pose", pose),), tuple(B.body))


def joints_plan(n: int, eff: Effects, L0, wm: WeightModel) -> Function:
    """The joint state the model computes at encoder angles q: the true joint angles (the
    controller's deflections need their root angles) and the joint torques (the readings' gauge
    terms in tau; tests against the plant)."""
    s, ins, P = _groups(n, eff)
    B = _Body()
    vars_ = _Vars(n, s.q, P, eff.columns)
    qt, L, Dt, tau, guards = _state(B, eff, s.q, s.D, s.T, L0, wm, vars_, P,
                                    tol.FK_EFFECT_ITERATIONS, "f")
    B.body += guards
    tau, _, _ = _torques(B, qt, Dt, s.T, L, P, wm, "out")
    inputs = (("q", s.q), ("D", s.D), ("T", s.T), ("inputs", ins))
    return Function("joints", inputs, (("q_true", tuple(qt)), ("tau", tuple(tau))), tuple(B.body))


def readings_plan(n: int, eff: Effects) -> Function:
    """Readings -> the strains the Z constants take: gauge terms subtracted, gains divided out
    (the plant adds the terms after the gains). Gauge terms in the torques take them from `tau`."""
    s, ins, P = _groups(n, eff)
    eps = sp.symbols(f"e1:{2 * n + 1}", real=True)
    tau_in = sp.symbols(f"tin1:{n + 1}", real=True)
    vars_ = _Vars(n, s.q, P, eff.columns)
    vals = vars_.at(tau_in if eff.readings_need_tau else None)
    out = []
    for i in range(n):
        for g in range(2):
            e = eps[2 * i + g]
            for t in eff.gauge_terms():
                if t.index == (i, g):
                    e = e - _term_value(t, vals) * sp.Float(1e-6, 53)
            if eff.gain[i][g]:
                e = e / _f(1.0 + eff.gain[i][g])
            out.append(e)
    # tau always a group (one C signature for the controller's pointer); used where terms need it
    inputs = (("q", s.q), ("strains", eps), ("inputs", ins), ("tau", tau_in))
    return Function("readings", inputs, (("corrected", tuple(out)),), ())


def ik_plan(n: int, eff: Effects, L0, wm: WeightModel) -> Function:
    """IK with effects: pose, the gauges' deflections, run-time inputs -> encoder angles.

    The nominal IK (closed form, or the redundant arms' plan) gives the true joint angles for the
    current lengths and deflections; it is repeated while they depend on the pose (length terms
    in q or tau, shear). The torques at those angles are explicit; the encoder angles then solve
    q_enc + offset + j(q_enc, tau) - compliance tau - backlash/2 sign(tau) = q_true, by Newton
    steps where a joint-angle term j depends on q (else directly)."""
    s, ins, P = _groups(n, eff)
    B = _Body()
    closed = K.ik_method(n) == "closed-form"
    base = K.closed_form_ik_plan(n) if closed else K.redundant_ik_plan(n)
    # a redundant arm's later passes: no Gauss-Newton steps, seeded with the previous pass' true
    # angles, so that its free joints (inside their arcs) are kept and only the tail's closed form
    # follows the new lengths and deflections: the solution stays exact, the least change from
    # the caller's seed is that of the first pass' geometry (the seed's), and the code holds one
    # Gauss-Newton plan, not one per pass
    again = base if closed else K.redundant_ik_plan(n, steps=0)
    seed = base.inputs[3][1] if not closed else ()
    if seed:
        # the caller's seed is encoder angles: its true angles, lengths and deflections (the
        # joint map and geometry at the seed, SEED_PASSES passes on the torques) set the first
        # pass, so that a seed that solves the target is returned (the least change is measured
        # between true angles, as the nominal arm's)
        seed_state = _state(B, eff, seed, s.D, s.T, L0, wm, _Vars(n, seed, P, eff.columns), P,
                            SEED_PASSES, "s")[:3]
        B.barrier()
    outer = tol.IK_EFFECT_ITERATIONS if eff.pose_dependent_geometry else 1
    q_enc = None
    qt = None
    tau = None
    guards = []
    for k in range(outer):
        tag = f"o{k}"
        if q_enc is None and seed:
            seed_true, L, Dt = seed_state
        elif q_enc is None:
            # length terms in q or tau: at q = 0 deg, tau = 0 in the first pass, at the previous
            # pass' estimate in the later ones; shear from the second pass on
            L = [B.let(f"L{i + 1}_{tag}", e) for i, e in enumerate(
                _lengths(eff, L0, None, _Vars(n, [0] * n, P, eff.columns)))]
            Dt = list(s.D)
        else:
            v = _Vars(n, q_enc, P, eff.columns)
            L = [B.let(f"L{i + 1}_{tag}", e) for i, e in enumerate(_lengths(eff, L0, tau, v))]
            if any(eff.shear):
                _, Wb, c = _torques(B, qt, s.D, s.T, L, P, wm, f"w{tag}")
                Dt = _shear_D(B, eff, s.D, L, Wb, c, wm, tag)
            else:
                Dt = list(s.D)
        # a redundant arm's seed: the caller's as true angles, then the previous pass' estimate
        if q_enc is None:
            qt_new = _inline_ik(B, base, s, Dt, L, list(seed_true) if seed else [], tag)
        else:
            qt_new = _inline_ik(B, again, s, Dt, L, list(qt)[:len(seed)], tag)
        if qt is not None and k == outer - 1:
            for j in range(n):
                guards.append(Guard(EFFECT_TOL - sp.Abs(qt_new[j] - qt[j]), "NO_CONVERGENCE"))
        qt = qt_new
        B.barrier()
        if eff.needs_tau:
            tau, _, _ = _torques(B, qt, Dt, s.T, L, P, wm, tag)
        else:
            tau = None
        q_enc = _solve_encoder(B, eff, qt, tau, P, tag, guards if k == outer - 1 else None)
        B.barrier()
    B.body += guards
    q_out = tuple(q_enc)
    inputs = ((base.inputs[0]), ("D", s.D), ("T", s.T), ("inputs", ins))
    if seed:
        inputs = inputs + (("q", seed),)
    return Function("ik", inputs, (("q", q_out),), tuple(B.body), branch=base.branch)


def _inline_ik(B: _Body, base: Function, s, Dt, L, seed_true, tag):
    """The nominal IK's statements with fresh names, its D and L given; returns its q."""
    names = {}
    fixed = {**dict(zip(s.D, Dt)), **dict(zip(s.L, L))}
    if base.inputs[3:]:
        fixed.update(dict(zip(base.inputs[3][1], seed_true)))
    for st in base.body:
        if isinstance(st, Guard):
            B.body.append(Guard(st.condition.xreplace(names).xreplace(fixed), st.status))
        elif isinstance(st, Barrier):
            B.body.append(st)
        else:
            e = st.expr.xreplace(names).xreplace(fixed)
            names[st.target] = B.let(f"{st.target.name}_{tag}", e)
    return [B.let(f"qi{j + 1}_{tag}", e.xreplace(names).xreplace(fixed))
            for j, e in enumerate(base.outputs[0][1])]


def _solve_encoder(B: _Body, eff: Effects, qt, tau, P, tag, guards):
    """Encoder angles whose joint map gives qt at torques tau (Newton where terms use q)."""
    n = eff.n
    rhs = []
    for j in range(n):
        e = qt[j] - _f(eff.offset[j])
        if tau is not None:
            if eff.compliance[j]:
                e = e + _f(eff.compliance[j]) * tau[j]
            if eff.backlash[j]:
                e = e + _f(eff.backlash[j] / 2) * sp.sign(tau[j])
        rhs.append(e)
    rhs = [B.let(f"qr{j + 1}_{tag}", e) for j, e in enumerate(rhs)]
    qsym = [sp.Symbol(f"q{j + 1}", real=True) for j in range(n)]

    def jterm(q):
        vals = _Vars(n, q, P, eff.columns).at(tau)
        out = [0] * n
        for t in eff.joint_terms():
            out[t.index[0]] = out[t.index[0]] + _DEG * _term_value(t, vals)
        return out
    if not eff.joint_terms_in_q:
        jt = jterm([0] * n)          # no q in them: the map is explicit
        return [B.let(f"qe{j + 1}_{tag}", rhs[j] - jt[j]) for j in range(n)]
    # start: one fixed-point pass from q_enc = rhs, then Newton on g(q) = q + j(q) - rhs
    q = [B.let(f"qe{j + 1}_{tag}s", rhs[j] - e) for j, e in enumerate(jterm(rhs))]
    jac = _term_jacobian(eff)
    for it in range(tol.IK_EFFECT_NEWTON_STEPS):
        st = f"{tag}n{it}"
        jt = jterm(q)
        g = [B.let(f"g{j + 1}_{st}", q[j] + jt[j] - rhs[j]) for j in range(n)]
        Jv = jac.xreplace(_Vars(n, q, P, eff.columns).at(tau))
        Jv = Jv.applyfunc(lambda e: e.replace(sp.DiracDelta, lambda *a: 0))
        Js = sp.Matrix(n, n, lambda a, b: B.let(f"J{a}{b}_{st}", Jv[a, b]) if Jv[a, b] not in (0, 1) else Jv[a, b])
        dq = [B.let(f"dq{j + 1}_{st}", e) for j, e in enumerate(Js.LUsolve(sp.Matrix(g)))]
        q = [B.let(f"qe{j + 1}_{st}", q[j] - dq[j]) for j in range(n)]
        B.barrier()
    if guards is not None:
        # the last step's size bounds the error of the iterate before it; Newton's quadratic
        # convergence leaves the last iterate far below it (a residual test would not: near a
        # fold of the map, where 1 + dj/dq -> 0, a small residual is a large error in q)
        for j in range(n):
            guards.append(Guard(EFFECT_TOL - sp.Abs(dq[j]), "NO_CONVERGENCE"))
    return q


def _term_jacobian(eff: Effects) -> sp.Matrix:
    """d(q + j(q))/dq in the encoder angles (rad): j is in deg of q in deg, so the factors cancel."""
    n = eff.n
    qs = [sp.Symbol(f"q{j + 1}", real=True) for j in range(n)]
    J = sp.eye(n)
    for t in eff.joint_terms():
        for k in range(n):
            d = sp.diff(t.expr, qs[k])
            if d != 0:
                J[t.index[0], k] += d
    return J
