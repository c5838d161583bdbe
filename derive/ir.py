"""The one intermediate form every backend prints from.

A `Function` is inputs (named groups of symbols), a straight-line body of `Assign`s and
`Guard`s, and outputs (named groups of expressions). `lower` runs common-subexpression
elimination segment by segment: a guard splits the body, so no backend evaluates anything
after a guard (e.g. the square root after the reachability test) before the guard passed.
Backends never see un-cse'd math and never decide math; they only print it.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import sympy as sp

from flexarm.status import kinematics_codes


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


class WrapInput(Wrap):
    """An input angle wrapped as Wrap does, with 2*pi carried beyond the variant's precision.

    The float variant's own TWO_PI is 2*pi to 1.7e-7: reducing a float input of 1000 rad by it
    would miss the angle the caller meant by 3e-5 rad, more than float rounding. The float C
    variant reduces by 2*pi in three float parts (Cody-Waite, in float arithmetic alone, as a
    float-only FPU such as the Cortex-M4F's needs), which keeps float accuracy; the double
    variants, numpy and CasADi print it as Wrap."""
    nargs = 1


class Select(sp.Function):
    """`Select(c, a, b)`: a where c >= 0, else b (b also where c is NaN), as every backend
    computes it: a comparison and a choice, no library call. Used by the redundant arms' IK,
    whose choices (clamping a free link into its feasible arc, a branch, accepting a step) are
    data, not control flow, so the numpy, C and CasADi targets take the same ones."""
    nargs = 3


# Status codes shared by every backend (C enum, Python exceptions, CasADi status output): the
# kinematics' part of the one enumeration, flexarm.status.
STATUS = kinematics_codes()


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
class Barrier:
    """A boundary of common-subexpression elimination that stops nothing: `lower` does not inline
    what is assigned before it into what comes after (a long chain of stages stays linear)."""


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
    arm_sha256: str = ""             # of the arm file (the Python params carry it)
    effects: dict = field(default_factory=dict)   # carried / left out (flexarm.derive.effects); {} nominal
    inputs: tuple = ()               # run-time inputs of fk/ik/readings (payload, recording columns)
    base_frame: str = ""             # where the pose's frame sits in the URDF it came from (one line), or ""


def lower(fn: Function, inline: bool = True) -> Function:
    """cse per guard-delimited segment; outputs become plain symbols assigned last.

    inline=False: every statement is a segment of its own (cse within it only), for plans that
    name their intermediate values themselves and repeat stages (inlining those is exponential).
    """
    names = sp.numbered_symbols("t", real=True)
    segments, current = [], []
    for st in fn.body:
        if isinstance(st, (Guard, Barrier)):
            segments.append((current, st))
            current = []
        elif not inline:
            segments.append(([st], Barrier()))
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
        if isinstance(guard, Barrier):
            body += _cse_segment(stmts, [], names)
            continue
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


# ------------------------------------------------------------------------- latency scheduling

# Latencies in units of one floating-point add or multiply, for ordering only: what matters is
# that a library call costs much more than a flop, so terms waiting for one are added last.
LATENCY = {"call": 20, "sqrt": 5, "div": 4, "flop": 1, "select": 1}


def schedule(fn: Function) -> Function:
    """Re-associate every sum and product so that it waits as little as it can for late terms.

    cse leaves flat n-ary sums such as `a + b + c + t*d` that a backend evaluates left to right,
    in SymPy's canonical term order; when `t` is a library call's result, all n-1 additions then
    sit between that call and the next one. Here each Add and Mul becomes a tree of two-operand
    operations built greedily (the two operands ready first are combined first, as in Huffman
    coding), the inner nodes named temporaries so that SymPy cannot flatten them back. The value
    is the same sum in another order (roundings differ in the last bits); every backend prints
    this one order. Ready times count `LATENCY` units from the inputs. Then the statements are
    reordered so that independent library calls overlap (`_sibling_arguments_first`).
    """
    return _Scheduler(fn).run()


class _Scheduler:
    def __init__(self, fn: Function):
        self.fn = fn
        self.names = sp.numbered_symbols("u", real=True)
        self.ready = {s: 0 for _, syms in fn.inputs for s in syms}
        if fn.branch is not None:
            self.ready[fn.branch] = 0
        self.body: list = []
        self.named: dict = {}

    def run(self) -> Function:
        fn = self.fn
        for st in fn.body:
            if isinstance(st, Guard):
                e, _ = self.tree(st.condition)
                self.body.append(Guard(e, st.status))
            else:
                e, r = self.tree(st.expr)
                self.body.append(Assign(st.target, e))
                self.ready[st.target] = r
        keep = [e for _, exprs in fn.outputs for e in exprs]
        body = _prune(self.body, [s for e in keep for s in e.free_symbols])
        return Function(fn.name, fn.inputs, fn.outputs, tuple(_sibling_arguments_first(body)),
                        fn.branch)

    def temp(self, e, r):
        if e in self.named:                    # the same node built twice: one temporary
            return self.named[e]
        sym = next(self.names)
        self.body.append(Assign(sym, e))
        self.ready[sym] = r
        self.named[e] = sym
        return sym

    def operand(self, e, r):
        """A sum or product as the argument of a call or power gets a name (no re-flattening)."""
        return self.temp(e, r) if e.is_Add or e.is_Mul else e

    def tree(self, e):
        """(rebuilt expression, ready time); inner nodes are emitted as temporaries."""
        if e.is_Atom:
            return e, self.ready.get(e, 0)
        if e.is_Add:
            return self.combine(sp.Add, [self.tree(a) for a in e.args])
        if e.is_Mul:
            if any(a.is_Pow and a.exp.is_negative for a in e.args):
                # a quotient: keep its shape for the printer (a/b), name its parts
                args = [self.tree(a) for a in e.args]
                return (e.func(*(self.operand(a, r) for a, r in args)),
                        max(r for _, r in args) + LATENCY["div"])
            coeff, factors = e.as_coeff_mul()
            parts = [self.tree(a) for a in factors]
            if coeff == -1 and len(parts) > 1:
                # -(a*b): the sign stays outside, where a sum prints it as a subtraction
                node, r = self.combine(sp.Mul, parts)
                return -node, r
            if coeff != 1:
                # The coefficient goes on the earliest factor: its multiply is off the late path.
                k = min(range(len(parts)), key=lambda i: parts[i][1])
                a, r = parts[k]
                a = self.operand(a, r) if not a.is_Atom else a
                parts[k] = (coeff * a, r + LATENCY["flop"])
            return self.combine(sp.Mul, parts)
        args = [self.tree(a) for a in e.args]
        late = max((r for _, r in args), default=0)
        rebuilt = e.func(*(self.operand(a, r) for a, r in args))
        if e.is_Pow:
            if e.exp == sp.S.Half:
                return rebuilt, late + LATENCY["sqrt"]
            if e.exp.is_Integer and e.exp > 0:
                return rebuilt, late + LATENCY["flop"] * (int(e.exp) - 1)
            return rebuilt, late + LATENCY["div"]
        if isinstance(e, (sp.Max, sp.Min, Wrap, Select)):
            return rebuilt, late + LATENCY["select"]
        return rebuilt, late + LATENCY["call"]

    def combine(self, op, parts):
        """Huffman-style: repeatedly combine the two operands that are ready first."""
        heap = [(r, i, e) for i, (e, r) in enumerate(parts)]
        heapq.heapify(heap)
        count = len(heap)
        while len(heap) > 1:
            ra, _, a = heapq.heappop(heap)
            rb, _, b = heapq.heappop(heap)
            node = op(self.leaf(op, a, ra), self.leaf(op, b, rb))
            r = max(ra, rb) + LATENCY["flop"]
            if heap:
                node = self.temp(node, r)
            heapq.heappush(heap, (r, count, node))
            count += 1
        r, _, e = heap[0]
        return e, r

    def leaf(self, op, a, r):
        # SymPy would flatten a sum into a sum and a product into a product, and distribute a
        # number over a sum: such operands get a name.
        if a.is_Add or (op is sp.Mul and a.is_Mul):
            return self.temp(a, r)
        return a


def _is_call(e) -> bool:
    """A math-library call the backends emit as a call: the trigonometric functions (sqrt is an
    instruction, Wrap and Max are comparisons)."""
    return any(isinstance(a, (sp.sin, sp.cos, sp.tan, sp.atan2, sp.asin, sp.acos, sp.atan))
               for a in sp.preorder_traversal(e))


def _sibling_arguments_first(body: list) -> list:
    """Before a library call, the arithmetic of the next call's arguments when that call does not
    wait for this one (two atan2 after one square root, say).

    A CPU reads the instructions in program order, a library call's own (a hundred or more)
    included: arithmetic written after a call enters the machine only after all of them, so a
    second, independent call whose arguments are computed after the first waits for the first
    call's instructions and then for its own arithmetic. Computed before the first call, that
    arithmetic overlaps it. Statements only move up past one call, never past a guard.
    """
    body = list(body)
    calls = [i for i, st in enumerate(body) if isinstance(st, Assign) and _is_call(st.expr)]
    for a, b in zip(calls, calls[1:]):
        first, second = body[a], body[b]
        if any(isinstance(st, Guard) for st in body[a:b]):
            continue
        # what the first call's result flows into, between the two calls
        tainted = {first.target}
        for st in body[a + 1:b]:
            if st.expr.free_symbols & tainted:
                tainted.add(st.target)
        if second.expr.free_symbols & tainted:
            continue                                 # the second call waits for the first
        need, moved = set(second.expr.free_symbols), []
        for st in reversed(body[a + 1:b]):
            if st.target in need:
                need |= st.expr.free_symbols
                moved.append(st)
        moved.reverse()
        rest = [st for st in body[a + 1:b] if st not in moved]
        body[a:b] = moved + [first] + rest
    return body

