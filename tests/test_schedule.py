"""The latency scheduler of the IR (derive/ir.py `schedule`): same values, binary operations,
late terms last. What it buys is measured by `make bench`, not asserted here."""
from __future__ import annotations

import math
import random

import sympy as sp

from flexarm.derive import codegen, ir


def _function(exprs, inputs):
    outs = [sp.Symbol(f"out_r_{i}", real=True) for i in range(len(exprs))]
    body = tuple(ir.Assign(o, e) for o, e in zip(outs, exprs))
    return ir.Function("f", (("x", tuple(inputs)),), (("r", tuple(outs)),), body)


def _evaluate(fn, values):
    env = dict(values)
    for st in fn.body:
        if isinstance(st, ir.Assign):
            env[st.target] = sp.Float(st.expr.xreplace(env).evalf(30), 30)
    return [float(env[s]) for _, syms in fn.outputs for s in syms]


def _random_expr(rng, syms, depth=3):
    if depth == 0 or rng.random() < 0.25:
        return rng.choice(syms) if rng.random() < 0.8 else sp.Float(rng.uniform(-3, 3))
    kind = rng.choice(["add", "mul", "sin", "sqrt", "atan2"])
    if kind in ("add", "mul"):
        args = [_random_expr(rng, syms, depth - 1) for _ in range(rng.randint(2, 5))]
        return sp.Add(*args) if kind == "add" else sp.Mul(*args)
    a = _random_expr(rng, syms, depth - 1)
    if kind == "sin":
        return sp.sin(a)
    if kind == "sqrt":
        return sp.sqrt(a**2 + 1)
    return sp.atan2(a, _random_expr(rng, syms, depth - 1) ** 2 + 1)


def test_schedule_keeps_the_values_of_random_expressions():
    rng = random.Random(7)
    syms = sp.symbols("a0:6", real=True)
    for _ in range(40):
        exprs = [_random_expr(rng, list(syms)) for _ in range(3)]
        fn = _function(exprs, syms)
        values = {s: sp.Float(rng.uniform(-2, 2), 30) for s in syms}
        want = [float(e.xreplace(values).evalf(30)) for e in exprs]
        got = _evaluate(ir.schedule(fn), values)
        for w, g in zip(want, got):
            assert math.isclose(w, g, rel_tol=1e-12, abs_tol=1e-12), (w, g)


def test_every_scheduled_sum_and_product_has_two_operands():
    for n in (2, 3):
        mod = codegen.kinematics_module("t", [20.0, 30.0, 5.0][:n], header="")
        for fn in mod.functions:
            for st in fn.body:
                e = st.condition if isinstance(st, ir.Guard) else st.expr
                for node in sp.preorder_traversal(e):
                    if node.is_Add:
                        assert len(node.args) == 2, (st, node)
                    if node.is_Mul:
                        # a coefficient with two factors prints as one operation after folding
                        factors = [a for a in node.args if not a.is_Number]
                        assert len(factors) <= 2, (st, node)


def test_a_late_term_is_added_last():
    """Six inputs and one call's result: the call's term waits for one add, not six."""
    xs = sp.symbols("x0:6", real=True)
    z = sp.Symbol("z", real=True)
    fn = ir.Function("f", (("x", xs + (z,)),), (("r", (sp.Symbol("out_r_0", real=True),)),),
                     (ir.Assign(sp.Symbol("t", real=True), sp.sin(z)),
                      ir.Assign(sp.Symbol("out_r_0", real=True),
                                sum(xs) + 3 * sp.Symbol("t", real=True))))
    body = ir.schedule(fn).body
    final = body[-1].expr
    assert final.is_Add and len(final.args) == 2
    late = [a for a in final.args if a.has(sp.Symbol("t", real=True))]
    assert late == [3 * sp.Symbol("t", real=True)], final


def test_statements_stay_in_dependency_order_and_siblings_go_first():
    """After scheduling every statement only reads inputs and earlier targets; in a two-link IK
    the second atan2's arguments are computed before the first atan2 is called (it does not
    need its result)."""
    for n in (1, 2, 3):
        mod = codegen.kinematics_module("t", [20.0, 30.0, 5.0][:n], header="")
        for fn in mod.functions:
            known = {s for _, syms in fn.inputs for s in syms} | {fn.branch} | set(mod.constants)
            for st in fn.body:
                e = st.condition if isinstance(st, ir.Guard) else st.expr
                assert e.free_symbols <= known, (fn.name, st)
                if isinstance(st, ir.Assign):
                    known.add(st.target)
    ik = next(f for f in codegen.kinematics_module("t", [20.0, 30.0], header="").functions
              if f.name == "ik")
    at = [i for i, st in enumerate(ik.body) if isinstance(st, ir.Assign) and st.expr.has(sp.atan2)]
    assert len(at) == 2 and at[1] == at[0] + 1, at     # nothing left between the two calls
