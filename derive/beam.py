"""Castigliano strain-deflection model of one link (thesis chapter II, conventions.md).

From the strain energy (eq. 2.3)

    U = 1/2 * integral_0^L [ M(l)^2 / EI(l) + T^2 / K(l) ] dl

with the bending moment from the free end

    M(l) = -Ft*l - M0 - c * W(l),    W(l) = integral_0^l G(t) (l - t) dt,

Castigliano gives the tip deflections D = dU/dFt, dth = dU/dM0 (and the torsion angle dU/dT,
kept in the functional although only bending is used downstream). Both are linear in
(Ft, M0, c): the 2x3 *compliance*. The gauges read eps_j = -M(H_j) U_j / EI(H_j): the 2x3
*sensitivity*. Eliminating (Ft, M0) between the two gives the strain-deflection model

    D = Z1 eps1 + Z2 eps2 + Z3 c,    dth = Z4 eps1 + Z5 eps2 + Z6 c.

The statics on the deflected geometry (flexarm.runtime.statics) also need the link's own weight
as numbers: its total integral G dl, its first moment about the root A = integral G (L - l) dl
= W(L), and C33 = d2U/dc2 = integral W(l)^2 / EI dl, the (c, c) entry that completes the
symmetric compliance: B = dU/dc = (C13, C23, C33) . (Ft, M0, c) is the weight-weighted sag
integral G y dl. They come from the same energy and the same integrals as the rest.

Everything is derived by SymPy from the energy, segment by segment (stepped links), for any
whitelisted EI(l), G(l). When SymPy finds no closed form within a bounded time the same integrals
are evaluated by adaptive quadrature, and the result says so (`method == "numeric"`).
"""
from __future__ import annotations

import _imp
import ctypes
import functools
import math
import threading
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from flexarm import progress
from flexarm import tolerances as tol
from flexarm.errors import InputError
from flexarm.derive.expr import l

# Loads at the tip and the orientation factor: the variables of the linear model.
Ft, M0, c, T = sp.symbols("F_t M_0 c T", real=True)
t = sp.Symbol("t", nonnegative=True)
LOADS = (Ft, M0, c)


@dataclass(frozen=True)
class SymbolicLink:
    """SymPy forms of one link's model (exact when the inputs are)."""
    energy: sp.Expr            # U as a sum of unevaluated integrals (bending + torsion)
    D: sp.Expr                 # tip deflection, linear in Ft, M0, c
    dth: sp.Expr               # tip rotation
    torsion: sp.Expr           # twist angle dU/dT
    compliance: sp.Matrix      # 2x3, rows (D, dth), columns (Ft, M0, c)
    sensitivity: sp.Matrix | None   # 2x3, rows (eps1, eps2)
    Z: tuple | None            # Z1..Z6
    c33: sp.Expr | None = None      # d2U/dc2 = integral W^2 / EI dl


@dataclass(frozen=True)
class LinkBeam:
    """Numbers for one link, as the plant, the controller and codegen use them."""
    compliance: np.ndarray | None      # 2x3 (None when EI is unknown)
    sensitivity: np.ndarray | None     # 2x3 strain per (Ft, M0, c) (None without gauges or EI)
    Z: tuple | None                    # what the model uses: the file's Z, else the derived one
    Z_derived: tuple | None            # from EI, G and the gauges (None when not derivable)
    Z_source: str                      # "file", "derived" or "none"
    method: str                        # "symbolic", "numeric" or "none"
    notes: tuple = field(default_factory=tuple)
    weight: float = 0.0                # own total weight, integral G dl
    moment: float = 0.0                # its first moment about the root, A = W(L)
    c33: float | None = None           # integral W^2 / EI dl (None when EI is unknown)

    def as_dict(self):
        return {
            "Z": list(self.Z) if self.Z is not None else None,
            "Z_derived": list(self.Z_derived) if self.Z_derived is not None else None,
            "Z_source": self.Z_source,
            "compliance": _compliance_dict(self.compliance),
            "sensitivity": None if self.sensitivity is None else self.sensitivity.tolist(),
            "method": self.method,
            "notes": list(self.notes),
        }


def _compliance_dict(C):
    if C is None:
        return None
    names = ("Ft", "M0", "c")
    return {"D": {n: float(C[0, k]) for k, n in enumerate(names)},
            "dth": {n: float(C[1, k]) for k, n in enumerate(names)}}


