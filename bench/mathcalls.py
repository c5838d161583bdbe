"""The math-library calls a generated C function makes, read from its source, and the C of the
benchmark floors: functions that make exactly those calls and nothing else.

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

import re
from dataclasses import dataclass

MATH = ("sin", "cos", "atan2", "sqrt", "tan", "asin", "acos", "atan", "exp", "log", "pow",
        "hypot", "sinh", "cosh", "tanh")
_CALL = re.compile(r"\b(" + "|".join(MATH) + r")f?\s*\(")
_STATEMENT = re.compile(r"const\s+(?:double|float)\s+(\w+)\s*=\s*(.*?);", re.S)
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


def function_body(source: str, name: str) -> str:
    m = re.search(rf"^\w[\w\s\*]*\b{re.escape(name)}\s*\([^)]*\)\s*\{{", source, re.M)
    if not m:
        raise KeyError(f"no definition of {name} in the source")
    depth, i = 1, m.end()
    while depth:
        depth += {"{": 1, "}": -1}.get(source[i], 0)
        i += 1
    return source[m.end():i - 1]


def _outer_calls(text: str):
    """(fn, argument text, start, end) of the calls in text that are not inside another call."""
    out, i = [], 0
    while True:
        m = _CALL.search(text, i)
        if not m:
            return out
        depth, j = 1, m.end()
        while depth:
            depth += {"(": 1, ")": -1}.get(text[j], 0)
            j += 1
        out.append((m.group(1), " ".join(text[m.end():j - 1].split()), m.start(), j))
        i = j


def math_calls(source: str, name: str) -> Calls:
    """The call graph of one generated function: its straight-line `const T t = expr;` body."""
    body = function_body(source, name)
    nodes: list[Node] = []
    keys: dict = {}                  # (fn, arg) -> node index; sin/cos of one arg share a node
    temp_deps: dict = {}             # temporary -> calls flowing into it directly

    def deps_of(text: str) -> frozenset:
        found = set()
        rest = text
        for fn, arg, a, b in reversed(_outer_calls(text)):
            found.add(node(fn, arg))
            rest = rest[:a] + " " + rest[b:]
        for ident in re.findall(r"\b[A-Za-z_]\w*\b", rest):
            found |= temp_deps.get(ident, frozenset())
        return frozenset(found)

    def node(fn: str, arg: str) -> int:
        kind = "sincos" if fn in ("sin", "cos") else fn
        key = (kind, arg)
        if key not in keys:
            deps = deps_of(arg)
            keys[key] = len(nodes)
            nodes.append(Node(kind, arg, deps))
        return keys[key]

    for target, expr in _STATEMENT.findall(body):
        temp_deps[target] = deps_of(expr)
    return Calls(name, tuple(_split_lone(nodes, body)))


def _split_lone(nodes: list, body: str) -> list:
    """sincos nodes whose argument has only a sin or only a cos in the body become sin / cos."""
    out = []
    for nd in nodes:
        if nd.fn == "sincos":
            has_sin = re.search(rf"\bsinf?\s*\(\s*{re.escape(nd.arg)}\s*\)", body) is not None
            has_cos = re.search(rf"\bcosf?\s*\(\s*{re.escape(nd.arg)}\s*\)", body) is not None
            if not (has_sin and has_cos):
                nd = Node("sin" if has_sin else "cos", nd.arg, nd.deps)
        out.append(nd)
    return out


def floor_arguments(calls: Calls) -> int:
    return sum(ARITY.get(nd.fn, 1) for nd in calls.nodes)


def floor_c(calls: Calls, symbol: str, chained: bool) -> str:
    """C of `double symbol(const double *args, long m, long reps)`: for each of m argument rows
    (floor_arguments(calls) values each), the calls, reps times; returns the sum of results."""
    width = max(floor_arguments(calls), 1)
    lines, k = [], 0
    for j, nd in enumerate(calls.nodes):
        dep = "".join(f" + r{d}" for d in sorted(nd.deps)) if chained else ""
        if nd.fn == "sincos":
            lines.append(f"const double x{j} = a[{k}]{dep};")
            lines.append(f"const double r{j} = sin(x{j}), c{j} = cos(x{j});")
            lines.append(f"acc += r{j} + c{j};")
        elif nd.fn == "sqrt":
            lines.append(f"const double r{j} = sqrt(fabs(a[{k}]{dep}));")
            lines.append(f"acc += r{j};")
        elif ARITY.get(nd.fn, 1) == 2:
            lines.append(f"const double r{j} = {nd.fn}(a[{k}]{dep}, a[{k + 1}]);")
            lines.append(f"acc += r{j};")
        else:
            lines.append(f"const double r{j} = {nd.fn}(a[{k}]{dep});")
            lines.append(f"acc += r{j};")
        k += ARITY.get(nd.fn, 1)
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


def floor_call_c(calls: Calls, symbol: str, kind: str, n_links: int) -> str:
    """C of a function with the generated function's own signature (`kind` 'fk' or 'ik'), in a
    translation unit of its own, that makes only those calls in the same data flow (chained, as
    `floor_c`) on its inputs and writes their results to its outputs.

    The inline floors above run in the timing loop itself; the generated function and CasADi's
    are reached through a call, read arrays and write arrays. This floor is reached the same way,
    so the ratio to it compares the bodies alone: the least a callable function with these calls
    and this data flow can take. sin/cos take angle inputs (joint angles, the tool angle, the
    deflection angles), the other calls the remaining inputs, as in the generated code.
    """
    if kind == "ik":
        pose = ["pose[0]", "pose[1]"] + (["pose[2]"] if n_links >= 3 else [])
        angles = pose[2:] + [f"T[{i}]" for i in range(n_links)]
        others = pose[:2] + [f"D[{i}]" for i in range(n_links)]
        out, n_out = "q", n_links
        signature = (f"int {symbol}(const double pose[3], const double D[], const double T[], "
                     f"int branch, double q[])")
        unused = ["branch"]
    else:
        angles = [f"q[{i}]" for i in range(n_links)] + [f"T[{i}]" for i in range(n_links)]
        others = [f"D[{i}]" for i in range(n_links)]
        out, n_out = "pose", 3
        signature = f"int {symbol}(const double q[], const double D[], const double T[], double pose[3])"
        unused = ["D", "T"]
    lines, results, ka, ko = [], [], 0, 0
    for j, nd in enumerate(calls.nodes):
        dep = "".join(f" + r{d}" for d in sorted(nd.deps))
        if nd.fn in ("sincos", "sin", "cos"):
            arg, ka = angles[ka % len(angles)], ka + 1
        else:
            arg, ko = others[ko % len(others)], ko + 1
        if nd.fn == "sincos":
            lines.append(f"const double x{j} = {arg}{dep};")
            lines.append(f"const double r{j} = sin(x{j}), c{j} = cos(x{j});")
            results += [f"r{j}", f"c{j}"]
        elif nd.fn == "sqrt":
            lines.append(f"const double r{j} = sqrt(fabs({arg}{dep}));")
            results.append(f"r{j}")
        elif ARITY.get(nd.fn, 1) == 2:
            arg2, ko = others[ko % len(others)], ko + 1
            lines.append(f"const double r{j} = {nd.fn}({arg}{dep}, {arg2});")
            results.append(f"r{j}")
        else:
            lines.append(f"const double r{j} = {nd.fn}({arg}{dep});")
            results.append(f"r{j}")
    for i in range(n_out):
        lines.append(f"{out}[{i}] = {' + '.join(results[i::n_out] or ['0.0'])};")
    body = "\n    ".join([f"(void){u};" for u in unused] + lines)
    return f"""#include <math.h>
/* Floor of {calls.function} as a function of its own signature: {calls.text()}. */
{signature}
{{
    {body}
    return 0;
}}
"""
