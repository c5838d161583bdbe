"""`statics: second-order` against an exact elastica (tests/elastica.py, shooting), the
beam-column closed forms and PyNite's P-Delta analysis (tests/pynite_arm.py); `linear` unchanged."""
import json
import math
import pathlib

import numpy as np
import pytest

from flexarm.cli import main
from flexarm.derive.armfile import ArmFileError, load_arm, loads_arm
from flexarm.derive.beamgrid import collocation
from flexarm.sim.plant import Plant
from tests.elastica import ArmElastica
from tests.pynite_arm import analyse

ROOT = pathlib.Path(__file__).resolve().parents[1]
FENG3 = str(ROOT / "arms/feng3.yaml")
GAUGES = "gauges: [{at: 8.0, offset: 0.5}, {at: 30.0, offset: 0.5}]"
LINKS = {
    "uniform": ("EI: 2.0e5", "weight_per_length: 0.05"),
    "tapered": ('EI: "2.0e5*(1 + l/40)**3"', 'weight_per_length: "0.05*(1 + l/80)"'),
    "stepped": ("EI: [{until: 15.0, value: 1.2e5}, {until: 40.0, value: 3.0e5}]",
                "weight_per_length: [{until: 15.0, value: 0.03}, {until: 40.0, value: 0.06}]"),
}


def one_link(kind, weightless=False, statics=None):
    ei, g = LINKS[kind]
    text = f"name: {kind}\n" + (f"statics: {statics}\n" if statics else "") + \
        f"links:\n  - length: 40.0\n    {ei}\n    {'' if weightless else g}\n    {GAUGES}\n"
    return loads_arm(text)


@pytest.fixture(scope="module")
def feng3():
    arm = load_arm(FENG3)
    return arm, Plant(arm, statics="second-order"), Plant(arm), ArmElastica(arm.links, arm.gravity)


# --------------------------------------------------------------------------- collocation

@pytest.mark.parametrize("kind", sorted(LINKS))
def test_collocation_integrates_exactly(kind):
    """The cumulative integral of a polynomial of degree < NODES is exact on every piece, and a
    profile's step is two nodes at one s with the two values."""
    link = one_link(kind).links[0]
    c = collocation(link)
    f = 3 * c.s ** 5 - 2 * c.s ** 2 + 1.0
    exact = 0.5 * c.s ** 6 - (2 / 3) * c.s ** 3 + c.s
    assert np.max(np.abs(c.Q @ f - exact)) <= 1e-9 * exact[-1]
    l_nodes = link.length - c.s
    inside = np.array([abs(v - 15.0) > 1e-9 for v in l_nodes])
    assert np.allclose(c.EI[inside], link.EI(l_nodes[inside]), rtol=1e-14)
    if kind == "stepped":
        at = np.flatnonzero(~inside)
        assert len(at) == 2 and sorted(c.EI[at]) == [1.2e5, 3.0e5]
    for row, g in zip(c.gauge_rows, link.gauges):
        assert row @ c.s ** 3 == pytest.approx((link.length - g.at) ** 3, rel=1e-12)


# --------------------------------------------------------------------------- closed forms

@pytest.mark.parametrize("up", [True, False], ids=["compression", "tension"])
def test_uniform_beam_column_closed_forms(up):
    """A weightless uniform link at 89.5 deg, its tip load nearly along it (kL ~ 1): D and dth of
    the beam-column, tan/sec (compression) or tanh/sech (tension) of kL = sqrt(N/EI) L; the
    small transverse share keeps the rotation at ~1e-2, so the elastica's O(theta^2) is below 1e-4."""
    arm = one_link("uniform", weightless=True)
    EI, L, P = 2.0e5, 40.0, 125.0
    a = math.radians(89.5 if up else -89.5)
    Ft, N = P * math.cos(a), P * abs(math.sin(a))
    kL = math.sqrt(N / EI) * L
    k3EI = (kL / L) ** 3 * EI
    if up:
        D, dth = Ft * (math.tan(kL) - kL) / k3EI, Ft * (1 / math.cos(kL) - 1) / N
    else:
        D, dth = Ft * (kL - math.tanh(kL)) / k3EI, Ft * (1 - 1 / math.cosh(kL)) / N
    so = Plant(arm, statics="second-order").solve([a], P)
    lin = Plant(arm).solve([a], P)
    assert so.D[0] == pytest.approx(D, rel=1e-4)
    assert so.dth[0] == pytest.approx(dth, rel=1e-4)
    assert abs(lin.D[0] / D - 1) > 0.3                 # the axial force matters here: 36-67 %


def test_issue_example_45_degrees():
    """The issue's uniform bar at +-45 deg with a 5 lbf tip load: D is (2/5) N L^2 / EI off the
    linear one, up (compression, softer) or down (tension, stiffer)."""
    arm = one_link("uniform", weightless=True)
    so, lin = Plant(arm, statics="second-order"), Plant(arm)
    N = 5.0 * math.sin(math.radians(45))
    for sign in (1, -1):
        q = [math.radians(45 * sign)]
        ratio = so.solve(q, 5.0).D[0] / lin.solve(q, 5.0).D[0] - 1
        assert ratio == pytest.approx(sign * 0.4 * N * 40.0 ** 2 / 2.0e5, rel=0.02)


