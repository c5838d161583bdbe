"""Build the CasADi Functions from the IR, save them, and keep CasADi's own C."""
from __future__ import annotations

import tempfile
from pathlib import Path

import casadi as ca

from flexarm.derive import ir
from flexarm.names import identifier
from flexarm.derive.backends.casadi.printer import SXPrinter
from flexarm.derive.backends.templating import comment_lines, environment

HERE = Path(__file__).parent


def _inputs(fn: ir.Function):
    env, args, names = {}, [], []
    for group, syms in fn.inputs:
        v = ca.SX.sym(group, len(syms))
        for i, s in enumerate(syms):
            env[s] = v[i]
        args.append(v)
        names.append(group)
    return env, args, names


def _evaluate(fn: ir.Function, env: dict, constants: dict):
    """Walk the body; guards become a status expression instead of an early return."""
    pr = SXPrinter({**{k: ca.SX(float(v)) for k, v in constants.items()}, **env})
    status = ca.SX(0)
    for st in fn.body:
        if isinstance(st, ir.Guard):
            code = float(ir.STATUS[st.status])
            status = ca.if_else(status == 0, ca.if_else(pr(st.condition) >= 0, 0, code), status)
        else:
            pr.assign(st.target, pr(st.expr))
    outs = [(group, ca.vertcat(*[pr(e) for e in exprs])) for group, exprs in fn.outputs]
    return outs, status


def build_functions(mod: ir.Module) -> dict[str, ca.Function]:
    out = {}
    for fn in mod.functions:
        env, args, names = _inputs(fn)
        # a redundant IK reads its seed from the C's in/out q[]: here an input of its own
        names = ["seed" if any(g == o for o, _ in fn.outputs) else g for g in names]
        if fn.branch is not None:
            b = ca.SX.sym("branch")
            env[fn.branch] = b
            args.append(b)
            names.append("branch")
        outs, status = _evaluate(fn, env, mod.constants)
        if fn.name == "ik":
            # |v| < inf is false for NaN and inf alike (and SX does not simplify it away)
            finite = ca.SX(1)
            for v in args:
                for i in range(v.shape[0]):
                    finite = ca.logic_and(finite, ca.fabs(v[i]) < float("inf"))
            status = ca.if_else(finite, status, float(ir.STATUS["NONFINITE"]))
        if fn.branch is not None:
            ok = ca.logic_or(b == 1, b == -1)
            if mod.ik_method != "closed-form":
                ok = ca.logic_or(ok, b == 0)     # redundant arms: 0 takes the nearer branch
            status = ca.if_else(ok, status, float(ir.STATUS["BAD_ARGUMENT"]))
        if fn.name == "ik" or any(isinstance(st, ir.Guard) for st in fn.body):
            # an arm's effects make fk and joints iterate (flexarm.derive.effects): a status too
            nan = ca.SX(float("nan"))
            outs = [(g, ca.if_else(status == 0, v, ca.repmat(nan, v.shape[0], 1))) for g, v in outs]
            outs.append(("status", status))
        out[fn.name] = ca.Function(fn.name, args, [v for _, v in outs],
                                   names, [g for g, _ in outs])
    return out


def saved(f: ca.Function) -> bytes:
    """The bytes `Function.save` writes: the file format of CasADi's own `Function.load` (Python,
    C++, MATLAB), so the file carries no header of ours (the hashes are in the manifest)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "f.casadi"
        f.save(str(path))
        return path.read_bytes()


def render(mod: ir.Module) -> dict[str, str | bytes]:
    fns = build_functions(mod)
    head = comment_lines(mod.header, "#")
    files: dict[str, str | bytes] = {f"{name}.casadi": saved(f) for name, f in sorted(fns.items())}
    # CasADi's C of the same graphs.
    ident = identifier(mod.name)       # CasADi checks both are C identifiers
    cg = ca.CodeGenerator(f"{ident}_casadi.c", {"prefix": f"{ident}_casadi_"})
    for name, f in sorted(fns.items()):
        cg.add(f)
    files[f"{mod.name}_casadi.c"] = "/*\n" + comment_lines(mod.header, " *") + "\n */\n" + cg.dump()
    env = environment(HERE)
    files["casadi_functions.py"] = env.get_template("casadi_functions.py.j2").render(
        header=head, name=mod.name, functions=sorted(fns))
    return files