# --------------------------------------------------------------------------- symbolic

def _segments_W(G_segs):
    """W(l) = integral_0^l G(t)(l - t) dt as one expression per segment (valid on that segment)."""
    out, before = [], sp.Integer(0)
    for a, b, g in G_segs:
        gt = g.subs(l, t)
        here = sp.Integral(gt * (l - t), (t, a, l))
        out.append(before + here)
        before = before + sp.Integral(gt * (l - t), (t, a, b))
    return out


def energy(EI_segs, G_segs, K=None, length=None):
    """U of eq. (2.3) as unevaluated integrals: bending over every segment, plus torsion."""
    W = _segments_W(_align(EI_segs, G_segs))
    terms = []
    for (a, b, ei), w in zip(_align(EI_segs, G_segs, which="EI"), W):
        M = -Ft * l - M0 - c * w
        terms.append(sp.Integral(M ** 2 / (2 * ei), (l, a, b)))
    if K is None:
        K = sp.Symbol("K", positive=True)
    L = length if length is not None else EI_segs[-1][1]
    terms.append(sp.Integral(T ** 2 / (2 * K), (l, 0, L)))
    return sp.Add(*terms, evaluate=False)


def _align(EI_segs, G_segs, which="G"):
    """Split both profiles at the union of their breakpoints, so each piece has one EI and one G."""
    cuts = sorted({*(s[0] for s in EI_segs), *(s[1] for s in EI_segs),
                   *(s[0] for s in G_segs), *(s[1] for s in G_segs)}, key=_key)
    pieces = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        src = EI_segs if which == "EI" else G_segs
        pieces.append((a, b, _pick(src, a, b)))
    return pieces


def _key(x):
    try:
        return float(x)
    except TypeError:          # symbolic breakpoints (closed-form derivations) keep their order
        return 0.0 if x == 0 else math.inf


def _pick(segs, a, b):
    if len(segs) == 1:
        return segs[0][2]
    mid = (float(a) + float(b)) / 2
    for s0, s1, e in segs:
        if float(s0) <= mid <= float(s1):
            return e
    raise ValueError("profile does not cover the link")


def derive_symbolic(EI_segs, G_segs, gauges=None, K=None, simplify=True) -> SymbolicLink:
    """Castigliano on eq. (2.3): differentiate the energy, then integrate piece by piece.

    `EI_segs`, `G_segs`: lists of (start, end, expr in l); numbers or SymPy symbols both work
    (symbols give the closed forms of eqs. 2.17-2.22). `gauges`: ((H1, U1), (H2, U2)) or None.
    """
    U = energy(EI_segs, G_segs, K)
    # W(l) carries no load: integrate it once, then differentiate under the l-integrals
    U_w = U.replace(lambda x: isinstance(x, sp.Integral) and x.variables == (t,), _integrate_t)
    D = _doit(_castigliano(U_w, Ft))
    dth = _doit(_castigliano(U_w, M0))
    tors = _doit(_castigliano(U_w, T))
    C = sp.Matrix([[sp.diff(D, v) for v in LOADS], [sp.diff(dth, v) for v in LOADS]])
    c33 = _doit(_castigliano(_castigliano(U_w, c), c))
    S = Z = None
    if gauges is not None:
        rows = []
        for H, Ug in gauges:
            M_H, ei_H = _moment_at(EI_segs, G_segs, H)
            eps = -M_H * Ug / ei_H
            rows.append([sp.diff(eps, v) for v in LOADS])
        S = sp.Matrix(rows)
        Z = z_from(C, S, simplify=simplify)
    return SymbolicLink(U, D, dth, tors, C, S, Z, c33)


def _castigliano(U, load):
    """dU/d(load) for U a sum of integrals over fixed limits: differentiate under the sign
    (what sp.diff does, without its costly Leibniz-rule checks on nested integrals)."""
    terms = []
    for term in sp.Add.make_args(U):
        if not isinstance(term, sp.Integral) or any(lim.has(load) for lim in term.limits[0][1:]):
            raise ValueError(f"energy term {term} is not an integral over fixed limits")
        terms.append(sp.Integral(sp.diff(term.function, load), *term.limits))
    return sp.Add(*terms)


