"""An arm file's effects in the generated code (issue 20 items 1-2, docs/adr/0014).

The oracle is the plant (flexarm.sim.plant) with the same effects: its equilibrium is solved
independently (numpy fixed point on the deflected geometry), the generated code is SymPy's
straight-line code. FK of the generated code at the plant's encoder angles and deflections must
give the plant's pose, its joint map the plant's true angles and torques, its readings correction
the gauges' true strains; the IK's property FK(IK(x)) = x; Python vs CasADi vs C. The committed
test arm is arms/feng3_effects.yaml (every named effect the kinematics carry, terms of every
quantity, a temperature column, a term in q solved by Newton steps, a drift left out).
"""
from __future__ import annotations

import ctypes
import importlib
import json
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest

from flexarm.derive.armfile import load_arm
from flexarm.runtime import kinematics as rk
from flexarm.runtime import params as rp
from flexarm.runtime.controller import Controller, Status, deflections
from flexarm.status import Status as S
from tests.support import REPO, c_agrees, carried_plant, cli

NAME = "feng3_effects"
GEN = REPO / "generated" / NAME
GCC = shutil.which("gcc")
SPAN = 55.0
AGREE = 1e-12           # CasADi vs numpy, relative to max(1, |value|), as for nominal arms
AGREE_FLOAT = 1e-4      # float C, the same sense (as tests/test_generated_c.py)


@pytest.fixture(scope="module")
def arm():
    return load_arm(REPO / "arms" / f"{NAME}.yaml")


@pytest.fixture(scope="module")
def plant(arm):
    return carried_plant(arm)      # the drift term (in `sample`) left out, as derive does


@pytest.fixture(scope="module")
def kin():
    return rk.load(GEN)


def _cases(N=300, seed=1):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.5, 1.5, (N, 3))
    q[:, 0] = rng.uniform(-0.5, 1.5, N)
    return q, rng.uniform(0, 20, N), rng.uniform(5, 45, N)


@pytest.fixture(scope="module")
def solved(plant):
    q, P, temp = _cases()
    st = plant.solve(q, P, {"temperature": temp})
    assert np.all(st.converged)
    return q, P, temp, st


def _gauge_deflections(kin, st, q, P, temp):
    """D, dth from the plant's readings through the generated readings and the Z constants at the
    plant's true angles (the controller's route; shear is not in them: the gauges do not see it)."""
    par = rp.load(GEN)
    eps = kin.readings(q, st.strains, payload=P, temperature=temp)
    out = [deflections(par.Z, eps[k], st.q_true[k], par.gravity) for k in range(len(q))]
    return np.array([d for d, _ in out]), np.array([t for _, t in out]), eps


def test_readings_give_the_true_strains(kin, solved):
    q, P, temp, st = solved
    eps = kin.readings(q, st.strains, payload=P, temperature=temp)
    assert np.max(np.abs(eps - st.strains_true)) <= 1e-12 * np.max(np.abs(st.strains_true))


def _unambiguous(st, arm):
    """Poses whose backlash joints carry torque: within the play of a joint carrying ~0 torque
    the model has two equilibria (the joint may rest on either side: tau changes sign with the
    side), and the plant and the generated fixed point, which start from other deflections, may
    take either one. Both are exact; the comparison leaves those poses out (a few per cent)."""
    keep = np.ones(len(st.tau), dtype=bool)
    for e in arm.effects:
        if e.effect == "joint_backlash":
            keep &= np.abs(st.tau[:, e.joint - 1]) > 2.0
    return keep


def test_fk_and_joint_state_are_the_plants(kin, solved, arm):
    q, P, temp, st = solved
    D, T, _ = _gauge_deflections(kin, st, q, P, temp)
    assert np.max(np.abs(T - st.dth)) <= 1e-15
    keep = _unambiguous(st, arm)
    assert keep.mean() > 0.9
    pose = kin.fk(q, D, T, payload=P, temperature=temp)[keep]
    q, D, T, P, temp = q[keep], D[keep], T[keep], P[keep], temp[keep]
    st = type(st)(**{k: (v[keep] if isinstance(v, np.ndarray) and v.ndim and v.shape[0] == len(keep) else v)
                     for k, v in st.__dict__.items()})
    d = pose - st.pose
    d[:, 2] = np.remainder(d[:, 2] + math.pi, 2 * math.pi) - math.pi
    assert np.max(np.abs(d[:, :2])) <= 1e-12 * SPAN and np.max(np.abs(d[:, 2])) <= 1e-12
    q_true, tau = kin.joints(q, D, T, payload=P, temperature=temp)
    assert np.max(np.abs(q_true - st.q_true)) <= 1e-12
    assert np.max(np.abs(tau - st.tau)) <= 1e-12 * np.max(np.abs(st.tau))
    # the effects matter: the nominal FK at the encoder angles misses by far more
    nominal = rk.load("feng3").fk(q, D, T)
    assert np.median(np.hypot(*(nominal - st.pose)[:, :2].T)) > 1e-2


