"""The math-library calls a generated C function makes, read from the IR it was printed from
(flexarm.derive.ir), and the C of the benchmark floors: functions that make exactly those calls
and nothing else.

Two floors, because the closed form's calls are not independent: the IK's square root needs
the wrist point's sincos, its elbow sincos needs two atan2s, and so on.
- `chained`: every call waits for the results of the calls its argument depends on in the
  generated code (the argument is the prepared value plus those results: one add per edge).
  That is the least any code with these calls and this data flow can take: the floor.
- independent: the same calls with prepared arguments only, so the CPU overlaps them freely; a
  throughput bound no implementation of this data flow reaches, reported for comparison.
sin and cos of one argument are one sincos node: GCC merges them into one sincos call at -O2,
in the generated code as in the floors.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from flexarm.derive import ir

MATH = ("sin", "cos", "atan2", "sqrt", "tan", "asin", "acos", "atan", "exp", "log", "pow",
        "hypot", "sinh", "cosh", "tanh")
# How many argument values each call reads.
ARITY = {"sincos": 1, "atan2": 2, "pow": 2, "hypot": 2}


@dataclass(frozen=True)
class Node:
    fn: str             # 'sincos', 'atan2', 'sqrt', ...
    arg: str            # argument text (first argument's dependencies drive the chain)
    deps: frozenset     # indices of the calls whose results flow into the argument directly


@dataclass(frozen=True)
class Calls:
    function: str
    nodes: tuple

    @property
    def counts(self) -> dict:
        out = {}
        for nd in self.nodes:
            out[nd.fn] = out.get(nd.fn, 0) + 1
        return out

    @property
    def total(self) -> int:
        return len(self.nodes)

    @property
    def edges(self) -> int:
        return sum(len(nd.deps) for nd in self.nodes)

    def text(self) -> str:
        return ", ".join(f"{v} {k}" for k, v in sorted(self.counts.items()))


def _call(e):
    """(kind, arguments) of the library call the C printer makes of `e`, else None: a named
    function of MATH; a square root (exponent +-1/2: sqrt, or 1/sqrt); pow for the exponents
    KinematicsCPrinter does not turn into products or a division (integers -1 and 2..4)."""
    if isinstance(e, sp.Pow):
        if e.exp in (sp.S.Half, -sp.S.Half):
            return "sqrt", (e.base,)
        if e.exp.is_Integer and (int(e.exp) == -1 or 1 < int(e.exp) <= 4):
            return None
        return "pow", (e.base, e.exp)
    name = getattr(e.func, "__name__", "")
    if isinstance(e, sp.Function) and name in MATH:
        return name, tuple(e.args)
    return None


def math_calls(fn, name: str | None = None) -> Calls:
    """The call graph of one function of the IR (flexarm.derive.ir.Function, lowered and
    scheduled: what the C backend prints statement by statement): each call with the calls whose
    results flow into its arguments directly or through temporaries. sin and cos of one argument
    are one sincos node (GCC merges them at -O2); a lone sin or cos stays what it is."""
    nodes: list = []                 # [kind, arg, deps]
    keys: dict = {}                  # (kind, args) -> node index; sin/cos of one arg share one
    seen: dict = {}                  # sincos index -> {"sin", "cos"} the code uses
    temp_deps: dict = {}             # temporary -> calls flowing into it directly

    def deps_of(e) -> frozenset:
        if isinstance(e, sp.Symbol):
            return temp_deps.get(e, frozenset())
        call = _call(e)
        if call is not None:
            return frozenset({node(*call)})
        return frozenset().union(*(deps_of(a) for a in e.args))

    def node(kind: str, args: tuple) -> int:
        merged = "sincos" if kind in ("sin", "cos") else kind
        key = (merged, args)
        if key not in keys:
            deps = frozenset().union(*(deps_of(a) for a in args))
            keys[key] = len(nodes)
            nodes.append([merged, ", ".join(map(str, args)), deps])
        if merged == "sincos":
            seen.setdefault(keys[key], set()).add(kind)
        return keys[key]

    for st in fn.body:
        if isinstance(st, ir.Guard):
            deps_of(st.condition)
        else:
            temp_deps[st.target] = deps_of(st.expr)
    for _, exprs in fn.outputs:
        for e in exprs:
            deps_of(e)
    out = []
    for i, (kind, arg, deps) in enumerate(nodes):
        if kind == "sincos" and len(seen[i]) == 1:
            kind = next(iter(seen[i]))
        out.append(Node(kind, arg, deps))
    return Calls(name or fn.name, tuple(out))


def arm_ir(name: str, lengths) -> dict:
    """The IR functions of a generated arm by name ('fk', 'ik' or 'jacobian'): the derivation
    that wrote its C, for these link lengths."""
    from flexarm.derive import codegen
    mod = codegen.kinematics_module(name, lengths, header="")
    return {f.name: f for f in mod.functions}


def floor_arguments(calls: Calls) -> int:
    return sum(ARITY.get(nd.fn, 1) for nd in calls.nodes)


def call_lines(calls: Calls, chained: bool) -> tuple[list, list]:
    """C statements making the calls on the argument row `a` (chained: each first argument plus
    the results it depends on), and the names of their results (sin and cos for a sincos)."""
    lines, results, k = [], [], 0
    for j, nd in enumerate(calls.nodes):
        dep = "".join(f" + r{d}" for d in sorted(nd.deps)) if chained else ""
        if nd.fn == "sincos":
            lines.append(f"const double x{j} = a[{k}]{dep};")
            lines.append(f"const double r{j} = sin(x{j}), c{j} = cos(x{j});")
            results.append((f"r{j}", f"c{j}"))
        elif nd.fn == "sqrt":
            lines.append(f"const double r{j} = sqrt(fabs(a[{k}]{dep}));")
            results.append((f"r{j}",))
        elif ARITY.get(nd.fn, 1) == 2:
            lines.append(f"const double r{j} = {nd.fn}(a[{k}]{dep}, a[{k + 1}]);")
            results.append((f"r{j}",))
        else:
            lines.append(f"const double r{j} = {nd.fn}(a[{k}]{dep});")
            results.append((f"r{j}",))
        k += ARITY.get(nd.fn, 1)
    return lines, results


def floor_c(calls: Calls, symbol: str, chained: bool) -> str:
    """C of `double symbol(const double *args, long m, long reps)`: for each of m argument rows
    (floor_arguments(calls) values each), the calls, reps times; returns the sum of results."""
    width = max(floor_arguments(calls), 1)
    calls_made, results = call_lines(calls, chained)
    lines = calls_made + [f"acc += {' + '.join(r)};" for r in results]
    body = "\n            ".join(lines)
    kind = "chained as in the generated code" if chained else "independent"
    return f"""#include <math.h>