def z_from(C, S, simplify=True):
    """Z1..Z6 from compliance and sensitivity: (Ft, M0) = S12^-1 (eps - S3 c), into C."""
    C12, C3 = C[:, :2], C[:, 2]
    S12, S3 = S[:, :2], S[:, 2]
    if isinstance(C, sp.MatrixBase):
        A = C12 * S12.inv()
        b = C3 - A * S3
        if simplify:
            A, b = sp.simplify(A), sp.simplify(b)
    else:
        A = C12 @ np.linalg.inv(S12)
        b = C3 - A @ S3
    return (A[0, 0], A[0, 1], b[0], A[1, 0], A[1, 1], b[1])


def _moment_at(EI_segs, G_segs, H):
    """M(H) and EI(H) for a gauge at H: W integrated over the pieces below H."""
    Gp = _align(EI_segs, G_segs)
    w = sp.Integer(0)
    for a, b, g in Gp:
        if _num_le(a, H):
            upper = H if _num_le(H, b) else b
            w += sp.Integral(g.subs(l, t) * (H - t), (t, a, upper))
    ei = _pick_at(EI_segs, H)
    return _doit(-Ft * H - M0 - c * w), ei.subs(l, H)


def _num_le(a, b):
    try:
        return float(a) <= float(b)
    except TypeError:
        return True


def _pick_at(segs, H):
    if len(segs) == 1:
        return segs[0][2]
    for s0, s1, e in segs:
        if float(s0) <= float(H) <= float(s1):
            return e
    raise ValueError("gauge outside the link")


def _doit(e):
    """Evaluate every integral of a Castigliano derivative; raise _NoClosedForm if one stays.

    SymPy integrates the whole integrand M dM/dP / EI poorly when it carries the load symbols
    (for a rational EI(l) it has returned wrong closed forms), and slowly. The integrand is
    linear in (Ft, M0, c, T), so each coefficient (l^k/EI, W l^k/EI, 1/K) is integrated on its
    own, a rational one after partial fractions, term by term.
    """
    e = e.replace(lambda x: isinstance(x, sp.Integral) and x.variables == (t,), _integrate_t)
    e = e.replace(lambda x: isinstance(x, sp.Integral), _integrate_l)
    if e.has(sp.Integral):
        raise _NoClosedForm(e)
    return e


def _integrate_t(integral):
    """The inner W integral: int g(t) (l - t) dt, expanded so that l stays outside."""
    f, (var, a, b) = integral.function, integral.limits[0]
    return sp.Add(*(_definite(term, var, a, b) for term in sp.Add.make_args(sp.expand(f))))


def _integrate_l(integral):
    f, (var, a, b) = integral.function, integral.limits[0]
    groups = {}
    for term in sp.Add.make_args(sp.expand(f)):
        rest, load = term.as_independent(Ft, M0, c, T, as_Add=False)
        groups[load] = groups.get(load, sp.Integer(0)) + rest
    return sp.Add(*(load * _definite(coef, var, a, b) for load, coef in groups.items()))


def _definite(f, var, a, b):
    """int_a^b f d(var): partial fractions first when f is rational in var."""
    f = sp.together(f) if f.is_rational_function(var) else f
    if f.is_rational_function(var) and not f.is_polynomial(var):
        terms = sp.Add.make_args(sp.apart(f, var))
    else:
        terms = sp.Add.make_args(sp.expand(f))
    out = sp.Integer(0)
    for term in terms:
        # Constants (pi, E, the geometry symbols) stay outside: SymPy's rational integrator is
        # much faster over the rationals than over an expression domain.
        k, g = term.as_independent(var, as_Add=False)
        out += k * _antiderivative_between(g, var, a, b)
    return out


@functools.lru_cache(maxsize=4096)
def _antiderivative_between(g, var, a, b):
    # Partial fractions of a tapered or polynomial profile leave powers of linear factors,
    # (p*l + q)**n: their antiderivative is immediate, and SymPy's general integrator slow.
    base, n = g.as_base_exp()
    if n.is_Integer and base.is_polynomial(var) and sp.degree(base, var) == 1:
        slope = sp.diff(base, var)
        F = sp.log(base) / slope if n == -1 else base ** (n + 1) / ((n + 1) * slope)
        return F.subs(var, b) - F.subs(var, a)
    r = sp.integrate(g, (var, a, b), conds="none")
    if r.has(sp.Integral):
        raise _NoClosedForm(g)
    return r


class _NoClosedForm(Exception):
    pass