def test_ik_property_and_rates(kin):
    """FK(IK(x)) = x to 1e-12 relative over random targets of the workspace, both branches."""
    rng = np.random.default_rng(3)
    q, P, temp = _cases(2000, seed=4)
    D, T = rng.uniform(-0.05, 0.05, (2000, 3)), rng.uniform(-3e-3, 3e-3, (2000, 3))
    x, y, phi = kin.module.fk(q, D, T, payload=P, temperature=temp)
    counts = {}
    for branch in (1, -1):
        qi, status = kin.module.ik_batch(x, y, phi, D, T, branch, payload=P, temperature=temp)
        ok = status == S.OK
        counts[branch] = np.bincount(status, minlength=5)
        back = np.stack(kin.module.fk(qi[ok], D[ok], T[ok], payload=P[ok], temperature=temp[ok]), -1)
        d = back - np.stack([x, y, phi], -1)[ok]
        d[:, 2] = np.remainder(d[:, 2] + math.pi, 2 * math.pi) - math.pi
        assert np.max(np.abs(d[:, :2])) <= 1e-12 * SPAN and np.max(np.abs(d[:, 2])) <= 1e-12
    # every target is reached on the branch it came from (some on the other may be outside)
    assert counts[1][S.OK] + counts[-1][S.OK] >= 2000 and counts[1][S.NO_CONVERGENCE] == 0


def test_manifest_and_params_record_the_effects(arm):
    man = json.loads((GEN / "manifest.json").read_text())["effects"]
    params = rp.load(GEN)
    assert params.effects == man
    assert man["inputs"] == ["payload", "temperature"]
    assert [e["effect"] for e in man["left_out"]] == ["drift"]
    assert "sample" in man["left_out"][0]["reason"]
    carried = {e["effect"] for e in man["carried"]}
    assert carried == {e.effect for e in arm.effects} | {t.effect for t in arm.terms} - {"drift"}
    # the weight model: tip weight added, gravity tilted by 0.5 deg counter-clockwise
    assert params.tip_weight[1] == 1.0
    assert np.allclose(params.gravity, [math.sin(math.radians(0.5)), -math.cos(math.radians(0.5))])


def test_casadi_agrees(kin, solved):
    casadi = pytest.importorskip("casadi")
    q, P, temp, st = solved
    D, T, _ = _gauge_deflections(kin, st, q, P, temp)
    fk = casadi.Function.load(str(GEN / "fk.casadi"))
    ik = casadi.Function.load(str(GEN / "ik.casadi"))
    pose = kin.fk(q, D, T, payload=P, temperature=temp)
    qi, status = kin.module.ik_batch(*pose.T, D, T, -1, payload=P, temperature=temp)
    for k in range(0, len(q), 7):
        inp = [P[k], temp[k]]
        got = np.array(fk(q[k], D[k], T[k], inp)[0]).ravel()
        assert np.all(np.abs(got - pose[k]) <= AGREE * np.maximum(1, np.abs(pose[k])))
        qc, sc = ik(pose[k], D[k], T[k], inp, -1)
        assert int(sc) == status[k]
        if status[k] == 0:
            assert np.all(np.abs(np.array(qc).ravel() - qi[k]) <= AGREE * np.maximum(1, np.abs(qi[k])))


@pytest.fixture(scope="module")
def clib(tmp_path_factory):
    if GCC is None:
        pytest.skip("gcc not installed")
    out = tmp_path_factory.mktemp("fx") / "libfx.so"
    subprocess.run([GCC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion",
                    "-O2", "-fPIC", "-shared", str(GEN / f"{NAME}.c"), "-o", str(out), "-lm"],
                   check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(out))


def _call(lib, fn, dtype, *arrays, branch=None, out=3):
    ptr = ctypes.POINTER(ctypes.c_double if dtype == np.float64 else ctypes.c_float)
    bufs = [np.ascontiguousarray(a, dtype) for a in arrays]
    res = np.zeros(out, dtype)
    args = [b.ctypes.data_as(ptr) for b in bufs] + ([int(branch)] if branch is not None else [])
    st = getattr(lib, fn)(*args, res.ctypes.data_as(ptr))
    return st, res


