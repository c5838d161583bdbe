"""sim/lockstep and the solver it uses, runtime.statics.equilibria: several problems solved in one
pass of the fixed point give, bit for bit, what each gives alone (`equilibrium`), whichever
problems share the pass; tasks that take turns get what they get one after the other."""
import dataclasses

import numpy as np
import pytest

from flexarm.derive.armfile import load_arm
from flexarm.runtime.statics import equilibria, equilibrium, together, yields
from flexarm.sim import lockstep
from flexarm.sim.plant import Plant
from tests.support import REPO


def _plant(name):
    return Plant(load_arm(REPO / "arms" / f"{name}.yaml"))


def _same(a, b):
    """Every field of two Equilibrium results, bitwise (values, shapes, the pass count)."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            x, y = np.asarray(x), np.asarray(y)
            assert x.shape == y.shape and x.dtype == y.dtype and x.tobytes() == y.tobytes(), f.name
        else:
            assert x == y, f.name


def _problems(rng, plant, k, yielding):
    """k problems on one arm with different numbers of the statics, poses and payloads."""
    base, n = plant.model, plant.n
    out = []
    for i in range(k):
        kw = {"joint_offset": rng.normal(0, 0.01, n)} if i % 2 else {}
        if yielding:
            kw["joint_compliance"] = rng.uniform(0, 1e-4, n) * (i % 3 > 0)
            kw["joint_backlash"] = rng.uniform(0, 1e-3, n)
        if i % 3 == 1:
            kw["shear"] = rng.uniform(0, 1e-5, n)
        if i % 4 == 2:
            kw["tip_weight"] = base.tip_weight + rng.uniform(0, 1, n)
        if i % 5 == 3:
            kw["lengths"] = base.lengths * (1 + rng.normal(0, 1e-3, n))
        if i % 6 == 4:        # a stiffness effect: a compliance of its own
            kw["compliance"] = base.compliance * 1.05
        N = int(rng.integers(1, 30))
        q = rng.uniform(-1.6, 1.6, (N, n))
        payload = rng.uniform(0, 30, N) if i % 2 else float(rng.uniform(0, 30))
        out.append((base.with_(**kw), q, payload))
    return out


@pytest.mark.parametrize("name", ["feng3", "feng2_sim"])
@pytest.mark.parametrize("yielding", [False, True])
def test_problems_solved_together_are_bitwise_the_problems_solved_alone(name, yielding):
    rng = np.random.default_rng(11)
    plant = _plant(name)
    passes = set()
    for k in (1, 2, 7):
        probs = _problems(rng, plant, k, yielding)
        assert all(together(m) and yields(m) == yielding for m, _, _ in probs)
        for max_iter in (3, 40):               # some problems stop before the others, or none converges
            alone = [equilibrium(m, q, p, max_iter=max_iter) for m, q, p in probs]
            both = equilibria(*zip(*probs), max_iter=max_iter)
            for a, b in zip(alone, both):
                _same(a, b)
            passes |= {a.iterations for a in alone}
    assert len(passes) > 2                    # the problems did stop at different passes


def test_equilibria_refuses_what_it_cannot_solve_alike():
    plant = _plant("feng3")
    m, q = plant.model, np.zeros((2, 3))
    with pytest.raises(ValueError):
        equilibria([m, m.with_(joint_term=lambda tau: 0 * tau)], [q, q], [1.0, 1.0])
    with pytest.raises(ValueError):
        equilibria([m, m.with_(joint_backlash=np.full(3, 1e-3))], [q, q], [1.0, 1.0])
    with pytest.raises(ValueError):
        equilibria([m, m], [q, np.zeros(3)], [1.0, 1.0])


def _task(plant, rng_seed, fail=False):
    """A chain of plant solves whose next physics depends on the last state (like a fit)."""
    rng = np.random.default_rng(rng_seed)
    q = rng.uniform(-1.5, 1.5, (int(rng.integers(3, 12)), plant.n))
    p = plant
    out = []
    for step in range(int(rng.integers(2, 6))):
        st = p.solve(q, 5.0)
        out.append(st)
        off = 1e-3 * np.tanh(st.tau[0])                 # the next step follows this one
        p = plant.with_effects([]).with_physics(p.physics.add_value("joint_offset", {"joint": 1}, float(off[0])))
        if step % 2:
            p = p.with_physics(p.physics.add_value("joint_compliance", {"joint": 2}, 1e-5))
    if fail:
        raise KeyError(f"task {rng_seed}")
    return out


def test_tasks_that_take_turns_get_what_they_get_one_after_the_other():
    plant = _plant("feng3")
    seeds = list(range(6))
    alone = [_task(plant, s) for s in seeds]
    turns = lockstep.run([lambda s=s: _task(plant, s) for s in seeds])
    for a, b in zip(alone, turns):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            for f in ("q_true", "D", "dth", "loads", "tau", "pose", "strains"):
                assert getattr(x, f).tobytes() == getattr(y, f).tobytes(), f
            assert x.iterations == y.iterations


def test_the_first_failing_task_in_order_is_the_error():
    plant = _plant("feng3")
    tasks = [lambda: _task(plant, 0), lambda: _task(plant, 1, fail=True), lambda: _task(plant, 2, fail=True)]
    with pytest.raises(KeyError, match="task 1"):
        lockstep.run(tasks)
