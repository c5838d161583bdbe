"""SymPy -> C99 expressions, in double or in float (the float variant must stay in float on a
Cortex-M4F: f-suffixed literals and sinf/cosf/atan2f/sqrtf, nothing promoted to double)."""
from __future__ import annotations

import sympy as sp
from sympy.codegen.ast import float32, float64, real
from sympy.printing.c import C99CodePrinter


class KinematicsCPrinter(C99CodePrinter):
    def __init__(self, constants: dict, precision: str = "double", int_symbols=()):
        ctype = {"double": float64, "float": float32}[precision]
        super().__init__({"type_aliases": {real: ctype}})
        self._constants = constants
        self._float = precision == "float"
        self._ints = set(int_symbols)     # int parameters (branch), cast to the variant's type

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

    def _sqrt(self):
        return "sqrtf" if self._float else "sqrt"
