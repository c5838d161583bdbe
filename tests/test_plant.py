"""The quasi-static plant against closed forms, symmetries and an independent integration."""
import math

import pathlib

import numpy as np
import pytest

from flexarm.derive.armfile import Effect, load_arm, loads_arm
from flexarm.sim.plant import Physics, Plant, PlantError

EI, G, L = 2.0e5, 0.05, 20.0
ONE_LINK = f"""
name: one
links:
  - length: {L}
    EI: {EI}
    weight_per_length: {G}
    gauges: [{{at: 4.0, offset: 0.5}}, {{at: 15.0, offset: 0.5}}]
"""
TWO_LINK = """
name: two
links:
  - length: 21.0
    EI: "2e5*(1 + l/40)"
    weight_per_length: 0.05
    tip_weight: 2.0
    gauges: [{at: 5.0, offset: 0.4}, {at: 15.0, offset: 0.4}]
  - length: 27.5
    EI: 6.5e4
    weight_per_length: 0.015
    gauges: [{at: 2.0, offset: 0.6}, {at: 20.0, offset: 0.6}]
"""


@pytest.fixture(scope="module")
def one():
    return Plant(loads_arm(ONE_LINK))


@pytest.fixture(scope="module")
def two():
    return Plant(loads_arm(TWO_LINK))


@pytest.fixture(scope="module")
def feng3():
    return Plant(load_arm("arms/feng3.yaml"))


@pytest.mark.parametrize("q1", [0.0, 0.4, -1.0, 2.5])
def test_one_link_cantilever_closed_forms(one, q1):
    P = 7.0
    st = one.solve([q1], P)
    c = math.cos(q1)
    D = c * (P * L ** 3 / (3 * EI) + G * L ** 4 / (8 * EI))
    dth = c * (P * L ** 2 / (2 * EI) + G * L ** 3 / (6 * EI))
    assert st.D[0] == pytest.approx(D, rel=1e-12, abs=1e-15)
    assert st.dth[0] == pytest.approx(dth, rel=1e-12, abs=1e-15)
    # tau: every weight times its horizontal lever on the deflected link
    x_tip = L * c + st.D[0] * math.sin(q1)
    sag = G * c * (P * L ** 4 / (8 * EI) + G * L ** 5 / (20 * EI))     # integral G y dl
    assert st.tau[0] == pytest.approx(P * x_tip + G * L * (L / 2 * c) + sag * math.sin(q1), rel=1e-12, abs=1e-12)
    # gauge at H: eps = -M(H) U / EI with M(H) = -(P H + G H^2/2) c
    for (H, eps) in zip((4.0, 15.0), st.strains[0]):
        assert eps == pytest.approx((P * H + G * H * H / 2) * c * 0.5 / EI, rel=1e-12, abs=1e-18)


def _shape(link_EI, Wt_fn, Ft, M0, c, L, n=4001):
    """Transverse deflection y(l) by double integration of M/EI from the clamped root."""
    s = np.linspace(0.0, L, n)                  # from the root
    l = L - s                                   # from the tip
    M = -Ft * l - M0 - c * Wt_fn(l)
    kappa = -M / link_EI(l)                     # sagging curvature along n
    from scipy.integrate import cumulative_trapezoid as ct
    slope = ct(kappa, s, initial=0.0)
    y = ct(slope, s, initial=0.0)
    return s, y, slope


def test_two_link_equilibrium_by_independent_integration(two):
    """Deflections, tip rotations and the loads' lever arms recomputed from the deflected shapes
    integrated numerically (no compliance, no Maxwell-Betti row)."""
    q = np.array([0.7, -1.2])
    P = 5.0
    st = two.solve(q, P)
    arm = two.arm
    g = np.array(arm.gravity)
    EIs = [lambda l: 2e5 * (1 + l / 40), lambda l: 6.5e4 + 0 * l]
    Gs = [0.05, 0.015]
    shapes = []
    for i in range(2):
        Ft, M0, c = st.loads[i]
        s, y, slope = _shape(EIs[i], lambda l, G=Gs[i]: G * l * l / 2, Ft, M0, c, arm.links[i].length)
        assert y[-1] == pytest.approx(st.D[i], rel=2e-6)
        assert slope[-1] == pytest.approx(st.dth[i], rel=2e-6)
        shapes.append((s, y))
    # moments about the tip of link 1 of everything beyond it, from the deflected geometry
    phi = np.cumsum(q) - np.array([0.0, st.dth[0]])
    t = np.stack([np.cos(phi), np.sin(phi)], 1)
    n = np.stack([np.sin(phi), -np.cos(phi)], 1)
    tip1 = st.points[1]
    s, y = shapes[1]
    pts = tip1 + s[:, None] * t[1] + y[:, None] * n[1]
    from scipy.integrate import trapezoid
    w = Gs[1] * np.ones_like(s)
    R = np.array([trapezoid(w * (pts[:, k] - tip1[k]), s) for k in range(2)]) + P * (st.points[2] - tip1)
    M0 = -(R[0] * g[1] - R[1] * g[0])
    assert st.loads[0, 1] == pytest.approx(M0, rel=1e-6)
    assert st.loads[0, 0] == pytest.approx((Gs[1] * 27.5 + P + 2.0) * (g @ n[0]), rel=1e-12)


