"""Build the CasADi Functions from the IR, serialize them, and keep CasADi's own C."""
from __future__ import annotations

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
            status = ca.if_else(ca.logic_or(b == 1, b == -1), status, float(ir.STATUS["BAD_ARGUMENT"]))
        if fn.name == "ik":
            nan = ca.SX(float("nan"))
            outs = [(g, ca.if_else(status == 0, v, ca.repmat(nan, v.shape[0], 1))) for g, v in outs]
            outs.append(("status", status))
        out[fn.name] = ca.Function(fn.name, args, [v for _, v in outs],
                                   names, [g for g, _ in outs])
    if mod.ik_method == "numeric":
        out["ik"] = _numeric_ik(mod, out["fk"])
    return out


def _numeric_ik(mod: ir.Module, fk: ca.Function) -> ca.Function:
    """Redundant arm: min |q - seed|^2 s.t. fk(q) = pose (least change), by IPOPT."""
    n = mod.n
    q, seed = ca.SX.sym("q", n), ca.SX.sym("seed", n)
    pose, D, T = ca.SX.sym("pose", 3), ca.SX.sym("D", n), ca.SX.sym("T", n)
    p = fk(q, D, T)
    dphi = p[2] - pose[2]
    # atan2(sin, cos), not ir.Wrap: IPOPT wants the residual smooth (fmod has jumps)
    g = ca.vertcat(p[0] - pose[0], p[1] - pose[1], ca.atan2(ca.sin(dphi), ca.cos(dphi)))
    nlp = {"x": q, "p": ca.vertcat(seed, pose, D, T), "f": ca.sumsqr(q - seed), "g": g}
    solver = ca.nlpsol("ik_nlp", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False,
                                                "ipopt.sb": "yes", "ipopt.tol": 1e-14})
    P = ca.MX.sym("pose", 3)
    Dm, Tm, S = ca.MX.sym("D", n), ca.MX.sym("T", n), ca.MX.sym("seed", n)
    sol = solver(x0=S, p=ca.vertcat(S, P, Dm, Tm), lbg=0, ubg=0)
    return ca.Function("ik", [P, Dm, Tm, S], [sol["x"]], ["pose", "D", "T", "seed"], ["q"])


def render(mod: ir.Module) -> dict[str, str]:
    fns = build_functions(mod)
    head = comment_lines(mod.header, "#")
    files = {f"{name}.casadi": head + "\n" + f.serialize() + "\n" for name, f in sorted(fns.items())}
    # CasADi's C of the same graphs (not of the numeric IK: IPOPT is no C99 target).
    ident = identifier(mod.name)       # CasADi checks both are C identifiers
    cg = ca.CodeGenerator(f"{ident}_casadi.c", {"prefix": f"{ident}_casadi_"})
    for name, f in sorted(fns.items()):
        if name == "ik" and mod.ik_method == "numeric":
            continue
        cg.add(f)
    files[f"{mod.name}_casadi.c"] = "/*\n" + comment_lines(mod.header, " *") + "\n */\n" + cg.dump()
    env = environment(HERE)
    files["casadi_functions.py"] = env.get_template("casadi_functions.py.j2").render(
        header=head, name=mod.name, functions=sorted(fns))
    return files