def test_c_double_matches_python_and_float_close(kin, clib):
    rng = np.random.default_rng(9)
    q, P, temp = _cases(400, seed=8)
    D, T = rng.uniform(-0.05, 0.05, (400, 3)), rng.uniform(-3e-3, 3e-3, (400, 3))
    pose = kin.fk(q, D, T, payload=P, temperature=temp)
    qi, status = kin.module.ik_batch(*pose.T, D, T, 1, payload=P, temperature=temp)
    eps = rng.uniform(-2e-4, 2e-4, (400, 6))
    corr = kin.readings(q, eps, payload=P, temperature=temp).reshape(400, 6)
    for k in range(400):
        inp = np.array([P[k], temp[k]])
        st, got = _call(clib, f"{NAME}_fk", np.float64, q[k], D[k], T[k], inp)
        assert st == 0 and np.array_equal(got, pose[k])
        st, got = _call(clib, f"{NAME}_fk_f", np.float32, q[k], D[k], T[k], inp)
        assert st == 0 and np.all(np.abs(got - pose[k]) <= AGREE_FLOAT * np.maximum(1, np.abs(pose[k])))
        st, got = _call(clib, f"{NAME}_ik", np.float64, pose[k], D[k], T[k], inp, branch=1)
        assert st == status[k]
        if st == 0:
            assert c_agrees(got, qi[k])
        st, got = _call(clib, f"{NAME}_readings", np.float64, q[k], eps[k], inp, np.zeros(3), out=6)
        assert st == 0 and np.array_equal(got, corr[k])
    # float IK: the pose it reaches (the float rounding of an iteration, not a different answer)
    bad = 0
    for k in range(0, 400, 4):
        st, got = _call(clib, f"{NAME}_ik_f", np.float32, pose[k], D[k], T[k], np.array([P[k], temp[k]]), branch=1)
        if st == 0:
            back = kin.fk(got.astype(float), D[k], T[k], payload=P[k], temperature=temp[k])
            bad += not np.all(np.abs((back - pose[k])[:2]) <= 1e-4 * SPAN)
    assert bad == 0


def test_controller_with_effects_reaches_the_target_on_the_plant(plant):
    """Fig. 13 with the derived folder on the plant with the same effects: within the loop's
    tolerance, in Python and in C with the same commands; the nominal controller is not."""
    ctrl = Controller.from_generated(str(GEN))
    assert ctrl.inputs == ("payload", "temperature")
    nominal = Controller.from_generated("feng3")
    rng = np.random.default_rng(5)
    c_ctrl = None
    if GCC is not None:
        from flexarm.runtime.cbinding import CController, build
        p = rp.load(GEN)
        c_ctrl = CController(build(str(GEN), REPO / "build" / "test_effects_ctl"), NAME, 3, p.require_Z(),
                             p.gravity, -1, reach=p.reach, tolerance=p.tolerance, inputs=ctrl.inputs,
                             input_values={"payload": p.payload})
    for _ in range(6):
        q0 = np.array([rng.uniform(0, 1.2), rng.uniform(-1.5, -0.3), rng.uniform(-1, 1)])
        P, temp = rng.uniform(0, 20), rng.uniform(10, 40)
        target = plant.solve(q0 + 0.02, 0.0, {"temperature": temp}).pose
        sense = lambda q: (q, plant.solve(q, P, {"temperature": temp}).strains)  # noqa: E731
        res = ctrl.run(target, sense, q0, temperature=temp, payload=P)
        assert res.status == Status.CONVERGED
        reached = plant.solve(res.q, P, {"temperature": temp}).pose
        assert math.hypot(*(reached - target)[:2]) <= 1e-4
        off = nominal.run(target, lambda q: (q, plant.solve(q, P, {"temperature": temp}).strains), q0)
        assert math.hypot(*(plant.solve(off.q, P, {"temperature": temp}).pose - target)[:2]) > 1e-2
        if c_ctrl is not None:
            cres = c_ctrl.run(target, sense, q0, temperature=temp, payload=P)
            assert cres.status == res.status and cres.iterations == res.iterations
            assert np.array_equal(cres.q, res.q)


