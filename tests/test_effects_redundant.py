"""Effects on a redundant arm (issue 20 item 1 for 4-6 links; docs/adr/0014).

arms/chain4_effects.yaml is chain4 with every named effect the kinematics carry, terms of every
quantity, a temperature column, a term in q (Newton steps), one in the history dir4 and shear
(lengths that depend on the pose: the IK repeats its plan). The oracle is the plant
(flexarm.sim.plant) with the same effects; the IK is checked by its property FK(IK(x)) = x from
seeds near and far, IKFast-style rates, and Python vs CasADi vs C; the controller built from the
derived folder reaches targets on the plant where the nominal chain4 controller does not.
"""
from __future__ import annotations

import ctypes
import math
import shutil
import subprocess

import numpy as np
import pytest

from flexarm.derive.armfile import load_arm
from flexarm.runtime import kinematics as rk
from flexarm.runtime import params as rp
from flexarm.runtime.controller import Controller, Status, deflections
from flexarm.status import Status as S
from tests.support import REPO, HistoryArm, c_agrees, carried_plant

NAME = "chain4_effects"
GEN = REPO / "generated" / NAME
GCC = shutil.which("gcc")
SPAN = 59.0
N = 4
AGREE = 1e-12           # CasADi vs numpy, relative to max(1, |value|), as for nominal arms
AGREE_FLOAT = 1e-4      # float C, the same sense (as tests/test_generated_c.py)
BACKLASH_JOINT = 2      # 0-based: the arm file's joint_backlash at joint 3
# Within the play of a joint carrying ~0 torque the model has two equilibria (the joint rests
# on either side): FK from the encoder angles and the IK's true angles may take either; both
# exact. Comparisons leave out poses whose backlash joint carries less than this (lbf in).
AMBIGUOUS_TORQUE = 2.0


@pytest.fixture(scope="module")
def arm():
    return load_arm(REPO / "arms" / f"{NAME}.yaml")


@pytest.fixture(scope="module")
def plant(arm):
    return carried_plant(arm)


@pytest.fixture(scope="module")
def kin():
    return rk.load(GEN)


def _cases(m=300, seed=1):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.2, 1.2, (m, N))
    return q, rng.uniform(0, 5, m), rng.uniform(5, 45, m), rng.choice([-1.0, 0.0, 1.0], m)


def _kw(P, temp, d4):
    return {"payload": P, "temperature": temp, "dir4": d4}


def test_the_arm_is_redundant_and_carries_inputs(kin):
    assert kin.module.IK_METHOD != "closed-form" and kin.module.N_LINKS == N
    assert kin.inputs == ("payload", "dir4", "temperature")


def test_fk_and_joint_state_are_the_plants(kin, plant):
    q, P, temp, d4 = _cases()
    st = plant.solve(q, P, {"temperature": temp, "dir4": d4})
    assert np.all(st.converged)
    par = rp.load(GEN)
    eps = kin.readings(q, st.strains, **_kw(P, temp, d4))
    assert np.max(np.abs(eps - st.strains_true)) <= 1e-12 * np.max(np.abs(st.strains_true))
    out = [deflections(par.Z, eps[k], st.q_true[k], par.gravity) for k in range(len(q))]
    D, T = np.array([d for d, _ in out]), np.array([t for _, t in out])
    keep = np.abs(st.tau[:, BACKLASH_JOINT]) > AMBIGUOUS_TORQUE
    assert keep.mean() > 0.9
    pose, status = kin.module.fk_batch(q, D, T, **_kw(P, temp, d4))
    assert np.all(status[keep] == S.OK)
    d = np.stack(pose, -1)[keep] - st.pose[keep]
    d[:, 2] = np.remainder(d[:, 2] + math.pi, 2 * math.pi) - math.pi
    assert np.max(np.abs(d[:, :2])) <= 1e-12 * SPAN and np.max(np.abs(d[:, 2])) <= 1e-12
    q_true, tau = kin.joints(q[keep], D[keep], T[keep], **_kw(P[keep], temp[keep], d4[keep]))
    assert np.max(np.abs(q_true - st.q_true[keep])) <= 1e-12
    assert np.max(np.abs(tau - st.tau[keep])) <= 1e-12 * np.max(np.abs(st.tau))
    # the effects matter: the nominal FK at the encoder angles misses by far more
    nominal = rk.load("chain4").fk(q, D, T)
    assert np.median(np.hypot(*(nominal - st.pose)[:, :2].T)) > 1e-2


