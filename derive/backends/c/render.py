"""Render the C99 sources from the IR: one template pass per precision."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import sympy as sp

from flexarm.names import identifier
from flexarm.vocabulary import history_joint
from flexarm.derive import ir
from flexarm.derive import kinematics as K
from flexarm.derive import link_statics
from flexarm.derive.codegen import SECOND_ORDER_KEYS
from flexarm.derive.backends.c.printer import KinematicsCPrinter
from flexarm.derive.backends.templating import comment_lines, environment

HERE = Path(__file__).parent
SUFFIX = {"double": "", "float": "_f"}


def c_ident(name: str) -> str:
    return identifier(name)


def _function(fn: ir.Function, pr: KinematicsCPrinter, prefix: str, fail: str) -> dict:
    used = ir.used_symbols(fn)
    unpack, unused = [], []
    for group, syms in fn.inputs:
        hits = [(i, s) for i, s in enumerate(syms) if s in used]
        unpack += [f"const {pr.ctype} {s} = {group}[{i}];" for i, s in hits]
        if not hits:
            unused.append(group)
    body = []
    groups = ", ".join(g for g, _ in fn.inputs)
    for st in fn.body:
        if isinstance(st, ir.Guard):
            # `!(c >= 0)` also stops on NaN; a non-finite input is told apart only then (cold).
            # `c <= MAX` too: +inf (only from a non-finite input or an overflow) fails the
            # guard, so an input that reaches c through `_reaches` needs no test of its own.
            c = pr.doprint(st.condition)
            body.append(f"if (!({c} >= {pr.literal(0.0)} && {c} <= {pr.max_literal()})) "
                        f"return {fail}({prefix}_{st.status}, {groups});")
        else:
            body.append(f"const {pr.ctype} {st.target} = {pr.doprint(st.expr)};")
    outputs = [f"{group}[{i}] = {e};" for group, exprs in fn.outputs for i, e in enumerate(exprs)]
    # One test at the end, of the results and of the inputs that reach neither a guard nor a
    # result through operations that keep a non-finite value non-finite (`_reaches`): v - v is
    # 0 for a finite v and NaN for inf or NaN, and a NaN survives the sum (a balanced tree:
    # short dependency chains). An input the body uses is tested by its local.
    covered = _reaches(fn)
    values = [str(sym) if sym in used else f"{g}[{i}]" for g, syms in fn.inputs
              for i, sym in enumerate(syms) if sym not in covered]
    values += [str(e) for _, exprs in fn.outputs for e in exprs]
    finite = f"{_balanced_sum([f'({v} - {v})' for v in values])} == {pr.literal(0.0)}"
    return {"unpack": unpack, "unused": unused, "body": body, "outputs": outputs,
            "finite": finite, "inputs": fn.inputs, "name": fn.name,
            "guards": any(isinstance(st, ir.Guard) for st in fn.body),
            "groups": [(g, len(syms)) for g, syms in fn.inputs],
            "signature": _signature(fn, pr.ctype),
            "fail": fail}


# The effects functions' output arrays (fixed sizes) and where an int branch goes.
_OUT_SIZE = {"pose": "3"}


def _signature(fn: ir.Function, ctype: str) -> str:
    """`const real q[], ..., real out[]` of an effects function (flexarm.derive.effects): the IR's
    input groups in order, the branch after them, then the outputs; a redundant seed is q."""
    outs = {g for g, _ in fn.outputs}
    # an input group named as an output (a redundant arm's seed q) is one in/out array, last
    args = [f"const {ctype} {g}[{_OUT_SIZE.get(g, '')}]" for g, _ in fn.inputs if g not in outs]
    if fn.branch is not None:
        args.append("int branch")
    args += [f"{ctype} {g}[{_OUT_SIZE.get(g, '')}]" for g, _ in fn.outputs]
    return ", ".join(args)


# Operations whose result is inf or NaN whenever an operand is (IEEE 754, no fast-math): sums,
# products (inf * 0 is NaN), sin/cos/tan (of inf: NaN), |x|, positive powers (sqrt included) and
# the wrap (fmod of inf: NaN). Not: max against a number, comparisons, atan2 (of infinities:
# finite), 1/x (of inf: 0).
_KEEPS_NONFINITE = (sp.Add, sp.Mul, sp.sin, sp.cos, sp.tan, sp.Abs, ir.Wrap)


def _reaches(fn: ir.Function) -> set:
    """The inputs whose non-finite value makes a guard's condition or a result non-finite for
    certain: such an input fails that guard (whose cold path then reports NONFINITE) or the test
    of the results, and is not tested again."""
    inputs = {s for _, syms in fn.inputs for s in syms}
    reach: dict = {}

    def of(e) -> frozenset:
        if e.is_Symbol:
            return reach.get(e, frozenset({e}) if e in inputs else frozenset())
        if isinstance(e, _KEEPS_NONFINITE) or (e.is_Pow and e.exp.is_positive):
            return frozenset().union(*(of(a) for a in e.args))
        return frozenset()

    out = set()
    for st in fn.body:
        if isinstance(st, ir.Guard):
            out |= of(st.condition)
        else:
            reach[st.target] = of(st.expr)
    for _, exprs in fn.outputs:
        for e in exprs:
            out |= of(e)
    return out


def _balanced_sum(terms: list[str]) -> str:
    if len(terms) == 1:
        return terms[0]
    h = len(terms) // 2
    return f"({_balanced_sum(terms[:h])} + {_balanced_sum(terms[h:])})"


def _has_wrap(fn: ir.Function, kind=ir.Wrap) -> bool:
    """Whether the function needs the wrap helper of `kind` (an unused static one fails -Werror)."""
    exprs = [st.condition if isinstance(st, ir.Guard) else st.expr for st in fn.body]
    exprs += [e for _, es in fn.outputs for e in es]
    return any(e.has(kind) for e in exprs)


def _two_pi_float_parts() -> list[float]:
    """2*pi as three floats for the float input wrap (Cody-Waite): C1 = 6.28125 (8 significant
    bits, so k*C1 is exact for the |k| < 2^11 turns IK_MAX_ANGLE allows), C2 the float nearest
    2*pi - C1, C3 the float nearest what is left."""
    c1 = 6.28125
    c2 = float(np.float32(2 * math.pi - c1))
    c3 = float(np.float32(2 * math.pi - c1 - c2))
    return [c1, c2, c3]


def _format(v, precision: str = "double") -> str:
    if isinstance(v, (list, tuple)):
        return "{" + ", ".join(_format(x, precision) for x in v) + "}"
    if isinstance(v, int):
        return str(v)
    if precision == "float":
        # the float nearest the value, in the fewest digits that give back that float
        text = repr(np.float32(v)).replace("np.float32(", "").rstrip(")")
        if not any(ch in text for ch in ".enai"):
            text += ".0"
        return text + "F"
    return KinematicsCPrinter({}, "double").literal(float(v))


def _effects_text(effects: dict) -> str:
    lines = [f"carried: {e['effect']}" + "".join(f" {k} {e[k]}" for k in ("joint", "link", "gauge") if k in e)
             for e in effects.get("carried", [])]
    lines += [f"left out: {e['effect']}: {e['reason']}" for e in effects.get("left_out", [])]
    return "\n".join(lines)


def _second_order(so) -> dict:
    """The second-order link statics' block of the constants header: one initialiser per field
    and precision, a link per line."""
    so = so or {"nodes": 0, "reason": "not derived"}
    out = {"nodes": int(so["nodes"]), "reason": so.get("reason", ""), "double": {}, "float": {}}
    if not out["nodes"]:
        return out
    for precision in ("double", "float"):
        for k in link_statics.KEYS:
            v = so[k]
            out[precision][k] = ("{" + ", ".join(_format(x, precision) for x in v) + "}" if k == "length" else
                                 "{ \\\n        " + ", \\\n        ".join(_format(x, precision) for x in v) + "}")
    return out


def _history_indices(n: int, inputs) -> list[int]:
    """Per joint, the index of its history input dir{j} in inputs[] (-1: none); [] when none."""
    at = {history_joint(name): k for k, name in enumerate(inputs) if history_joint(name)}
    return [at.get(j, -1) for j in range(1, n + 1)] if at else []


def render(mod: ir.Module) -> dict[str, str]:
    env = environment(HERE)
    ident = c_ident(mod.name)
    prefix = ident.upper()
    variants = []
    for precision in ("double", "float"):
        constants = dict(mod.constants)
        constants.update(K.tolerance_constants(precision))
        branches = [f.branch for f in mod.functions if f.branch is not None]
        wrap = f"{ident}_wrap{SUFFIX[precision]}"
        pr = KinematicsCPrinter(constants, precision, int_symbols=branches, wrap=wrap)
        fail = f"{ident}_failed{SUFFIX[precision]}"
        if mod.effects.get("carried"):    # one cold path per function: its own arguments
            fns = {f.name: _function(f, pr, prefix, f"{ident}_failed_{f.name}{SUFFIX[precision]}")
                   for f in mod.functions}
        else:
            fns = {f.name: _function(f, pr, prefix, fail) for f in mod.functions}
        f = "f" if precision == "float" else ""
        # PI: the variant's nearest pi; TWO_PI = 2*PI exactly (see ir.Wrap).
        pi = float(np.float32(math.pi)) if f else math.pi
        variants.append({"ctype": pr.ctype, "suffix": SUFFIX[precision], "fns": fns,
                         "zero": pr.literal(0.0), "fabs": "fabs" + f, "sin": "sin" + f,
                         "cos": "cos" + f, "atan2": "atan2" + f, "fmod": "fmod" + f,
                         "wrap": wrap, "pi": pr.literal(pi), "two_pi": pr.literal(2 * pi),
                         "wrap_input": f"{ident}_wrap_input{SUFFIX[precision]}",
                         "inv_two_pi": pr.literal(1 / (2 * math.pi)),
                         "two_pi_c": [pr.literal(c) for c in _two_pi_float_parts()]})
    ctx = {
        "header": comment_lines(mod.header, " *"),
        "name": mod.name, "ident": ident, "prefix": prefix, "n": mod.n,
        "ik_method": mod.ik_method, "status": ir.STATUS, "variants": variants,
        "uses_wrap": any(_has_wrap(f) for f in mod.functions),
        "uses_wrap_input": any(_has_wrap(f, ir.WrapInput) for f in mod.functions),
        "pose_dim": 3,
        "effects": bool(mod.effects.get("carried")),
        "base_frame": mod.base_frame,
        "inputs": [(identifier(i).upper(), k) for k, i in enumerate(mod.inputs)],
        "history": _history_indices(mod.n, mod.inputs),
        "effects_text": comment_lines(_effects_text(mod.effects), " *"),
        "params": {k: _format(v) for k, v in mod.params.items() if k not in SECOND_ORDER_KEYS},
        "params_f": {k: _format(v, "float") for k, v in mod.params.items() if k not in SECOND_ORDER_KEYS},
        "statics_second_order": int(mod.params.get("statics") == "second-order"),
        "so": _second_order(mod.params.get("second_order")),
    }
    return {
        f"{mod.name}.h": env.get_template("arm.h.j2").render(ctx),
        f"{mod.name}.c": env.get_template("arm.c.j2").render(ctx),
        f"{mod.name}_constants.h": env.get_template("constants.h.j2").render(ctx),
        "CMakeLists.txt": env.get_template("CMakeLists.txt.j2").render(
            {**ctx, "header": comment_lines(mod.header, "#")}),
    }