# --------------------------------------------------------------------------- exact elastica

@pytest.mark.parametrize("kind", sorted(LINKS))
@pytest.mark.parametrize("q1_deg, payload", [(0.0, 60.0), (45.0, 100.0), (-60.0, 80.0), (100.0, 40.0)])
def test_single_links_against_exact_elastica(kind, q1_deg, payload):
    """Large deflections (tip rotation up to ~0.15 rad): pose and gauge strains of the plant
    against the shooting elastica; the linear plant is far off."""
    arm = one_link(kind)
    q = [math.radians(q1_deg)]
    ref = ArmElastica(arm.links, arm.gravity)
    r = ref.solve(q, payload)
    so = Plant(arm, statics="second-order").solve(q, payload)
    lin = Plant(arm).solve(q, payload)
    assert so.converged
    assert np.max(np.abs(so.pose - r["pose"])) <= 1e-9
    assert np.max(np.abs(lin.pose[:2] - r["pose"][:2])) > 1e-4
    link = arm.links[0]
    for j, g in enumerate(link.gauges):
        eps = g.offset * ref.moment(r, 0, g.at) / float(link.EI(np.array(g.at)))
        assert so.strains_true[0, j] == pytest.approx(eps, rel=1e-9)


ACCEPT_TARGETS = [(20, 20, 0), (40, 20, 0), (40, 10, 0), (20, 10, 0), (50, 5, 0), (15, 35, 45)]


@pytest.mark.parametrize("payload", [0, 10, 20])
@pytest.mark.parametrize("target", ACCEPT_TARGETS, ids=lambda t: "%g,%g,%g" % t)
def test_feng3_acceptance_against_exact_elastica(feng3, capsys, target, payload):
    """The issue's acceptance: `flexarm simulate --statics second-order --json`, its rigid pose
    against the elastica at the same joint angles, within 3e-3 in (it is ~1e-13)."""
    arm, _, lin, ref = feng3
    assert main(["simulate", FENG3, "--target", *map(str, target), "--payload", str(payload),
                 "--statics", "second-order", "--json"]) == 0
    rigid = json.loads(capsys.readouterr().out)["rigid"]
    q = np.radians(rigid["q_deg"])
    r = ref.solve(q, payload)["pose"]
    err = math.hypot(rigid["x"] - r[0], rigid["y"] - r[1])
    assert err <= 3e-3
    assert err <= 1e-9
    assert abs(math.radians(rigid["phi_deg"]) - r[2]) <= 1e-11
    if payload == 20:
        assert math.hypot(*(lin.solve(q, payload).pose[:2] - r[:2])) > 3e-3      # linear misses it


def test_feng3_joint_moments_against_exact_elastica(feng3):
    """The bending moment at each joint of the plant's equilibrium (its tip loads on the deflected
    geometry) is the elastica's."""
    arm, so, _, ref = feng3
    q = np.radians([70.0, -110.0, 30.0])
    r = ref.solve(q, 20.0)
    st = so.solve(q, 20.0)
    for i in range(2):
        assert st.loads[i, 1] == pytest.approx(r["joints"][i][3], rel=1e-10)


# --------------------------------------------------------------------------- PyNite P-Delta

@pytest.mark.parametrize("kind", sorted(LINKS))
@pytest.mark.parametrize("q1_deg", [89.5, -89.5])
def test_single_links_against_pynite_pdelta(kind, q1_deg):
    """Nearly axial loads with the own weight: the beam-column regime where PyNite's
    small-displacement P-Delta is exact to O(theta^2) ~ 1e-5; FE mesh O(h^2) on the tapered link."""
    arm = one_link(kind)
    q = [math.radians(q1_deg)]
    so = Plant(arm, statics="second-order").solve(q, 150.0)
    lin = Plant(arm).solve(q, 150.0)
    fe = analyse(arm.links, q, 150.0, gravity=arm.gravity)[0]
    assert so.D[0] == pytest.approx(fe[0], rel=2e-4)
    assert so.dth[0] == pytest.approx(fe[1], rel=2e-4)
    assert abs(lin.D[0] / fe[0] - 1) > 0.05                 # 11-57 %


@pytest.mark.parametrize("q_deg", [(30, -40, 10), (80, -100, 45), (-20, 60, -10)])
@pytest.mark.parametrize("payload", [10.0, 20.0])
def test_feng3_against_pynite_pdelta(feng3, q_deg, payload):
    """feng3's links' D and dth against PyNite's P-Delta of the whole frame: within 0.6 % (its
    small-displacement theory leaves out terms of order theta^2 ~ 3e-3 and the foreshortening)."""
    arm, so, _, _ = feng3
    q = np.radians(q_deg)
    st = so.solve(q, payload)
    fe = analyse(arm.links, q, payload, gravity=arm.gravity, per_link=40)
    assert np.all(np.abs(st.D - fe[:, 0]) <= 6e-3 * np.abs(fe[:, 0]))
    assert np.all(np.abs(st.dth - fe[:, 1]) <= 6e-3 * np.abs(fe[:, 1]))