class _Timeout(BaseException):
    """A BaseException, so that no `except Exception` inside SymPy swallows it."""


def _with_timeout(fn, seconds, label=""):
    """Run fn() with a wall-clock bound, in any thread.

    fn runs in a worker thread; past the bound the waiting thread raises _Timeout in it (SymPy
    is pure Python, so it stops at its next bytecode) and, should it not stop, abandons it (a
    daemon thread) rather than wait: the caller never hangs. While it waits, a terminal shows
    the time spent against the bound (flexarm.progress).
    """
    box = {}
    # One stop request at a time, sent under `lock` only while the worker has neither finished
    # nor taken a request; on finishing, the worker withdraws any request still pending. Else a
    # late request fires in threading's own code after fn returned, and Python prints
    # "Exception in thread ..." on stderr. The handlers make no calls: nothing fires inside them.
    lock = threading.Lock()

    def finish():
        while True:
            try:
                with lock:
                    box["done"] = True
                    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(threading.get_ident()), None)
                return
            except _Timeout:
                box["timeout"] = True

    def work():
        try:
            try:
                box["value"] = fn()
            except _Timeout:
                box["timeout"] = True
            except BaseException as exc:  # handed to the caller, in its own thread
                box["error"] = exc
            finally:
                finish()
        except _Timeout:                  # fired on the way into finish (then it is spent)
            box["timeout"] = True

    worker = threading.Thread(target=work, name="flexarm-symbolic", daemon=True)
    worker.start()
    deadline = time.monotonic() + seconds
    with progress.bar(seconds, f"{label}closed form (SymPy)", unit="s",
                      bar_format="{desc}: {bar} {n:.1f}/{total:g} s (then quadrature)") as shown:
        while worker.is_alive() and (left := deadline - time.monotonic()) > 0:
            worker.join(min(left, tol.PROGRESS_POLL_S))
            shown.update(seconds - max(deadline - time.monotonic(), 0.0) - shown.n)
    for _ in range(tol.SYMBOLIC_STOP_ATTEMPTS):
        with lock:
            if box.get("done") or "timeout" in box:
                break
            # never inside an import (SymPy imports lazily): an exception raised there leaves
            # the import lock held and the next import of this thread waits for ever
            if not _imp.lock_held():
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(worker.ident), ctypes.py_object(_Timeout))
        worker.join(tol.SYMBOLIC_STOP_WAIT_S)
    worker.join(tol.SYMBOLIC_STOP_WAIT_S)
    if "timeout" in box or not box.get("done"):
        raise _Timeout()          # stopped, or abandoned (a daemon thread): its result is not used
    if "error" in box:
        raise box["error"]
    return box["value"]


def _segs(profile):
    return [(sp.Rational(repr(s.start)), sp.Rational(repr(s.end)), s.expr) for s in profile.segments]


def _to_float(e) -> float:
    v = complex(sp.N(e, 30))
    if abs(v.imag) > 1e-12 * max(1.0, abs(v.real)) or not math.isfinite(v.real):
        raise _NoClosedForm(e)
    return v.real


# --------------------------------------------------------------------------- numeric fallback

def _scalar_function(profile):
    """profile(x) for one float x: one math-module lambdify per segment, made once."""
    pieces = [(seg.end, sp.lambdify(l, seg.expr, "math")) for seg in profile.segments]

    def f(x):
        for end, g in pieces:
            if x <= end:
                return float(g(x))
        return float(pieces[-1][1](x))
    return f


class _Quadrature:
    """Adaptive quadrature (scipy.quad) over a link, piecewise at the profiles' breaks.

    What quad warns about (a subdivision limit reached, roundoff) goes into `notes`, not stderr."""

    def __init__(self, link, notes=None):
        self.notes = notes if notes is not None else []
        self.ei = _scalar_function(link.EI) if link.EI is not None else None
        self.G = _scalar_function(link.weight)
        ends = [s.end for s in link.weight.segments]
        ends += [s.end for s in link.EI.segments] if link.EI is not None else []
        self.brk = sorted({0.0, link.length, *ends})

    def quad(self, f, a, b):
        from scipy import integrate as spi     # the fallback only: scipy costs a second to import
        pts = [p for p in self.brk if a < p < b]
        if len(pts) >= tol.QUAD_LIMIT // 2:
            # quad takes at most `limit` break points (a CAD export's stepped EI has hundreds):
            # then one quad per piece, each with the whole subdivision budget
            ends = [a, *pts, b]
            return sum(self.quad(f, lo, hi) for lo, hi in zip(ends[:-1], ends[1:]))
        with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
            warnings.simplefilter("always")
            v, _ = spi.quad(f, a, b, points=pts or None, limit=tol.QUAD_LIMIT,
                            epsabs=tol.QUAD_EPSABS, epsrel=tol.QUAD_EPSREL)
        for w in caught:
            note = f"quadrature: {str(w.message).split('.')[0]}; the numbers may be inaccurate"
            if note not in self.notes:
                self.notes.append(note)
        return v

    def W(self, x):
        return self.quad(lambda s: self.G(s) * (x - s), 0.0, x) if x > 0 else 0.0

    def integral(self, f):
        return sum(self.quad(f, a, b) for a, b in zip(self.brk[:-1], self.brk[1:]))


