"""The Python controller: strains -> deflections, statuses, path mode, trajectories, boundary."""
import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from flexarm import tolerances as tol
from flexarm.derive.armfile import Effect, load_arm, loads_arm
from flexarm.runtime import trajectory
from flexarm.runtime.controller import Status, deflections, pose_error
from flexarm.sim.experiment import Setup, path, point_to_point

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def setup():
    return Setup.of(load_arm(ROOT / "arms/feng3.yaml"), branch=-1)


def test_strains_give_back_the_plants_deflections(setup):
    """Z (derived by elimination) applied to the plant's strains (from the compliance and the
    sensitivity separately) recovers the plant's D and dth on the deflected geometry."""
    rng = np.random.default_rng(3)
    for q in rng.uniform(-2.5, 2.5, size=(5, 3)):
        st = setup.plant.solve(q, 15.0)
        D, dth = deflections(setup.Z, st.strains, q, setup.arm.gravity)
        np.testing.assert_allclose(D, st.D, rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(dth, st.dth, rtol=1e-9, atol=1e-14)


def test_fk_of_converged_command_is_target(setup):
    res = point_to_point(setup, (30.0, 15.0, math.radians(10)), 12.0)
    assert res.status == Status.CONVERGED
    assert pose_error(res.pose, res.target, True, setup.params.reach) <= setup.params.tolerance


def test_unreachable_target(setup):
    from flexarm.runtime.kinematics import Unreachable
    with pytest.raises(Unreachable):
        point_to_point(setup, (60.0, 10.0, 0.0), 10.0)


def test_unreachable_target_status_in_the_loop(setup):
    ctrl = setup.controller()
    q = ctrl.rigid_command((30.0, 10.0, 0.0))
    ctrl.reset((60.0, 10.0, 0.0))
    s = ctrl.step(q, setup.plant.solve(q, 10.0).strains)
    assert s.status == Status.UNREACHABLE
    np.testing.assert_array_equal(s.q_cmd, q)          # no command issued


def test_target_leaves_workspace_as_deflection_grows(setup):
    """Reachable by the rigid arm (wrist 1e-4 inside full reach, arm hanging down); the measured
    deflections move it out: the loop stops with UNREACHABLE instead of commanding nonsense."""
    target = (5.0, -49.9999, 0.0)
    ctrl = setup.controller()
    ctrl.rigid_command(target)                         # does not raise: rigidly reachable
    res = point_to_point(setup, target, 20.0)
    assert res.status == Status.UNREACHABLE
    assert res.iterations == 0


def test_nan_strains(setup):
    ctrl = setup.controller()
    ctrl.reset((30.0, 10.0, 0.0))
    q = ctrl.rigid_command((30.0, 10.0, 0.0))
    strains = setup.plant.solve(q, 10).strains.copy()
    strains[1, 0] = np.nan
    assert ctrl.step(q, strains).status == Status.NONFINITE
    assert ctrl.step(q + [np.inf, 0, 0], setup.plant.solve(q, 10).strains).status == Status.NONFINITE


def test_non_convergent_soft_arm():
    """Table IX's arm with E = 1e5 lbf/in^2: the loop falls into a limit cycle and stops after
    the bounded number of commands."""
    text = (ROOT / "arms/feng3.yaml").read_text().replace("10e6*pi", "0.1e6*pi").replace("name: feng3", "name: feng3")
    soft = Setup.of(loads_arm(text), branch=-1)
    res = point_to_point(soft, (30.0, 10.0, 0.0), 10.0)
    assert res.status == Status.NO_CONVERGENCE
    assert res.iterations == tol.MAX_CONTROL_ITERATIONS
    errs = [h.error for h in res.history[-9:]]
    assert min(errs) > 1.0                              # not creeping in: oscillating


def test_predictive_with_model_mismatch_still_converges(setup):
    """The plant has a compliant joint and a heavier link the controller's model lacks."""
    plant = setup.plant.with_effects([Effect("joint_compliance", 2e-3, joint=2), Effect("tip_weight", 1.0, link=1)])
    wrong = Setup(setup.arm, plant, setup.kin, setup.params, -1)
    for pred in (False, True):
        res = point_to_point(wrong, (40.0, 20.0, 0.0), 10.0, predictive=pred)
        assert res.status == Status.CONVERGED
    # encoder-based FK cannot see the joint's yield: the reached pose is off by the yield
    assert res.error > setup.params.tolerance


def test_path_mode_straight_line(setup):
    res = path(setup, (20.0, 10.0, 0.0), (40.0, 20.0, 0.0), 20.0, 40, 10.0)
    assert all(s == Status.CONVERGED for s in res.status)
    np.testing.assert_allclose(res.rigid_arm, res.targets, atol=1e-9)
    err = np.hypot(*(res.compensated - res.targets)[:, :2].T)
    assert err.max() <= setup.params.tolerance
    assert np.hypot(*(res.flexible - res.targets)[:, :2].T).min() > 0.1
    # uniform speed: equal steps along the line
    steps = np.diff(res.targets[:, :2], axis=0)
    np.testing.assert_allclose(np.hypot(*steps.T), math.hypot(20, 10) / 40)
    # one more command than the rigid arm (thesis V.3) at every point after the first, at this
    # step: two under eq. 5.1's 1e-4 in; the reach-relative tolerance (1e-6 of 55 in, issue 23)
    # is twice as tight and takes a third on some points
    assert set(res.iterations[1:].tolist()) <= {2, 3} and 2 in res.iterations[1:]


def test_cubic_trajectory_eqs_6_5_to_6_10():
    th0, th1, T = np.array([0.0, 10.0]), np.array([10.0, -5.0]), 5.0
    t = np.linspace(0, T, 2001)
    pos, vel, acc = trajectory.cubic(th0, th1, T, t)
    np.testing.assert_allclose(pos[0], th0)
    np.testing.assert_allclose(pos[-1], th1)
    np.testing.assert_allclose(vel[[0, -1]], 0, atol=1e-12)
    np.testing.assert_allclose(np.gradient(pos, t, axis=0)[1:-1], vel[1:-1], atol=1e-4)
    np.testing.assert_allclose(np.gradient(vel, t, axis=0)[1:-1], acc[1:-1], atol=1e-3)
    assert pos[1000] == pytest.approx((th0 + th1) / 2)          # symmetric about T/2
    a0, a1, a2, a3 = trajectory.cubic_coefficients(0.0, 10.0, 5.0)
    assert (a1, a2, a3) == (0.0, pytest.approx(1.2), pytest.approx(-0.16))


def test_runtime_imports_nothing_symbolic():
    code = ("import sys, flexarm.runtime.controller, flexarm.runtime.statics, flexarm.runtime.trajectory, "
            "flexarm.runtime.cbinding; from flexarm.runtime.kinematics import load; load('feng3'); "
            "print(any(m == 'sympy' or m.startswith('sympy.') or m.startswith('flexarm.derive') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_joint_motion_through_commands():
    from flexarm.sim.experiment import joint_motion
    cmds = np.radians([[0.0, 0.0], [59.12, -87.38], [59.57, -85.95]])
    t, q = joint_motion(cmds, math.radians(5.0), 100.0)
    assert np.all(np.diff(t) > 0)
    np.testing.assert_allclose(q[0], cmds[0])
    np.testing.assert_allclose(q[-1], cmds[-1], atol=1e-12)
    k = int(np.argmin(np.abs(t - 87.38 / 5.0)))          # end of the first move: at its command
    np.testing.assert_allclose(q[k], cmds[1], atol=1e-12)
    v = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert v.max() <= 1.5 * math.radians(5.0) + 1e-9    # cubic peak speed = 1.5 x the average


from hypothesis import assume, given, settings, strategies as st_


@settings(max_examples=25, deadline=None)
@given(r=st_.floats(15.0, 45.0), a=st_.floats(-0.6, 1.2), phi=st_.floats(-0.5, 0.5), P=st_.floats(0.0, 20.0))
def test_loop_reaches_random_targets(setup, r, a, phi, P):
    """Anywhere well inside the workspace the loop converges and the plant is on target."""
    target = (r * math.cos(a), r * math.sin(a), phi)
    wrist = math.hypot(target[0] - 5 * math.cos(phi), target[1] - 5 * math.sin(phi))
    assume(12.0 < wrist < 48.0)                # away from both workspace boundaries (|L1-L2|, L1+L2)
    res = point_to_point(setup, target, P)
    assert res.status == Status.CONVERGED
    assert res.error <= setup.params.tolerance