def test_batch_equals_one_by_one(feng3):
    rng = np.random.default_rng(1)
    Q = rng.uniform(-2, 2, size=(7, 3))
    P = rng.uniform(0, 20, size=7)
    batch = feng3.solve(Q, P)
    for k in range(7):
        one = feng3.solve(Q[k], P[k])
        np.testing.assert_allclose(batch.pose[k], one.pose, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.strains[k], one.strains, rtol=1e-12)
    assert batch.converged.all()


def test_joint_offset_is_an_encoder_shift(feng3):
    q = np.array([1.2, -1.9, 0.5])
    off = feng3.with_effects([Effect("joint_offset", 0.3, joint=2)])
    a = off.solve(q, 10)
    b = feng3.solve(q + [0, math.radians(0.3), 0], 10)
    np.testing.assert_allclose(a.pose, b.pose, atol=1e-13)
    np.testing.assert_allclose(a.q_true, b.q_true, atol=1e-15)


def test_gravity_tilt_equals_rotating_the_arm(feng3):
    """Gravity rotated ccw by a is the arm rotated cw by a, seen in a rotated frame."""
    q = np.array([1.2, -1.9, 0.5])
    a = math.radians(4.0)
    tilted = feng3.with_effects([Effect("gravity_tilt", 4.0)]).solve(q, 10)
    turned = feng3.solve(q - [a, 0, 0], 10)
    Rm = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    np.testing.assert_allclose(tilted.points, turned.points @ Rm.T, atol=1e-12)
    np.testing.assert_allclose(tilted.D, turned.D, atol=1e-14)


def test_tip_weight_on_last_link_is_payload(feng3):
    q = np.array([1.0, -1.5, 0.3])
    a = feng3.with_effects([Effect("tip_weight", 3.0, link=3)]).solve(q, 10)
    b = feng3.solve(q, 13)
    np.testing.assert_allclose(a.pose, b.pose, atol=1e-14)


def test_gauge_gain_scales_readings_only(feng3):
    q = np.array([1.0, -1.5, 0.3])
    a = feng3.with_effects([Effect("gauge_gain", 0.05, link=2, gauge=1)]).solve(q, 10)
    b = feng3.solve(q, 10)
    np.testing.assert_allclose(a.pose, b.pose, atol=0)
    assert a.strains[1, 0] == pytest.approx(1.05 * b.strains[1, 0], rel=1e-14)
    np.testing.assert_allclose(np.delete(a.strains.ravel(), 2), np.delete(b.strains.ravel(), 2), rtol=0)


def test_joint_compliance_and_backlash_are_solved_in_the_equilibrium(feng3):
    q = np.array([1.0, -1.5, 0.3])
    k = 1e-3                                     # deg per lbf*in
    st = feng3.with_effects([Effect("joint_compliance", k, joint=1)]).solve(q, 10)
    # the yield is the one of the converged torque, which is the nominal plant's at q_true
    assert st.q_true[0] == pytest.approx(q[0] - math.radians(k) * st.tau[0], abs=1e-13)
    nominal_there = feng3.solve(st.q_true, 10)
    assert nominal_there.tau[0] == pytest.approx(st.tau[0], rel=1e-12)
    play = 0.2
    for qq in (q, np.array([2.2, -0.3, 0.1])):   # tau_2 > 0 and tau_2 < 0
        b = feng3.with_effects([Effect("joint_backlash", play, joint=2)]).solve(qq, 10)
        assert b.q_true[1] == pytest.approx(qq[1] - math.copysign(math.radians(play) / 2, b.tau[1]), abs=1e-15)