def _numeric(link, label="", notes=None):
    """The same integrals by adaptive quadrature: compliance and sensitivity."""
    q = _Quadrature(link, notes)
    ei, W = q.ei, q.W
    integrands = [lambda x: 1.0 / ei(x), lambda x: x / ei(x), lambda x: x * x / ei(x)]
    if not link.weight.is_zero:       # the weight's integrals hold a quadrature inside: the slow ones
        integrands += [lambda x: W(x) / ei(x), lambda x: x * W(x) / ei(x)]
    values = []
    with progress.bar(len(integrands) + bool(link.gauges), f"{label}quadrature",
                      unit="integral") as shown:
        for f in integrands:
            values.append(q.integral(f))
            shown.update()
        I0, I1, I2, IW0, IW1 = values + [0.0] * (5 - len(values))
        C = np.array([[I2, I1, IW1], [I1, I0, IW0]])
        S = None
        if link.gauges:
            S = np.array([[g.offset / ei(g.at) * v for v in (g.at, 1.0, W(g.at))] for g in link.gauges])
            shown.update()
    return C, S


def _numeric_c33(link, notes=None) -> float:
    if link.weight.is_zero:
        return 0.0
    q = _Quadrature(link, notes)
    return q.integral(lambda x: q.W(x) ** 2 / q.ei(x))


def _numeric_weight(link) -> tuple[float, float]:
    """(total, moment about the root) of a link's own weight, by quadrature."""
    q = _Quadrature(link)
    return q.integral(q.G), q.W(link.length)


def _own_weight(G_segs, L) -> tuple:
    """(integral G dl, A = integral G (L - l) dl) in closed form, segment by segment."""
    total = sp.Add(*(_definite(g, l, a, b) for a, b, g in G_segs))
    moment = sp.Add(*(_definite(sp.expand(g * (L - l)), l, a, b) for a, b, g in G_segs))
    return total, moment


def link_weight(link, *, timeout: float = tol.SYMBOLIC_TIMEOUT_S) -> tuple[float, float]:
    """(total, moment about the root) of a link's own weight: closed form, else quadrature."""
    try:
        def run():
            total, moment = _own_weight(_segs(link.weight), sp.Rational(repr(link.length)))
            return _to_float(total), _to_float(moment)
        return _with_timeout(run, timeout)
    except (_Timeout, _NoClosedForm, ZeroDivisionError, TypeError, ValueError, NotImplementedError):
        return _numeric_weight(link)


# --------------------------------------------------------------------------- per link

