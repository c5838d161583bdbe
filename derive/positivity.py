"""Whether a profile expression is positive (EI) or non-negative (G) on a whole segment.

Sampling misses a dip between two sample points (EI = 1e6*((l-15.05)**2 - 1e-4) is negative on
0.02 of a 20 in link) and a pole or a double root that no sample hits. This decides the sign
with interval arithmetic (mpmath.iv, outward rounding): a box [lo, hi] whose enclosure is
> 0 (>= 0) is settled; otherwise its midpoint is evaluated (a value <= 0 there is a proven
counterexample, named by place) and the box is halved. A box narrower than BOX_REL of the link
that stays unsettled holds a zero or a pole: refused with that place. Nothing is sampled.
"""
from __future__ import annotations

import mpmath
import sympy as sp

from flexarm import tolerances as tol

iv = mpmath.iv


class _Unsettled(Exception):
    """The enclosure on this box is not finite or not real (a pole, a log of <= 0 inside)."""


def _number(e) -> "iv.mpf":
    if e.is_Rational:
        return iv.mpf(int(e.p)) / iv.mpf(int(e.q))
    if e is sp.pi:
        return iv.pi
    v = mpmath.mpf(str(sp.N(e, 40)))
    return iv.mpf([v * (1 - mpmath.mpf(10) ** -30), v * (1 + mpmath.mpf(10) ** -30)])


_FUNCTIONS = {sp.exp: iv.exp, sp.sin: iv.sin, sp.cos: iv.cos, sp.tan: iv.tan}


def _enclose(e, x, var):
    if e == var:
        return x
    if e.is_Number or e.is_NumberSymbol:
        return _number(e)
    if e.is_Add:
        out = iv.mpf(0)
        for a in e.args:
            out = out + _enclose(a, x, var)
        return out
    if e.is_Mul:
        out = iv.mpf(1)
        for a in e.args:
            out = out * _enclose(a, x, var)
        return out
    if e.is_Pow:
        base, ex = _enclose(e.base, x, var), e.exp
        if ex.is_Integer:
            if ex < 0 and base.a <= 0 <= base.b:
                raise _Unsettled
            return base ** int(ex)
        if base.a <= 0:
            raise _Unsettled
        return iv.exp(_enclose(ex, x, var) * iv.log(base))
    if isinstance(e, sp.log):
        arg = _enclose(e.args[0], x, var)
        if arg.a <= 0:
            raise _Unsettled
        return iv.log(arg)
    fn = _FUNCTIONS.get(type(e))
    if fn is not None:
        return fn(_enclose(e.args[0], x, var))
    raise TypeError(f"no interval rule for {type(e).__name__}")


def first_violation(expr, var, start: float, end: float, *, strict: bool, scale: float):
    """None if expr > 0 (strict) or >= 0 on [start, end], and finite and real; else
    (l, value) with value the expression there (complex or inf or nan where not real/finite),
    or (l, None) where a zero or a pole could be neither excluded nor placed exactly."""
    point = sp.lambdify(var, expr, "mpmath")
    width_min = tol.PROFILE_BOX_REL * max(1.0, scale)
    boxes = [(float(start), float(end))]
    budget = tol.PROFILE_MAX_BOXES
    with mpmath.workprec(80):
        while boxes:
            lo, hi = boxes.pop()
            try:
                r = _enclose(expr, iv.mpf([lo, hi]), var)
                if r.b < mpmath.inf and (r.a > 0 or (not strict and r.a >= 0)):
                    continue
            except (_Unsettled, ZeroDivisionError, ValueError, ArithmeticError):
                pass
            mid = (lo + hi) / 2
            try:
                v = complex(point(mpmath.mpf(mid)))
            except (ZeroDivisionError, ValueError, ArithmeticError):
                v = complex("nan")
            if v != v or abs(v.imag) > 0 or abs(v.real) == float("inf") \
                    or v.real < 0 or (strict and v.real == 0):
                return mid, v
            budget -= 1
            if hi - lo <= width_min or budget <= 0:
                return mid, None
            boxes += [(mid, hi), (lo, mid)]
    return None