def test_controller_needs_its_inputs():
    ctrl = Controller.from_generated(str(GEN))
    ctrl.reset((40.0, 20.0, 0.0))
    with pytest.raises(ValueError, match="temperature"):
        ctrl.step(np.zeros(3), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="humidity"):
        ctrl.step(np.zeros(3), np.zeros((3, 2)), humidity=3.0)
    with pytest.raises(ValueError, match="not temperature"):
        Controller.from_generated("feng3").step(np.zeros(3), np.zeros((3, 2)), temperature=20.0)


def test_derived_folder_with_effects_runs_on_numpy_alone():
    forbidden = ("sympy", "casadi", "scipy", "flexarm.derive", "flexarm.sim", "flexarm.diagnose")
    code = f"""
import sys
import numpy as np
from flexarm.runtime.controller import Controller
c = Controller.from_generated({str(GEN)!r}, branch=-1)
q = c.rigid_command((40.0, 20.0, 0.0), temperature=25.0, payload=5.0)
c.reset((40.0, 20.0, 0.0))
s = c.step(q, np.full((3, 2), 1e-5))
assert s.status.name == "MOVE", s.status
bad = sorted(m for m in sys.modules if any(m == f or m.startswith(f + ".") for f in {forbidden!r}))
print(bad)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout


def test_controller_passes_match_the_c_header():
    from flexarm import tolerances as tol
    text = (REPO / "runtime" / "c" / "controller.h").read_text()
    assert f"#define FA_EFFECT_PASSES {tol.CONTROL_EFFECT_PASSES} " in text


# ------------------------------------------------------------------ arms derived in the test

TWO_LINK = """
name: {name}
units: {{length: in, force: lbf, angle: deg}}
payload: 2.0
links:
  - {{length: 20.0, EI: 4.9e5, weight_per_length: 0.08, gauges: [{{at: 4.0, offset: 0.5}}, {{at: 14.0, offset: 0.5}}]}}
  - {{length: 15.0, EI: 4.9e5, weight_per_length: 0.08, gauges: [{{at: 3.0, offset: 0.5}}, {{at: 10.0, offset: 0.5}}]}}
effects:
{effects}
"""


def _derive(tmp_path, name, effects):
    path = tmp_path / f"{name}.yaml"
    path.write_text(TWO_LINK.format(name=name, effects=effects))
    res = cli(["derive", path, "--out", tmp_path / "g"], tmp_path)
    return res, tmp_path / "g" / name


def test_ik_that_cannot_converge_says_so(tmp_path):
    """A joint-angle term whose Jacobian 1 + dj/dq crosses zero: Newton cannot converge near the
    fold; the IK reports NO_CONVERGENCE there (never OK with a wrong answer)."""
    res, out = _derive(tmp_path, "fold2", """  - effect: fold
    joint: 1
    quantity: joint_angle
    expression: "25*sin(4*pi/180*q1)"
  - {effect: joint_offset, joint: 2, value: 0.3}""")
    assert res.returncode == 0, res.stderr
    m = rk.load(out).module
    rng = np.random.default_rng(2)
    q = rng.uniform(-2.5, 2.5, (3000, 2))
    D = np.zeros((3000, 2))
    x, y, _ = m.fk(q, D, D)
    qi, st = m.ik_batch(x, y, D, D, np.where(q[:, 1] >= 0, 1, -1))
    assert np.any(st == S.NO_CONVERGENCE)
    ok = st == S.OK
    bx, by, _ = m.fk(qi[ok], D[ok], D[ok])
    assert np.max(np.hypot(bx - x[ok], by - y[ok])) <= 1e-12 * 35
    with pytest.raises(m.NoConvergenceError):
        k = int(np.flatnonzero(st == S.NO_CONVERGENCE)[0])
        m.ik(x[k], y[k], D[k], D[k], 1 if q[k, 1] >= 0 else -1)


def test_a_column_named_like_an_argument_is_refused(tmp_path):
    res, _ = _derive(tmp_path, "badcol", """  - effect: thermal
    link: 1
    quantity: link_length
    expression: "0.001*(branch - 20)"
""")
    assert res.returncode == 2 and "branch" in res.stderr and "Traceback" not in res.stderr


def test_columns_differing_in_case_only_are_refused(tmp_path):
    res, _ = _derive(tmp_path, "casecol", """  - effect: thermal
    link: 1
    quantity: link_length
    expression: "0.001*(temp - 20) + 0.001*(Temp - 20)"
""")
    assert res.returncode == 2 and "case" in res.stderr and "Traceback" not in res.stderr