/* Floor of {calls.function} ({kind}): {calls.text()}. */
double {symbol}(const double *args, long m, long reps)
{{
    double acc = 0.0;
    long r, i;
    for (r = 0; r < reps; ++r) {{
        for (i = 0; i < m; ++i) {{
            const double *a = args + i * {width};
            {body}
        }}
    }}
    return acc;
}}
"""


def thesis_calls(n_links: int) -> Calls | None:
    """The calls of the thesis' closed-form IK, eqs. (4.15)-(4.17), with their data flow: what a
    direct transcription of the thesis would call (None where the thesis gives no closed form).

    3 links: sincos(phi - dth3) for the wrist (K1, K4); sqrt(K5^2 + K6^2 - K7^2), which needs
    the wrist; theta2 = 2 atan2(K6 +- sqrt, K5 + K7); sincos(theta2 + dth1) for K2, K3;
    theta1 = atan2(K1, -K4) - atan2(K2, K3). 2 links: the same without the wrist sincos.
    """
    if n_links not in (2, 3):
        return None
    w = 1 if n_links == 3 else 0
    nodes = [Node("sincos", "phi - dth3", frozenset())] if w else []
    nodes += [Node("sqrt", "K5^2 + K6^2 - K7^2", frozenset({0}) if w else frozenset()),
              Node("atan2", "K6 +- sqrt, K5 + K7", frozenset({w})),
              Node("sincos", "theta2 + dth1", frozenset({w + 1})),
              Node("atan2", "K1, -K4", frozenset({0}) if w else frozenset()),
              Node("atan2", "K2, K3", frozenset({w + 2}))]
    return Calls(f"thesis IK, {n_links} links", tuple(nodes))


def floor_call_c(calls: Calls, symbol: str, n_out: int) -> str:
    """C of `int symbol(const double *a, double *out)`, in a translation unit of its own: the
    calls of `floor_c` (chained) for one row of arguments, results written to out[0..n_out).

    The inline floors run in the timing loop itself; the generated function and CasADi's are
    reached through a call that reads and writes arrays. This floor is reached the same way, by
    the same timing loop, so the ratio to it compares function bodies.
    """
    lines, grouped = call_lines(calls, True)
    results = [r for group in grouped for r in group]
    for i in range(n_out):
        lines.append(f"out[{i}] = {' + '.join(results[i::n_out] or ['0.0'])};")
    body = "\n    ".join(lines)
    return f"""#include <math.h>
