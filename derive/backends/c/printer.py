"""SymPy -> C99 expressions, in double or in float (the float variant must stay in float on a
Cortex-M4F: f-suffixed literals and sinf/cosf/atan2f/sqrtf, nothing promoted to double).
Angle wraps print as a call of the template's `<arm>_wrap[_f]`, clamps as comparisons: neither
costs a library call in the usual case."""
from __future__ import annotations

import sympy as sp
from sympy.codegen.ast import float32, float64, real
from sympy.printing.c import C99CodePrinter

from flexarm.derive import ir


class KinematicsCPrinter(C99CodePrinter):
    def __init__(self, constants: dict, precision: str = "double", int_symbols=(), wrap="wrap"):
        ctype = {"double": float64, "float": float32}[precision]
        super().__init__({"type_aliases": {real: ctype}})
        self._constants = constants
        self._float = precision == "float"
        self._ints = set(int_symbols)     # int parameters (branch), cast to the variant's type
        self._wrap = wrap                 # name of the (-pi, pi] wrap helper the template defines

    @property
    def ctype(self) -> str:
        return "float" if self._float else "double"

    def literal(self, value: float) -> str:
        text = repr(float(value))
        if "e" not in text and "." not in text and "inf" not in text and "nan" not in text:
            text += ".0"
        if self._float:
            text = repr(float(f"{float(value):.9g}")) if "e" in text else text
            return text + "F"
        return text

    def max_literal(self) -> str:
        """The largest finite value of the variant's type."""
        return "FLT_MAX" if self._float else "DBL_MAX"

    def _print_Symbol(self, expr):
        if expr in self._constants:
            return self.literal(self._constants[expr])
        if expr in self._ints:
            return f"(({self.ctype}){expr.name})"
        return super()._print_Symbol(expr)

    def _print_Float(self, expr):
        return self.literal(float(expr))

    def _print_Integer(self, expr):
        # Integers as floating literals keep every operation in the variant's precision.
        return self.literal(float(int(expr)))

    def _print_Pow(self, expr):
        base, exp = expr.args
        if exp == sp.S.Half:
            return f"{self._sqrt()}({self._print(base)})"
        if exp.is_Integer and 1 < int(exp) <= 4:
            b = self.parenthesize(base, sp.printing.precedence.PRECEDENCE["Mul"] + 1)
            return "*".join([b] * int(exp))
        if exp == -1:
            return f"{self.literal(1.0)}/{self.parenthesize(base, sp.printing.precedence.PRECEDENCE['Mul'])}"
        return super()._print_Pow(expr)

    def _print_Function(self, expr):
        if isinstance(expr, ir.WrapInput) and self.ctype == "float":
            # reduced in float alone (Cody-Waite): no double arithmetic on a float-only FPU
            return f"{self._wrap[:-2]}_input_f({self._print(expr.args[0])})"
        if isinstance(expr, ir.Wrap):
            return f"{self._wrap}({self._print(expr.args[0])})"
        if isinstance(expr, ir.Select):
            c, a, b = (self._print(v) for v in expr.args)
            return f"({c} >= {self.literal(0.0)} ? {a} : {b})"
        return super()._print_Function(expr)

    def _print_Max(self, expr):
        # max(t, 0) as a comparison, not fmax (a library call); NaN gives the number, as fmax.
        if len(expr.args) == 2 and all(a.is_Atom for a in expr.args):
            x, c = sorted(expr.args, key=lambda a: bool(a.is_Number))
            xs, cs = self._print(x), self._print(c)
            return f"({xs} > {cs} ? {xs} : {cs})"
        return super()._print_Max(expr)

    def _sqrt(self):
        return "sqrtf" if self._float else "sqrt"
