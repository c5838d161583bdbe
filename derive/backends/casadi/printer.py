"""SymPy -> CasADi SX: the CasADi backend's 'printer' builds graphs instead of text."""
from __future__ import annotations

import math

import casadi as ca
import sympy as sp

from flexarm.derive import ir

_UNARY = {sp.sin: ca.sin, sp.cos: ca.cos, sp.Abs: ca.fabs, sp.tan: ca.tan, sp.exp: ca.exp,
          sp.log: ca.log, sp.sign: ca.sign}


class SXPrinter:
    def __init__(self, env: dict):
        self.env = dict(env)            # sympy Symbol -> SX (inputs, constants, assigned values)

    def assign(self, sym, value):
        self.env[sym] = value

    def __call__(self, e):
        if e in self.env:
            return self.env[e]
        if e.is_Symbol:
            raise KeyError(f"no value for symbol {e}")
        if e.is_Number:
            return ca.SX(float(e))
        args = [self(a) for a in e.args]
        if e.is_Add:
            out = args[0]
            for a in args[1:]:
                out = out + a
            return out
        if e.is_Mul:
            out = args[0]
            for a in args[1:]:
                out = out * a
            return out
        if e.is_Pow:
            base, exp = args
            if e.exp == sp.S.Half:
                return ca.sqrt(base)
            if e.exp.is_Integer:
                return ca.constpow(base, int(e.exp))
            return ca.power(base, exp)
        if isinstance(e, ir.Wrap):
            # as ir.Wrap: exact fmod and one exact correction; SX if_else takes no short cut
            r = ca.fmod(args[0], 2 * math.pi)
            return ca.if_else(r > math.pi, r - 2 * math.pi,
                              ca.if_else(r <= -math.pi, r + 2 * math.pi, r))
        if isinstance(e, ir.Select):
            return ca.if_else(args[0] >= 0, args[1], args[2])
        if isinstance(e, sp.atan2):
            return ca.atan2(*args)
        if isinstance(e, sp.Max):
            out = args[0]
            for a in args[1:]:
                out = ca.fmax(out, a)
            return out
        for f, g in _UNARY.items():
            if isinstance(e, f):
                return g(*args)
        raise NotImplementedError(f"CasADi printer: {type(e).__name__}")
