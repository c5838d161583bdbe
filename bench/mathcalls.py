"""The math-library calls a generated C function makes, read from its source, and the C of the
benchmark floor: a function that makes exactly those calls and nothing else.

sin and cos of the same argument count as one sincos pair, because GCC merges them into one
sincos call at -O2 in the generated code as in the floor (the floor pairs them the same way).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

MATH = ("sin", "cos", "atan2", "sqrt", "tan", "asin", "acos", "atan", "exp", "log", "pow",
        "hypot", "sinh", "cosh", "tanh")
_CALL = re.compile(r"\b(" + "|".join(MATH) + r")(f?)\s*\(")


@dataclass(frozen=True)
class Calls:
    function: str
    counts: dict          # 'sincos', 'sin', 'cos', 'atan2', 'sqrt', ...: number of calls

    @property
    def total(self) -> int:
        return sum(self.counts.values())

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


def _argument(text: str, start: int) -> tuple[str, int]:
    depth, i = 1, start
    while depth:
        depth += {"(": 1, ")": -1}.get(text[i], 0)
        i += 1
    return " ".join(text[start:i - 1].split()), i


def math_calls(source: str, name: str) -> Calls:
    body = function_body(source, name)
    sins, coss, counts = [], [], {}
    for m in _CALL.finditer(body):
        fn = m.group(1)
        arg, _ = _argument(body, m.end())
        if fn == "sin":
            sins.append(arg)
        elif fn == "cos":
            coss.append(arg)
        else:
            counts[fn] = counts.get(fn, 0) + 1
    for arg in sins:
        if arg in coss:
            coss.remove(arg)
            counts["sincos"] = counts.get("sincos", 0) + 1
        else:
            counts["sin"] = counts.get("sin", 0) + 1
    if coss:
        counts["cos"] = counts.get("cos", 0) + len(coss)
    return Calls(name, counts)


# How many argument values each floor call reads.
ARITY = {"sincos": 1, "atan2": 2, "pow": 2, "hypot": 2}


def floor_arguments(calls: Calls) -> int:
    return sum(ARITY.get(k, 1) * v for k, v in calls.counts.items())


def floor_c(calls: Calls, symbol: str) -> str:
    """C of `double symbol(const double *args, long m, long reps)`: for each of m argument rows
    (floor_arguments(calls) values each), the calls and a sum of their results, reps times."""
    width = floor_arguments(calls)
    lines, k = [], 0
    for fn, count in sorted(calls.counts.items()):
        for _ in range(count):
            if fn == "sincos":
                lines.append(f"acc += sin(a[{k}]) + cos(a[{k}]);")
            elif ARITY.get(fn, 1) == 2:
                lines.append(f"acc += {fn}(a[{k}], a[{k + 1}]);")
            else:
                lines.append(f"acc += {fn}(a[{k}]);")
            k += ARITY.get(fn, 1)
    body = "\n            ".join(lines)
    return f"""#include <math.h>
/* Floor of {calls.function}: {calls.text()}. */
double {symbol}(const double *args, long m, long reps)
{{
    double acc = 0.0;
    long r, i;
    for (r = 0; r < reps; ++r) {{
        for (i = 0; i < m; ++i) {{
            const double *a = args + i * {max(width, 1)};
            {body}
        }}
    }}
    return acc;
}}
"""