/* Floor of {calls.function}, called as a function: {calls.text()}. */
int {symbol}(const double *a, double *out)
{{
    {body}
    return 0;
}}
"""


# ------------------------------------------------------------ the calls' real arguments

REC = "fa_rec_"


def recording_source(source: Path, functions: list[str]) -> str:
    """A translation unit compiling the generated C file `source` with every math-library call
    sent through a recorder (`recorder_c`) and the named public functions renamed REC + name, to
    be linked beside the original: the preprocessor renames, after <math.h> has declared the
    real functions (the generated file's own include of it is then skipped)."""
    decls = "".join(f"double {REC}{fn}({', '.join(['double'] * ARITY.get(fn, 1))});\n"
                    f"float {REC}{fn}f({', '.join(['float'] * ARITY.get(fn, 1))});\n"
                    for fn in MATH)
    renames = [f"#define {fn}{f} {REC}{fn}{f}\n" for fn in MATH for f in ("", "f")]
    renames += [f"#define {name} {REC}{name}\n" for name in functions]
    return ("#include <math.h>\n" + decls + "".join(renames)
            + f'#include "{Path(source).resolve().as_posix()}"\n')


def recorder_c(arm: str, n_links: int) -> str:
    """C of the recorders and of `bench_record_fk` / `bench_record_ik`: run the recording copy
    of the arm's double fk / ik over m cases and return every call made, in order, as
    (function index into MATH, first argument, second argument) and the count per case."""
    defs = []
    for i, fn in enumerate(MATH):
        ar = ARITY.get(fn, 1)
        params = ", ".join(f"double a{j}" for j in range(ar))
        second = "a1" if ar == 2 else "0.0"
        args = ", ".join(f"a{j}" for j in range(ar))
        defs.append(f"double {REC}{fn}({params}) {{ put({i}, a0, {second}); return {fn}({args}); }}")
        fparams = ", ".join(f"float a{j}" for j in range(ar))
        defs.append(f"float {REC}{fn}f({fparams}) {{ return {fn}f({args}); }}")
    ik = f"""
int {REC}{arm}_ik(const double *pose, const double *D, const double *T, int branch, double *q);
long bench_record_ik(const double *pose, const double *D, const double *T, const int *branch,
                     long m, int *fn, double *args, long cap, long *count)
{{
    double q[{n_links}] = {{0}};     /* a redundant arm's seed: zeros, as the timed calls' default */
    long i, start;
    rec_fn = fn; rec_args = args; rec_cap = cap; rec_n = 0;
    for (i = 0; i < m; ++i) {{
        start = rec_n;
        (void){REC}{arm}_ik(pose + 3 * i, D + i * {n_links}, T + i * {n_links}, branch[i], q);
        count[i] = rec_n - start;
    }}
    return rec_n;
}}
"""
    return f"""#include <math.h>
/* Recorders for bench/run.py: the arguments of every math-library call of the arm's code. */
static int *rec_fn;
static double *rec_args;
static long rec_cap, rec_n;

static void put(int fn, double a, double b)
{{
    if (rec_n < rec_cap) {{
        rec_fn[rec_n] = fn;
        rec_args[2 * rec_n] = a;
        rec_args[2 * rec_n + 1] = b;
    }}
    ++rec_n;
}}

{chr(10).join(defs)}

int {REC}{arm}_fk(const double *q, const double *D, const double *T, double *pose);
long bench_record_fk(const double *q, const double *D, const double *T, long m, int *fn,
                     double *args, long cap, long *count)
{{
    double pose[3];
    long i, start;
    rec_fn = fn; rec_args = args; rec_cap = cap; rec_n = 0;
    for (i = 0; i < m; ++i) {{
        start = rec_n;
        (void){REC}{arm}_fk(q + i * {n_links}, D + i * {n_links}, T + i * {n_links}, pose);
        count[i] = rec_n - start;
    }}
    return rec_n;
}}
{ik}"""


def recorded_rows(calls: Calls, fn_ids, args, counts):
    """Floor argument rows (as `floor_c` reads them) holding the generated code's own arguments,
    one row per case: sin and cos of one argument are one sincos node, and where `floor_c` adds
    the results of the calls a call depends on, those results are taken off the argument first,
    so that the floor's call sees the generated code's argument (to rounding). None if a case's
    calls do not match the call graph (then the caller falls back to prepared ranges)."""
    import numpy as np
    kinds = [MATH[i] for i in fn_ids]
    rows, pos = [], 0
    for cnt in counts:
        seq = list(zip(kinds[pos:pos + cnt], args[pos:pos + cnt]))
        pos += cnt
        merged = []
        for fn, (a, b) in seq:
            if fn == "cos" and merged and merged[-1][0] == "sincos" and merged[-1][1] == a:
                continue
            merged.append(("sincos" if fn in ("sin", "cos") else fn, a, b))
        if [m[0] for m in merged] != [nd.fn if nd.fn not in ("sin", "cos") else "sincos"
                                       for nd in calls.nodes]:
            return None
        row, results = [], []
        for nd, (fn, a, b) in zip(calls.nodes, merged):
            a_floor = a - sum(results[d] for d in sorted(nd.deps))
            row.append(a_floor)
            if ARITY.get(nd.fn, 1) == 2:
                row.append(b)
            r = {"sincos": np.sin, "sin": np.sin, "cos": np.cos,
                 "sqrt": lambda v: np.sqrt(abs(v))}.get(fn)
            results.append(float(r(a)) if r else float(np.arctan2(a, b) if fn == "atan2" else 0.0))
        rows.append(row)
    return np.ascontiguousarray(np.array(rows, dtype=float))