# --------------------------------------------------------------------------- switch, files, cost

def test_linear_is_the_default_and_unchanged(feng3):
    arm, so, lin, _ = feng3
    assert arm.statics == "linear" and lin.statics == "linear" and lin.model.grids is None
    q = np.radians([30.0, -40.0, 10.0])
    st = lin.solve(q, 10.0)
    # the linear strains are the sensitivity rows on the converged loads, as before
    assert np.allclose(st.strains_true, np.einsum("nkj,nj->nk", lin.sensitivity, st.loads), rtol=1e-15)
    back = so.with_statics("linear").solve(q, 10.0)
    assert np.array_equal(back.pose, st.pose)


def test_arm_file_statics_field(tmp_path):
    arm = one_link("uniform", statics="second-order")
    assert arm.statics == "second-order" and Plant(arm).statics == "second-order"
    with pytest.raises(ArmFileError) as e:
        loads_arm("name: a\nstatics: nonlinear\nlinks:\n  - {length: 1, EI: 1}\n", "a.yaml")
    assert str(e.value).startswith("a.yaml:2: statics:") and "second-order" in str(e.value)
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: a\nstatics: 2\nlinks:\n  - {length: 1, EI: 1}\n")
    assert main(["simulate", str(bad), "--target", "0.5", "0.5"]) == 2


def test_batch_of_poses_matches_one_by_one(feng3):
    _, so, _, _ = feng3
    q = np.radians([[30.0, -40.0, 10.0], [80.0, -100.0, 45.0], [-20.0, 60.0, -10.0]])
    pay = np.array([0.0, 10.0, 20.0])
    batch = so.solve(q, pay)
    for k in range(3):
        one = so.solve(q[k], pay[k])
        assert np.allclose(batch.pose[k], one.pose, rtol=0, atol=1e-12)
        assert np.allclose(batch.strains[k], one.strains, rtol=1e-12)


def test_linear_z_cost_is_the_foreshortening(feng3):
    """With a second-order plant the linear Z and rigid-length kinematics leave a final pose
    error; it is the bent chords' foreshortening up to the Z constants' deflection error."""
    from flexarm.runtime.controller import deflections
    from flexarm.sim.experiment import Setup, point_to_point
    arm, so, _, _ = feng3
    setup = Setup.of(arm, plant=so, branch=-1)
    res = point_to_point(setup, (40.0, 20.0, 0.0), 20.0)
    st = so.solve(res.q, 20.0)
    chord = setup.kin.fk(st.q_true, st.D, st.dth)
    believed = setup.kin.fk(res.q, *deflections(setup.Z, st.strains, res.q, arm.gravity))
    short = math.hypot(*(st.pose[:2] - chord[:2]))
    zerr = math.hypot(*(chord[:2] - believed[:2]))
    assert res.status.name == "CONVERGED"
    assert abs(math.hypot(*(st.pose[:2] - believed[:2])) - short) <= zerr
    assert short > 5e-3 > zerr                  # at 20 lbf: ~1e-2 in against ~8e-4 in


def test_diagnose_takes_statics(capsys):
    """`flexarm diagnose --statics second-order`: the model's plant changes, the recording's
    concealed joint compliance (made on the linear plant) is still what it finds first."""
    ex = ROOT / "flexarm/data/spec_examples"
    args = ["diagnose", str(ex / "example_joint_compliance.arm.yaml"),
            str(ex / "example_joint_compliance.recording.csv"), "--json"]
    assert main(args + ["--statics", "second-order"]) == 0
    so = json.loads(capsys.readouterr().out)
    assert so["findings"][0]["effect"] == "joint_compliance" and so["findings"][0]["joint"] == 1
    with pytest.raises(SystemExit) as e:                 # argparse's own usage error
        main(args + ["--statics", "elastic"])
    assert e.value.code == 2


def test_diagnosis_names_second_order_statics_a_linear_model_left_out():
    """Issue 14 item 4: a recording of the elastica arm, diagnosed with the linear model, finds the
    registry's `second_order` at about its full share (the plant with `statics: second-order`)."""
    from tests.support import FENG3, feng3_recording
    from flexarm.diagnose.diagnosis import diagnose
    from flexarm.diagnose.recording import parse_recording
    arm = load_arm(FENG3)
    rec = parse_recording(feng3_recording(arm.with_statics("second-order"), 1), arm, path="so.csv")
    res = diagnose(arm, rec)
    assert [f.effect for f in res.findings] == ["second_order"]
    assert 0.7 < res.findings[0].value < 1.4 and res.explained