def _targets(kin, m, seed):
    rng = np.random.default_rng(seed)
    q, P, temp, d4 = _cases(m, seed)
    D, T = rng.uniform(-0.05, 0.05, (m, N)), rng.uniform(-3e-3, 3e-3, (m, N))
    pose, status = kin.module.fk_batch(q, D, T, **_kw(P, temp, d4))
    return q, D, T, P, temp, d4, np.stack(pose, -1), status, rng


def test_ik_property_and_rates(kin):
    """FK(IK(x)) = x to 1e-12 relative over random targets, every branch, seeds near the target's
    angles and the default seed (IKFast-style: success, wrong, no-solution); from the target's own
    angles as the seed the IK returns them (no missing solution)."""
    m = 2000
    q, D, T, P, temp, d4, x, fk_status, rng = _targets(kin, m, 4)
    solvable = fk_status == S.OK
    assert solvable.mean() > 0.99          # the rest: FK's own NO_CONVERGENCE in a play
    kw = _kw(P, temp, d4)
    for label, seed in (("near", q + rng.normal(0, 0.05, q.shape)), ("default", None), ("own", q)):
        for branch in (0, 1, -1):
            qi, status = kin.module.ik_batch(*x.T, D, T, seed=seed, branch=branch, **kw)
            ok = (status == S.OK) & solvable
            back, bst = kin.module.fk_batch(qi[ok], D[ok], T[ok], **_kw(P[ok], temp[ok], d4[ok]))
            _, tau = kin.joints(qi[ok], D[ok], T[ok], **_kw(P[ok], temp[ok], d4[ok]))
            clear = np.abs(tau[:, BACKLASH_JOINT]) > AMBIGUOUS_TORQUE
            d = np.stack(back, -1) - x[ok]
            d[:, 2] = np.remainder(d[:, 2] + math.pi, 2 * math.pi) - math.pi
            wrong = (np.max(np.abs(d[:, :2]), -1) > 1e-12 * SPAN) | (np.abs(d[:, 2]) > 1e-12)
            assert not np.any(wrong & clear), (label, branch, np.flatnonzero(ok)[wrong & clear][:5])
            assert np.all(status[solvable] != S.NONFINITE)
            if branch == 0:
                # branch 0 keeps the elbow nearest the seed: every target its own FK reached
                assert np.mean(status[solvable] == S.OK) > 0.999, (label, np.bincount(status))
                if label == "own":
                    # the seed is a solution: it is returned (no missing solution)
                    assert np.max(np.abs(qi[ok] - q[ok])) <= 1e-9


def test_manipulable_criterion_takes_the_inputs(kin):
    q, D, T, P, temp, d4, x, fk_status, _ = _targets(kin, 200, 6)
    kw = _kw(P, temp, d4)
    near, st_n = kin.module.ik_batch(*x.T, D, T, seed=q, **kw)
    best, st_b = kin.module.ik_batch(*x.T, D, T, seed=q, criterion="manipulable", **kw)
    ok = (st_n == S.OK) & (st_b == S.OK)
    assert ok.mean() > 0.95
    back = np.stack(kin.module.fk(best[ok], D[ok], T[ok], **_kw(P[ok], temp[ok], d4[ok])), -1)
    assert np.median(np.hypot(*(back - x[ok])[:, :2].T)) <= 1e-12 * SPAN
    man = lambda qq: kin.module.manipulability(qq, D[ok], T[ok], **_kw(P[ok], temp[ok], d4[ok]))  # noqa: E731
    assert np.all(man(best[ok]) >= man(near[ok]) * (1 - 1e-9))


def test_casadi_agrees(kin):
    casadi = pytest.importorskip("casadi")
    q, D, T, P, temp, d4, x, _, rng = _targets(kin, 120, 7)
    fk = casadi.Function.load(str(GEN / "fk.casadi"))
    ik = casadi.Function.load(str(GEN / "ik.casadi"))
    seed = q + rng.normal(0, 0.05, q.shape)
    qi, status = kin.module.ik_batch(*x.T, D, T, seed=seed, branch=0, **_kw(P, temp, d4))
    checked = 0
    for k in range(len(q)):
        inp = [P[k], d4[k], temp[k]]
        got = np.array(fk(q[k], D[k], T[k], inp)[0]).ravel()
        if np.all(np.isfinite(x[k])):
            assert np.all(np.abs(got - x[k]) <= AGREE * np.maximum(1, np.abs(x[k])))
        qc, sc = ik(x[k], D[k], T[k], inp, seed[k], 0)
        assert int(sc) == status[k]
        if status[k] == 0:
            assert np.all(np.abs(np.array(qc).ravel() - qi[k]) <= AGREE * np.maximum(1, np.abs(qi[k])))
            checked += 1
    assert checked > 100


