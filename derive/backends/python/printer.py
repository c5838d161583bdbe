"""SymPy -> numpy source; vectorised elementwise over leading array dimensions."""
from __future__ import annotations

import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from flexarm.derive import ir


class KinematicsPrinter(NumPyPrinter):
    """NumPy printer that prints the arm's constants (link lengths) as exact float literals."""

    def __init__(self, constants: dict):
        super().__init__({"fully_qualified_modules": True})
        self._constants = constants

    def _print_Symbol(self, expr):
        if expr in self._constants:
            return repr(float(self._constants[expr]))
        return super()._print_Symbol(expr)

    def _print_Max(self, expr):
        # Elementwise, unlike NumPyPrinter's amax over a stacked tuple.
        args = [self._print(a) for a in expr.args]
        out = args[0]
        for a in args[1:]:
            out = f"numpy.maximum({out}, {a})"
        return out

    def _print_Function(self, expr):
        if isinstance(expr, ir.Wrap):
            return f"_wrap({self._print(expr.args[0])})"   # defined by the module template
        if isinstance(expr, ir.Select):
            c, a, b = (self._print(v) for v in expr.args)
            return f"numpy.where({c} >= 0, {a}, {b})"
        return super()._print_Function(expr)

    def _print_Float(self, expr):
        return repr(float(expr))