def test_shear_adds_transverse_deflection_unseen_by_gauges(one):
    s = 1e-5
    a = one.with_effects([Effect("shear", s, link=1)]).solve([0.0], 7.0)
    b = one.solve([0.0], 7.0)
    assert a.D[0] - b.D[0] == pytest.approx(s * (7.0 * L + G * L * L / 2), rel=1e-12)
    assert a.dth[0] == b.dth[0]
    np.testing.assert_array_equal(a.strains, b.strains)


def test_link_length_moves_the_tip(one):
    a = one.with_effects([Effect("link_length", 0.1, link=1)]).solve([0.0], 7.0)
    b = one.solve([0.0], 7.0)
    assert a.pose[0] - b.pose[0] == pytest.approx(0.1, abs=1e-12)


def test_arm_file_effects_are_applied():
    text = ONE_LINK + "effects:\n  - {effect: joint_offset, joint: 1, value: 1.0}\n"
    a = Plant(loads_arm(text)).solve([0.0], 1.0)
    assert a.q_true[0] == pytest.approx(math.radians(1.0))


def test_physics_from_effects_converts_degrees():
    p = Physics.from_effects([Effect("joint_compliance", 2.0, joint=1), Effect("gravity_tilt", 90.0)], 2)
    assert p.joint_compliance[0] == pytest.approx(math.radians(2.0))
    assert p.gravity_tilt == pytest.approx(math.pi / 2)


def test_z_only_arm_is_refused():
    with pytest.raises(PlantError, match=r"links\[0\]\.EI"):
        Plant(load_arm("arms/feng2.yaml"))


# --------------------------------------------------------------------------- terms (arm-file spec, Terms)

def _with_terms(text):
    from flexarm.derive.armfile import loads_arm
    base = (pathlib.Path(__file__).resolve().parents[1] / "arms" / "feng3.yaml").read_text()
    return loads_arm(base + "effects:\n" + text, "feng3+terms")


def test_a_torque_term_is_iterated_with_the_equilibrium_like_a_compliance():
    """-c*tau2 as a joint_angle term and joint_compliance c are the same physics: same pose."""
    q = np.radians([[40.0, -60.0, 20.0], [10.0, -100.0, 45.0]])
    a = _with_terms("  - {effect: joint_compliance, joint: 2, value: 0.004}\n")
    b = _with_terms("  - {effect: soft_joint, joint: 2, quantity: joint_angle, expression: \"-0.004*tau2\"}\n")
    sa, sb = Plant(a).solve(q, 10.0), Plant(b).solve(q, 10.0)
    np.testing.assert_allclose(sb.pose, sa.pose, rtol=0, atol=1e-12)
    assert np.all(sb.converged)


def test_joint_length_and_gauge_terms_enter_the_solve():
    from flexarm.derive.armfile import load_arm
    arm0 = load_arm(pathlib.Path(__file__).resolve().parents[1] / "arms" / "feng3.yaml")
    arm = _with_terms("  - {effect: transmission_error, joint: 2, quantity: joint_angle, expression: \"0.3*sin(3*q2*pi/180 + 0.4)\"}\n"
                      "  - {effect: thermal_expansion, link: 1, quantity: link_length, expression: \"0.002*(temperature - 20)\"}\n"
                      "  - {effect: gauge_drift, link: 2, gauge: 1, quantity: gauge, expression: \"0.5*sample\"}\n")
    qd = np.array([[40.0, -60.0, 20.0], [10.0, -100.0, 45.0], [70.0, -30.0, -10.0]])
    temp = np.array([20.0, 25.0, 35.0])
    s0 = Plant(arm0).solve(np.radians(qd), 5.0)
    s1 = Plant(arm).solve(np.radians(qd), 5.0, {"temperature": temp})
    # the true joint 2 angle moved by the term (its own encoder angle: no iteration needed)
    np.testing.assert_allclose(np.degrees(s1.q_true[:, 1] - s0.q_true[:, 1]),
                               0.3 * np.sin(np.radians(3 * qd[:, 1]) + 0.4), atol=1e-9)
    np.testing.assert_allclose(s1.lengths[:, 0] - 30.0, 0.002 * (temp - 20.0), atol=1e-15)
    # gauge 1 of link 2 reads 0.5 microstrain more per sample; the loads barely move
    np.testing.assert_allclose((s1.strains - s1.strains_true)[:, 1, 0] * 1e6, 0.5 * np.arange(1, 4), atol=1e-9)
    # the lengths enter the kinematics: a longer link 1 moves the tip along it
    assert not np.allclose(s1.pose, s0.pose)
