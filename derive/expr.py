"""Whitelist parser for profile expressions in arm files.

An arm file is data. Its expressions are parsed with Python's `ast` (which parses, never runs)
and rebuilt node by node into SymPy objects; nothing reaches `eval` or an unrestricted
`sympify`. Anything outside the arm-file spec's list is an error naming what was found.

Allowed: numbers, the variable `l`, `pi`, `+ - * / **`, parentheses, and the functions
sqrt exp log sin cos tan (one positional argument each).

Terms (`parse_term`, arm-file spec *Terms*) use the same grammar with other variables instead of
`l` (q1..qn, tau1..taun, payload, sample, recording columns) and also `abs` and `sign`.
"""
from __future__ import annotations

import ast
import math
import warnings

import sympy as sp

from flexarm import tolerances as tol

l = sp.Symbol("l", nonnegative=True)   # distance from the link's free end

_FUNCTIONS = {"sqrt": sp.sqrt, "exp": sp.exp, "log": sp.log,
              "sin": sp.sin, "cos": sp.cos, "tan": sp.tan}
_NAMES = {"l": l, "pi": sp.pi}
_BINOPS = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b}


class ExpressionError(ValueError):
    """The text is not an expression of the whitelist; the message says what was found."""


def number(text_or_value) -> sp.Expr:
    """An exact rational for a decimal literal, so that symbolic integration stays exact."""
    if isinstance(text_or_value, bool):
        raise ExpressionError("a boolean is not a number")
    if isinstance(text_or_value, int):
        return sp.Integer(text_or_value)
    if isinstance(text_or_value, float):
        if not math.isfinite(text_or_value):
            raise ExpressionError(f"number {text_or_value!r} is not finite (too large for a float?)")
        return sp.Rational(repr(text_or_value))
    return sp.Rational(str(text_or_value))


def shorten(text: str, n: int = 60) -> str:
    """An expression as quoted in a one-line message."""
    return text if len(text) <= n else text[:n - 3] + "..."


def parse(text: str) -> sp.Expr:
    """Parse one profile expression in `l`; raise ExpressionError on anything not whitelisted."""
    return _parse(text, _NAMES, _FUNCTIONS)


_TERM_FUNCTIONS = {**_FUNCTIONS, "abs": sp.Abs, "sign": sp.sign}
TERM_FUNCTION_NAMES = frozenset(_TERM_FUNCTIONS)


def term_symbol(name: str) -> sp.Symbol:
    """The SymPy symbol of a term variable (real: q, tau, payload, sample and columns are numbers)."""
    return sp.Symbol(name, real=True)


def parse_term(text: str, variables) -> sp.Expr:
    """Parse a term's expression in the given variable names (plus pi and the term functions)."""
    names = {"pi": sp.pi, **{v: term_symbol(v) for v in variables}}
    return _parse(text, names, _TERM_FUNCTIONS)


def _parse(text: str, names: dict, functions: dict) -> sp.Expr:
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression string, got {type(text).__name__}")
    if len(text) > tol.MAX_EXPRESSION_CHARS:
        raise ExpressionError(f"expression longer than {tol.MAX_EXPRESSION_CHARS} characters")
    try:
        with warnings.catch_warnings():
            # e.g. "1if": Python warns on stderr before failing; the error message says it all
            warnings.simplefilter("ignore", SyntaxWarning)
            tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"syntax error in expression {shorten(text)!r}: {exc.msg}") from None
    return _build(tree.body, 0, names, functions)


def _build(node: ast.AST, depth: int, names: dict, functions: dict) -> sp.Expr:
    e = _node(node, depth, names, functions)
    # SymPy folds constants as it builds: log(0), 0**-1, tan(pi/2) are zoo, sqrt(-1) is I; no
    # backend can print or evaluate those, so a part that is one is refused where it appears.
    if e.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise ExpressionError(f"{ast.unparse(node)!r} is not a finite number")
    if e.is_number and e.is_extended_real is False:
        raise ExpressionError(f"{ast.unparse(node)!r} is not a real number")
    return e


def _magnitude_ok(base: sp.Expr, exp: sp.Expr) -> bool:
    """Whether a number raised to an integer stays within double range (|result| <= 1e308 and
    not below 1e-308 unless zero): SymPy computes exact powers digit by digit, so
    10**(64**5) would take minutes before anything else refuses it."""
    if not (base.is_Number and exp.is_Integer) or base == 0 or abs(base) == 1:
        return True
    digits = abs(int(exp)) * abs(math.log10(abs(float(base))))
    return digits <= 308


def _node(node: ast.AST, depth: int, names: dict, functions: dict) -> sp.Expr:
    if depth > tol.MAX_EXPRESSION_DEPTH:
        raise ExpressionError("expression nested too deeply")
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExpressionError(f"constant {node.value!r} is not a real number")
        return number(node.value)
    if isinstance(node, ast.Name):
        if node.id not in names:
            shown = sorted(names) if len(names) <= 12 else sorted(names)[:12] + ["..."]
            raise ExpressionError(f"unknown name {node.id!r} (allowed: " + ", ".join(shown)
                                  + "; functions " + ", ".join(sorted(functions)) + ")")
        return names[node.id]
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        inner = _build(node.operand, depth + 1, names, functions)
        return -inner if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.BinOp):
        a = _build(node.left, depth + 1, names, functions)
        b = _build(node.right, depth + 1, names, functions)
        if isinstance(node.op, ast.Pow):
            # An exact integer power is expanded by SymPy: bound it, or 9**9**9 would hang.
            if b.is_Integer and abs(int(b)) > tol.MAX_INT_EXPONENT:
                raise ExpressionError(f"integer exponent {b} beyond +-{tol.MAX_INT_EXPONENT}")
            if b.is_Number and not b.is_Integer and abs(float(b)) > tol.MAX_INT_EXPONENT:
                raise ExpressionError(f"exponent {b} beyond +-{tol.MAX_INT_EXPONENT}")
            if not b.is_number and a.is_number and abs(float(a)) > 1e6:
                raise ExpressionError("large base raised to a variable power")
            if not _magnitude_ok(a, b):
                raise ExpressionError(f"{ast.unparse(node)!r} is beyond double range")
            return a ** b
        op = _BINOPS.get(type(node.op))
        if op is None:
            raise ExpressionError(f"operator {type(node.op).__name__} is not allowed "
                                  "(allowed: + - * / **)")
        if isinstance(node.op, ast.Div) and b == 0:
            raise ExpressionError("division by zero")
        return op(a, b)
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in functions:
            what = node.func.id if isinstance(node.func, ast.Name) else ast.dump(node.func)[:40]
            raise ExpressionError(f"call of {what!r} is not allowed (allowed functions: "
                                  + ", ".join(sorted(functions)) + ")")
        if node.keywords or len(node.args) != 1:
            raise ExpressionError(f"{node.func.id}() takes exactly one argument")
        return functions[node.func.id](_build(node.args[0], depth + 1, names, functions))
    if isinstance(node, ast.Attribute):
        raise ExpressionError("attribute access is not allowed")
    if isinstance(node, ast.Subscript):
        raise ExpressionError("subscripts are not allowed")
    raise ExpressionError(f"{type(node).__name__} is not allowed in an expression")
