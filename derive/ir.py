"""The one intermediate form every backend prints from.

A `Function` is inputs (named groups of symbols), a straight-line body of `Assign`s and
`Guard`s, and outputs (named groups of expressions). `lower` runs common-subexpression
elimination segment by segment: a guard splits the body, so no backend evaluates anything
after a guard (e.g. the square root after the reachability test) before the guard passed.
Backends never see un-cse'd math and never decide math; they only print it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

class Wrap(sp.Function):
    """The angle congruent to the argument modulo 2*pi in (-pi, pi], as every backend computes it.

    "2*pi" is the backend precision's 2*pi (TWO_PI = 2*PI, PI the double or float nearest pi), so
    the result is an exact value: r = a - m*TWO_PI for the one integer m that puts r in
    (-PI, PI]. fmod(a, TWO_PI) is exact, and the one correction r -/+ TWO_PI for |r| in
    [PI, TWO_PI) is exact too (Sterbenz), so C double, C float, numpy and CasADi all get that
    value without a rounding of their own, and for |a| <= PI (the usual case) it is `a`.
    Cheaper than atan2(sin a, cos a) (three library calls) and, unlike C's remainder(), whose
    range is [-PI, PI], one-sided like atan2.
    """
    nargs = 1


# Status codes shared by every backend (C enum, Python exceptions, CasADi status output).
STATUS = {"OK": 0, "UNREACHABLE": 1, "NONFINITE": 2, "BAD_BRANCH": 3, "NO_CONVERGENCE": 4}


@dataclass(frozen=True)
class Assign:
    target: sp.Symbol
    expr: sp.Expr


@dataclass(frozen=True)
class Guard:
    """Go on only if `condition >= 0`; otherwise stop with `status`."""
    condition: sp.Expr
    status: str


@dataclass(frozen=True)
class Function:
    name: str
    inputs: tuple            # ((group name, (symbols...)), ...)
    outputs: tuple           # ((group name, (exprs...)), ...)
    body: tuple = ()
    branch: sp.Symbol | None = None   # an int input that must be +1 or -1


@dataclass(frozen=True)
class Module:
    """Everything a backend needs for one arm."""
    name: str
    n: int
    ik_method: str                   # 'closed-form' or 'numeric'
    functions: tuple                 # lowered Functions
    constants: dict                  # symbol -> float printed in place (link lengths)
    header: str                      # provenance text (hashes), printed as a comment
    params: dict = field(default_factory=dict)   # data for the constants header


def lower(fn: Function) -> Function:
    """cse per guard-delimited segment; outputs become plain symbols assigned last."""
    names = sp.numbered_symbols("t", real=True)
    segments, current = [], []
    for st in fn.body:
        if isinstance(st, Guard):
            segments.append((current, st))
            current = []
        else:
            current.append(st)
    out_syms, out_exprs = [], []
    for group, exprs in fn.outputs:
        for i, e in enumerate(exprs):
            sym = sp.Symbol(f"out_{group}_{i}", real=True)
            out_syms.append((group, sym))
            out_exprs.append(e)
    body = []
    for stmts, guard in segments:
        body += _cse_segment(stmts, [guard.condition], names, guard_status=guard.status)
    body += _cse_segment(current + [Assign(s, e) for (_, s), e in zip(out_syms, out_exprs)],
                         [], names)
    outputs = []
    for group, exprs in fn.outputs:
        outputs.append((group, tuple(s for g, s in out_syms if g == group)))
    body = _prune(_propagate_copies(body), [s for _, s in out_syms])
    return Function(fn.name, fn.inputs, tuple(outputs), tuple(body), fn.branch)


def substitute(fn: Function, values: dict) -> Function:
    """Put numbers in for symbols (an arm's lengths); SymPy folds the constant products."""
    vals = {k: sp.Float(float(v), 53) for k, v in values.items()}
    body = tuple(Guard(st.condition.xreplace(vals), st.status) if isinstance(st, Guard)
                 else Assign(st.target, st.expr.xreplace(vals)) for st in fn.body)
    outputs = tuple((g, tuple(e.xreplace(vals) for e in exprs)) for g, exprs in fn.outputs)
    return Function(fn.name, fn.inputs, outputs, body, fn.branch)


def _propagate_copies(body):
    """Drop `a = b` for symbols a, b (cse leaves the named targets as aliases of temporaries)."""
    alias, out = {}, []
    for st in body:
        if isinstance(st, Guard):
            out.append(Guard(st.condition.xreplace(alias), st.status))
            continue
        e = st.expr.xreplace(alias)
        if isinstance(e, sp.Symbol) and not st.target.name.startswith("out_"):
            alias[st.target] = e
            continue
        out.append(Assign(st.target, e))
    return out


def _prune(body, keep):
    """Dead-code elimination: C compiled with -Werror rejects unused locals."""
    needed = set(keep)
    out = []
    for st in reversed(body):
        if isinstance(st, Guard):
            needed |= st.condition.free_symbols
            out.append(st)
        elif st.target in needed:
            needed |= st.expr.free_symbols
            out.append(st)
    return out[::-1]


def used_symbols(fn: Function) -> set:
    used = set()
    for st in fn.body:
        used |= (st.condition if isinstance(st, Guard) else st.expr).free_symbols
    for _, exprs in fn.outputs:
        for e in exprs:
            used |= e.free_symbols
    return used


def _cse_segment(stmts, guard_exprs, names, guard_status=None):
    """cse over a segment's assignments plus its closing guard, keeping every target name.

    Targets assigned inside the segment are inlined first, so that every cse temporary depends
    only on inputs and earlier segments and can be computed at the top of the segment.
    """
    local = {}
    exprs = []
    for st in stmts:
        e = st.expr.xreplace(local)
        local[st.target] = e
        exprs.append(e)
    exprs += [g.xreplace(local) for g in guard_exprs]
    if not exprs:
        return []
    repl, reduced = sp.cse(exprs, symbols=names, order="canonical")
    out = [Assign(s, e) for s, e in repl]
    for st, e in zip(stmts, reduced):
        out.append(Assign(st.target, e))
    if guard_exprs:
        out.append(Guard(reduced[-1], guard_status))
    return out