def link_beam(link, *, timeout: float = tol.SYMBOLIC_TIMEOUT_S, force_numeric: bool = False,
              label: str = "") -> LinkBeam:
    """Compliance, gauge sensitivity and Z constants of one `armfile.Link` (`label`, e.g.
    "link 2: ", names it on a progress bar)."""
    notes = []
    weight, moment = link_weight(link, timeout=timeout)
    if link.EI is None:
        Z = tuple(link.Z) if link.Z is not None else None
        return LinkBeam(None, None, Z, None, "file" if Z else "none", "none",
                        ("EI unknown: Z constants from the file (identified); no compliance",),
                        weight, moment, None)
    C = S = Zd = c33 = None
    method = "symbolic"
    if not force_numeric:
        try:
            def run():
                gauges = [(sp.Rational(repr(g.at)), sp.Rational(repr(g.offset))) for g in link.gauges] or None
                sym = derive_symbolic(_segs(link.EI), _segs(link.weight), gauges, simplify=False)
                Cn = np.array([[_to_float(v) for v in sym.compliance.row(r)] for r in range(2)])
                Sn = (None if sym.sensitivity is None else
                      np.array([[_to_float(v) for v in sym.sensitivity.row(r)] for r in range(2)]))
                Zn = None if sym.Z is None else tuple(_to_float(z) for z in sym.Z)
                return Cn, Sn, Zn, _to_float(sym.c33)
            C, S, Zd, c33 = _with_timeout(run, timeout, label)
        except _Timeout:
            notes.append(f"SymPy found no closed form within {timeout:g} s: adaptive quadrature used")
            method = "numeric"
        except (_NoClosedForm, ZeroDivisionError, TypeError, ValueError, NotImplementedError) as exc:
            notes.append(f"SymPy left an integral unevaluated ({type(exc).__name__}): adaptive quadrature used")
            method = "numeric"
    if C is None:
        method = "numeric"
        C, S = _numeric(link, label, notes)
        c33 = _numeric_c33(link, notes)
    if Zd is None and S is not None:
        try:
            with np.errstate(all="ignore"):
                Zd = tuple(float(z) for z in z_from(C, S))
        except np.linalg.LinAlgError:
            _refuse(link, "the gauges' strains cannot be solved for the tip loads in double precision "
                    "(singular sensitivity: an offset or EI far out of range?)")
    for what, v in (("compliance", C), ("gauge sensitivity", S), ("Z constants", Zd),
                    ("own weight", (weight, moment)), ("weight compliance c33", c33)):
        if v is not None and not np.all(np.isfinite(np.asarray(v, dtype=float))):
            _refuse(link, f"its {what} is not finite in double precision (length, EI, offsets or "
                    "weight out of range: use other units)")
    if link.Z is not None:
        Z, src = tuple(link.Z), "file"
        notes.append("Z from the file (identified) overrides the derived one")
    else:
        Z, src = Zd, "derived" if Zd is not None else "none"
    return LinkBeam(C, S, Z, Zd, src, method, tuple(notes), weight, moment, c33)


def _refuse(link, message):
    where = link.origin or "link"
    raise InputError(f"{where}: {message}")


def arm_beams(arm, **kw) -> list[LinkBeam]:
    return [link_beam(k, label=f"{arm.name} link {i}: ", **kw) for i, k in enumerate(arm.links, 1)]


# --------------------------------------------------------------------------- closed forms

def uniform_symbols():
    """Symbols of a uniform link: L, H1, H2, U1, U2, EI, G (for eqs. 2.17-2.22)."""
    return sp.symbols("L H_1 H_2 U_1 U_2 EI G", positive=True)


def uniform_symbolic() -> SymbolicLink:
    """The model of a uniform link in the geometry symbols, derived (not typed in)."""
    L, H1, H2, U1, U2, EI, G = uniform_symbols()
    return derive_symbolic([(0, L, EI)], [(0, L, G)], ((H1, U1), (H2, U2)))


def general_symbolic() -> SymbolicLink:
    """The model of a link with arbitrary EI(l), G(l) (eqs. 2.7-2.16): the Castigliano integrals
    stay unevaluated, each load's coefficient in an integral of its own."""
    L, H1, H2, U1, U2, _, _ = uniform_symbols()
    EI, G = sp.Function("EI"), sp.Function("G")
    U = energy([(0, L, EI(l))], [(0, L, G(l))])

    def split(expr):
        out = sp.Integer(0)
        for term in sp.Add.make_args(expr):
            f, lim = term.function, term.limits
            for part in sp.Add.make_args(sp.expand(f)):
                rest, load = part.as_independent(Ft, M0, c, T, as_Add=False)
                out += load * sp.Integral(rest, *lim)
        return out

    D, dth, tors = (split(_castigliano(U, v)) for v in (Ft, M0, T))
    C = sp.Matrix([[sp.diff(D, v) for v in LOADS], [sp.diff(dth, v) for v in LOADS]])
    rows = []
    for H, Ug in ((H1, U1), (H2, U2)):
        M_H = -Ft * H - M0 - c * sp.Integral(G(t) * (H - t), (t, 0, H))
        rows.append([sp.diff(-M_H * Ug / EI(H), v) for v in LOADS])
    S = sp.Matrix(rows)
    return SymbolicLink(U, D, dth, tors, C, S, z_from(C, S, simplify=False))
