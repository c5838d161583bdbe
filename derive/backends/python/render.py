"""Render the numpy module from the IR."""
from __future__ import annotations

import math
from pathlib import Path

from flexarm import tolerances as tol
from flexarm.vocabulary import history_joint
from flexarm.derive import ir
from flexarm.derive.backends.python.printer import KinematicsPrinter
from flexarm.derive.backends.templating import comment_lines, environment
from flexarm.derive.codegen import SECOND_ORDER_KEYS

HERE = Path(__file__).parent


def _body(fn: ir.Function, pr: KinematicsPrinter) -> list[str]:
    lines = []
    for st in fn.body:
        if isinstance(st, ir.Guard):
            code = ir.STATUS[st.status]
            lines.append(f"status = numpy.where((status == 0) & ~({pr.doprint(st.condition)} >= 0), "
                         f"{code}, status)")
        else:
            lines.append(f"{st.target} = {pr.doprint(st.expr)}")
    return lines


def _unpack(fn: ir.Function) -> list[str]:
    used = ir.used_symbols(fn)
    out = []
    for group, syms in fn.inputs:
        for i, s in enumerate(syms):
            if s in used:
                out.append(f"{s} = {group}[..., {i}]")
    return out


def _function(fn: ir.Function, pr) -> dict:
    return {
        "unpack": _unpack(fn),
        "body": _body(fn, pr),
        "outputs": {g: [str(e) for e in exprs] for g, exprs in fn.outputs},
    }


def _literal(v) -> str:
    """Python literal of a params value: tuples (immutable), floats that read back exactly."""
    if isinstance(v, (list, tuple)):
        inner = ", ".join(_literal(x) for x in v)
        return f"({inner},)" if len(v) == 1 else f"({inner})"
    if isinstance(v, (bool, int)) and not isinstance(v, float):
        return str(int(v))
    return repr(float(v))


def _effects_literal(effects: dict) -> str:
    """The manifest's effects record as a Python literal (sorted keys: reproducible)."""
    import json
    return json.dumps(effects, indent=4, sort_keys=True) if effects else "{}"


def _second_order(so) -> list:
    """(key, literal) of the SECOND_ORDER dict: nodes and reason, then the operators."""
    so = so or {"nodes": 0, "reason": "not derived"}
    return [(repr(k), repr(v) if isinstance(v, str) else _literal(v)) for k, v in so.items()]


def _keyword(name: str) -> str:
    """An input as a keyword parameter: payload defaults to the arm file's, a history input
    dir{j} to 0 (the direction unknown: no history), a recording column has no default."""
    if name == "payload":
        return "payload=PAYLOAD"
    return f"{name}=0.0" if history_joint(name) else name


def render(mod: ir.Module) -> dict[str, str]:
    env = environment(HERE)
    pr = KinematicsPrinter(mod.constants)
    fns = {f.name: f for f in mod.functions}
    ctx = {
        "header": comment_lines(mod.header, "#"),
        "name": mod.name, "n": mod.n, "ik_method": mod.ik_method,
        "lengths": [repr(float(v)) for v in mod.params["length"]], "pi": repr(math.pi),
        "status": ir.STATUS,
        "redundant_steps": tol.IK_REDUNDANT_STEPS,
        "pose_args": [str(s) for s in fns["ik"].inputs[0][1]] if "ik" in fns else [],
        "fns": {name: _function(f, pr) for name, f in fns.items()},
        "name_literal": repr(mod.name), "arm_sha256_literal": repr(mod.arm_sha256),
        "max_gauges": len(mod.params["gauge_at"][0]) if mod.params["gauge_at"] else 0,
        "inputs": list(mod.inputs),
        "history": any(history_joint(i) for i in mod.inputs),
        "payload": repr(float(mod.params.get("payload", 0.0))),
        "effects": bool(mod.effects.get("carried")),
        "base_frame": mod.base_frame,
        "kwsig_inner": "*, " + ", ".join(_keyword(i) for i in mod.inputs) if mod.inputs else "",
        "kwsig": ", *, " + ", ".join(_keyword(i) for i in mod.inputs) if mod.inputs else "",
        "kwcall": ", ".join(f"{i}={i}" for i in mod.inputs),
        "kwtail": "".join(f", {i}={i}" for i in mod.inputs),
        "readings_need_tau": any(set(syms) & ir.used_symbols(f) for f in mod.functions
                                 if f.name == "readings" for g, syms in f.inputs if g == "tau"),
        "effects_literal": _effects_literal(mod.effects),
        "left_out_text": "; ".join(f"{e['effect']} ({e['reason']})" for e in mod.effects.get("left_out", []))
                         or "nothing",
        "params": [(repr(k), _literal(v)) for k, v in mod.params.items()
                   if k != "n" and k not in SECOND_ORDER_KEYS],
        "statics_literal": repr(mod.params.get("statics", "linear")),
        "second_order": _second_order(mod.params.get("second_order")),
    }
    return {
        "kinematics.py": env.get_template("kinematics.py.j2").render(ctx),
        "__init__.py": env.get_template("init.py.j2").render(ctx),
        "params.py": env.get_template("params.py.j2").render(ctx),
    }