@pytest.fixture(scope="module")
def clib(tmp_path_factory):
    if GCC is None:
        pytest.skip("gcc not installed")
    out = tmp_path_factory.mktemp("fx4") / "libfx4.so"
    subprocess.run([GCC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion",
                    "-O2", "-fPIC", "-shared", str(GEN / f"{NAME}.c"), "-o", str(out), "-lm"],
                   check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(out))


def _ptr(a):
    """A pointer to a's buffer (a contiguous float64 or float32 array the caller keeps alive)."""
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double if a.dtype == np.float64 else ctypes.c_float))


def test_c_double_matches_python_and_float_close(kin, clib):
    q, D, T, P, temp, d4, x, _, rng = _targets(kin, 300, 8)
    seed = q + rng.normal(0, 0.05, q.shape)
    qi, status = kin.module.ik_batch(*x.T, D, T, seed=seed, branch=0, **_kw(P, temp, d4))
    bad_float = 0
    for k in range(len(q)):
        inp = np.array([P[k], d4[k], temp[k]])
        bufs = [np.ascontiguousarray(a, np.float64) for a in (q[k], D[k], T[k], inp)]
        out = np.zeros(3)
        st = clib.chain4_effects_fk(*[_ptr(b) for b in bufs], _ptr(out))
        if np.all(np.isfinite(x[k])):
            assert st == 0 and np.array_equal(out, x[k])
        qc = np.ascontiguousarray(seed[k], np.float64)     # in: the seed; out: the solution
        args = [np.ascontiguousarray(a, np.float64) for a in (x[k], D[k], T[k], inp)]
        st = clib.chain4_effects_ik(*[_ptr(a) for a in args], 0, _ptr(qc))
        assert st == status[k]
        if st == 0:
            assert c_agrees(qc, qi[k])
            qf = np.ascontiguousarray(seed[k], np.float32)
            fargs = [np.ascontiguousarray(a, np.float32) for a in (x[k], D[k], T[k], inp)]
            stf = clib.chain4_effects_ik_f(*[_ptr(a) for a in fargs], 0, _ptr(qf))
            if stf == 0:
                back = kin.fk(qf.astype(float), D[k], T[k], **_kw(P[k], temp[k], d4[k]))
                bad_float += not np.all(np.abs((back - x[k])[:2]) <= 1e-4 * SPAN)
    assert bad_float == 0


def test_controller_with_effects_reaches_the_target_on_the_plant(plant):
    """The loop with the derived folder on the plant with the same effects: within the loop's
    tolerance, Python and C issue the same commands; the nominal chain4 controller does not."""
    ctrl = Controller.from_generated(str(GEN))
    nominal = Controller.from_generated("chain4")
    p = rp.load(GEN)
    c_ctrl = None
    if GCC is not None:
        from flexarm.runtime.cbinding import CController, build
        c_ctrl = CController(build(str(GEN), REPO / "build" / "test_effects_ctl4"), NAME, N, p.require_Z(),
                             p.gravity, ctrl.branch, reach=p.reach, tolerance=p.tolerance,
                             inputs=ctrl.inputs, input_values={"payload": p.payload})
    rng = np.random.default_rng(5)
    for _ in range(5):
        qt = rng.uniform(-0.8, 0.8, N)
        P, temp, side = rng.uniform(0, 5), rng.uniform(10, 40), float(rng.choice([-1.0, 1.0]))
        target = plant.solve(qt, 0.0, {"temperature": temp, "dir4": side}).pose
        q0 = qt + side * rng.uniform(0.002, 0.05, N)
        results = []
        for c in filter(None, (ctrl, c_ctrl)):
            a = HistoryArm(plant, q0, [side] * N, P, {"temperature": temp})
            res = c.run(target, a.sense, q0, temperature=temp, payload=P, dir4=side)
            assert res.status == Status.CONVERGED
            reached = plant.solve(res.q, P, a.variables()).pose
            assert math.hypot(*(reached - target)[:2]) <= p.tolerance
            results.append(res)
        if c_ctrl is not None:
            assert results[0].iterations == results[1].iterations
            assert c_agrees(results[1].q, results[0].q)
        a = HistoryArm(plant, q0, [side] * N, P, {"temperature": temp})
        off = nominal.run(target, a.sense, q0)
        assert math.hypot(*(plant.solve(off.q, P, a.variables()).pose - target)[:2]) > 1e-2
