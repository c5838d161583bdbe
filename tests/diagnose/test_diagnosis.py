"""The diagnosis against recordings it did not make: the spec's examples (an independent
simulator), corrupted copies of them, the improved model fed back, the statistics on known
closed forms, and the thesis' two-link experiment."""
import csv
import json
import math

import numpy as np
import pytest

from flexarm import tolerances as tol
from flexarm.data import SPEC_EXAMPLES, thesis_table
from flexarm.derive.armfile import load_arm
from flexarm.diagnose import selection as S
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.improved import write_improved
from flexarm.diagnose.recording import load_recording, parse_recording
from tests.support import REPO, cli

ROOT = REPO
EXAMPLES = SPEC_EXAMPLES
TABLE = thesis_table("table17_20_experiment_two_link.csv")
JC_TRUE = 4.296e-4       # examples/README.md: joint 1 yields 4.296e-4 deg per lbf*in


def _example(name):
    arm = load_arm(EXAMPLES / f"example_{name}.arm.yaml")
    return arm, load_recording(EXAMPLES / f"example_{name}.recording.csv", arm)


@pytest.fixture(scope="module")
def null_case():
    arm, rec = _example("null")
    return arm, rec, diagnose(arm, rec)


@pytest.fixture(scope="module")
def jc_case():
    arm, rec = _example("joint_compliance")
    return arm, rec, diagnose(arm, rec)


def test_null_example_has_no_findings(null_case):
    _, _, res = null_case
    assert res.findings == ()
    assert res.explained
    # The noise the README states: gauges about 2 microstrain, pose 0.005 in, phi 0.02 deg.
    assert res.noise["strain"] == pytest.approx(2.0, rel=0.25)
    assert res.noise["pose"] == pytest.approx(0.005, rel=0.3)
    assert res.noise["phi"] == pytest.approx(0.02, rel=0.4)


def test_joint_compliance_example_is_found(jc_case):
    _, _, res = jc_case
    assert len(res.findings) == 1
    f = res.findings[0]
    assert (f.effect, f.place.joint) == ("joint_compliance", 1)
    assert f.value == pytest.approx(JC_TRUE, rel=0.02)
    assert abs(f.value - JC_TRUE) < 4 * f.stderr
    assert f.channel == "pose" and "tau_1" in f.evidence
    assert res.rms_after["pose"] < 0.1 * res.rms_before["pose"]
    assert res.held_out["pose"] < 1.3 * res.rms_after["pose"]
    assert res.explained


def test_improved_model_closes_the_loop(jc_case, tmp_path):
    from flexarm.sim.plant import Plant
    arm, rec, res = jc_case
    path = tmp_path / "improved.yaml"
    write_improved(arm, res, path)
    better = load_arm(path)
    assert [(e.effect, e.joint) for e in better.effects] == [("joint_compliance", 1)]
    Plant(better)                                   # simulate can use it
    again = diagnose(better, rec)
    assert again.findings == ()
    assert again.rms_before["pose"] == pytest.approx(res.rms_after["pose"], rel=1e-6)


def _corrupt(path, edits):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    for row, col, fn in edits:
        parts = lines[row].split(",")
        k = header.index(col)
        parts[k] = repr(fn(float(parts[k])))
        lines[row] = ",".join(parts)
    return "\n".join(lines) + "\n"


def test_corrupted_rows_give_no_confident_wrong_finding():
    arm, _ = _example("null")
    text = _corrupt(EXAMPLES / "example_null.recording.csv",
                    [(5, "x", lambda v: v + 1.5), (17, "q2", lambda v: v - 6.0), (40, "eps1_2", lambda v: -v - 300)])
    res = diagnose(arm, parse_recording(text, arm, path="corrupt.csv"))
    assert res.findings == ()
    assert set(res.flagged_lines) == {6, 18, 41}


def test_corrupted_rows_do_not_hide_the_effect():
    arm, _ = _example("joint_compliance")
    text = _corrupt(EXAMPLES / "example_joint_compliance.recording.csv",
                    [(3, "y", lambda v: v - 2.0), (30, "q1", lambda v: v + 4.0)])
    res = diagnose(arm, parse_recording(text, arm, path="corrupt.csv"))
    f = res.findings[0]
    assert (f.effect, f.place.joint) == ("joint_compliance", 1)
    assert f.value == pytest.approx(JC_TRUE, rel=0.03)
    assert {4, 31} <= set(res.flagged_lines)


def test_backlash_with_one_torque_sign_is_an_alias_of_an_offset(jc_case):
    # tau_1 > 0 at every pose of this example, so a play at joint 1 and an offset there move
    # the data identically: the search must say so rather than pick one.
    from flexarm.diagnose.effects import Candidate
    _, _, res = jc_case
    fitter = res.search.fitter
    assert np.all(res.search.model.variables()["tau_1"] > 0)
    sigma = res.search.start.sigma
    a = fitter.weighted(fitter.raw_column(Candidate("joint_offset", joint=1)), sigma)
    b = fitter.weighted(fitter.raw_column(Candidate("joint_backlash", joint=1)), sigma)
    assert abs(S.cosine(a, b)) > tol.ALIAS_COSINE
    assert S.identifiability(np.stack([a, b], axis=1))["identifiable"] is False


def test_cli_json_and_plot(tmp_path):
    png = tmp_path / "r.png"
    out = cli(["diagnose", EXAMPLES / "example_joint_compliance.arm.yaml",
               EXAMPLES / "example_joint_compliance.recording.csv", "--json", "--plot", png], check=True)
    data = json.loads(out.stdout)
    for key in ("explained", "findings", "residual_rms_before", "residual_rms_after", "held_out_rms_after",
                "noise_estimate", "summary"):
        assert key in data
    f = data["findings"][0]
    for key in ("effect", "joint", "value", "unit", "stderr", "delta_bic", "channel", "aliases", "evidence"):
        assert key in f
    assert f["unit"] == "deg/(lbf*in)"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_human_report_by_default():
    out = cli(["diagnose", EXAMPLES / "example_null.arm.yaml", EXAMPLES / "example_null.recording.csv"], check=True)
    assert out.stdout.startswith("The model explains this recording")
    assert "Findings: none." in out.stdout


# --------------------------------------------------------------------------- statistics

def test_profiled_likelihood_and_ebic_closed_forms():
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 2.0, 50), rng.normal(0, 1e-6, 30)
    blocks = {"a": a, "b": b}
    want = 50 * math.log(a @ a / 50) + 30 * math.log(b @ b / 30)
    assert S.neg2loglik(blocks) == pytest.approx(want)
    assert S.bic(blocks, 2) == pytest.approx(want + 2 * math.log(80))
    assert S.ebic(blocks, 2, 10) == pytest.approx(want + 2 * math.log(80) + 2 * math.log(45))


def test_identifiability_rank_and_condition():
    x = np.linspace(0, 1, 40)
    good = np.stack([np.ones_like(x), x], axis=1)
    same = np.stack([x, 3 * x], axis=1)
    assert S.identifiability(good)["identifiable"]
    r = S.identifiability(same)
    assert r["rank"] == 1 and not r["identifiable"]


def test_folds_partition_and_structure_score():
    fs = S.folds(23, 4)
    assert sorted(np.concatenate(fs).tolist()) == list(range(23))
    rng = np.random.default_rng(1)
    v = rng.normal(size=200)
    assert abs(S.structure_score(rng.normal(size=200), v)[1]) < tol.STRUCTURE_Z
    assert S.structure_score(v + 0.3 * rng.normal(size=200), v)[1] > tol.STRUCTURE_Z


# --------------------------------------------------------------------------- real data

def test_thesis_recording_is_tables_17_to_20():
    arm = load_arm(ROOT / "arms" / "feng2.yaml")
    rec = load_recording(ROOT / "sim" / "data" / "thesis_two_link.recording.csv", arm)
    rows = list(csv.DictReader(TABLE.open()))
    assert rec.n == len(rows) == 8
    assert np.allclose(np.degrees(rec.q), [[float(r["theta1_deg"]), float(r["theta2_deg"])] for r in rows])
    assert np.allclose(rec.x, [float(r["measured_x"]) for r in rows])
    assert np.allclose(rec.y, [float(r["measured_y"]) for r in rows])


def test_thesis_experiment_is_diagnosed_honestly():
    arm = load_arm(ROOT / "arms" / "feng2.yaml")
    rec = load_recording(ROOT / "sim" / "data" / "thesis_two_link.recording.csv", arm)
    res = diagnose(arm, rec)
    # No stiffness, no weight, no strains: nothing that acts through a torque has a signature.
    dead = {c.label for c in res.search.unidentifiable}
    assert {"joint_compliance at joint 1", "joint_compliance at joint 2", "gravity_tilt"} <= dead
    assert any("rigid" in n for n in res.notes)
    assert "Caution" in res.summary and "8 poses" in res.summary
    assert res.rms_after["pose"] < res.rms_before["pose"]


def _without_strains(name):
    arm = load_arm(EXAMPLES / f"example_{name}.arm.yaml")
    lines = (EXAMPLES / f"example_{name}.recording.csv").read_text().splitlines()
    keep = [i for i, c in enumerate(lines[0].split(",")) if not c.startswith("eps")]
    text = "\n".join(",".join(l.split(",")[i] for i in keep) for l in lines)
    return arm, parse_recording(text, arm, path=f"{name}-pose-only.csv")


def test_pose_only_examples_check_the_weight_model():
    """Without gauges the deflections come from the plant's weight model: the independent
    simulator's null recording must then still be noise, and its joint spring still found."""
    arm, rec = _without_strains("null")
    res = diagnose(arm, rec)
    assert res.findings == () and res.rms_before["pose"] < 1.3 * 0.005
    arm, rec = _without_strains("joint_compliance")
    res = diagnose(arm, rec)
    f = res.findings[0]
    assert (f.effect, f.place.joint) == ("joint_compliance", 1)
    assert f.value == pytest.approx(JC_TRUE, rel=0.02)


# --------------------------------------------------------------------------- effects by equivalent physics
# Recordings of an effect made WITHOUT the plant's code for that effect, through a physically
# equivalent situation: a missing tip weight is a heavier payload, a tilted gravity is the whole
# arm rotated, a backlash is a per-pose offset by the torque's sign, a gauge gain is a rescaled
# column. The diagnosis must name the effect and its size.

def _recording(arm, q_deg, pay, pose, eps, seed):
    from flexarm.diagnose.proofs.generate import csv_text
    rng = np.random.default_rng(seed)
    N = len(q_deg)
    x = pose[:, 0] + rng.normal(0, 0.005, N)
    y = pose[:, 1] + rng.normal(0, 0.005, N)
    phi = np.degrees(pose[:, 2]) + rng.normal(0, 0.02, N)
    e = (eps + rng.normal(0, 2e-6, eps.shape)) * 1e6
    return parse_recording(csv_text(np.round(q_deg, 2), e, pay, x, y, phi), arm, path="equivalent.csv")


@pytest.fixture(scope="module")
def feng3_poses():
    from flexarm.sim.plant import Plant
    arm = load_arm(ROOT / "arms" / "feng3.yaml")
    rng = np.random.default_rng(5)
    q = rng.uniform([-20, -150, -90], [110, -15, 90], size=(80, 3))
    pay = rng.choice([0.0, 5.0, 10.0, 15.0], size=80)
    return arm, Plant(arm), q, pay


def _first(res):
    f = res.findings[0]
    return f.effect, f.place.joint or f.place.link, f.value


def test_tip_weight_as_a_heavier_payload(feng3_poses):
    arm, plant, q, pay = feng3_poses
    st = plant.solve(np.radians(q), pay + 1.5)            # 1.5 lbf more at the end-effector
    res = diagnose(arm, _recording(arm, q, pay, st.pose, st.strains, 1))
    eff, where, v = _first(res)
    assert (eff, where) == ("tip_weight", 3) and v == pytest.approx(1.5, rel=0.05)


def test_gravity_tilt_as_a_rotated_arm(feng3_poses):
    arm, plant, q, pay = feng3_poses
    a = 1.2                                                # deg, gravity turned counter-clockwise
    qr = q.copy()
    qr[:, 0] -= a                                          # the arm seen from the tilted gravity
    st = plant.solve(np.radians(qr), pay)
    c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
    pose = np.stack([c * st.pose[:, 0] - s * st.pose[:, 1], s * st.pose[:, 0] + c * st.pose[:, 1],
                     st.pose[:, 2] + math.radians(a)], axis=1)
    res = diagnose(arm, _recording(arm, q, pay, pose, st.strains, 2))
    eff, _, v = _first(res)
    # Only the strains see a tilt (the pose path takes its deflections from them), so its size is
    # the least certain of the library: judged by its own standard error.
    assert eff == "gravity_tilt" and abs(v - a) < 4 * res.findings[0].stderr
    assert v == pytest.approx(a, rel=0.15)


def test_backlash_as_offsets_by_torque_sign(feng3_poses):
    from flexarm.derive.armfile import Effect
    arm, plant, q, pay = feng3_poses
    play, j = 0.3, 3
    tau = plant.solve(np.radians(q), pay).tau[:, j - 1]
    assert min(np.mean(tau > 0), np.mean(tau < 0)) > 0.2
    cw = plant.with_effects([Effect("joint_offset", -play / 2, joint=j)]).solve(np.radians(q), pay)
    ccw = plant.with_effects([Effect("joint_offset", play / 2, joint=j)]).solve(np.radians(q), pay)
    pos = (tau > 0)[:, None]
    pose = np.where(pos, cw.pose, ccw.pose)
    eps = np.where(pos[..., None], cw.strains, ccw.strains)
    res = diagnose(arm, _recording(arm, q, pay, pose, eps, 3))
    eff, where, v = _first(res)
    assert (eff, where) == ("joint_backlash", j) and v == pytest.approx(play, rel=0.05)


def test_gauge_gain_as_a_rescaled_column(feng3_poses):
    arm, plant, q, pay = feng3_poses
    st = plant.solve(np.radians(q), pay)
    eps = st.strains.copy()
    eps[:, 1, 0] *= 1.06                                   # gauge 1 of link 2 reads 6 % high
    res = diagnose(arm, _recording(arm, q, pay, st.pose, eps, 4))
    f = res.findings[0]
    assert (f.effect, f.place.link, f.place.gauge) == ("gauge_gain", 2, 1)
    assert f.value == pytest.approx(0.06, rel=0.1)


# --------------------------------------------------------------------------- the effect registry

def test_a_new_effect_is_one_registry_entry_plus_its_physics(monkeypatch, tmp_path):
    """A stiffness error of a link (EI off by a factor): declared once, given its physics in the
    plant, and from then on read by the arm-file reader, simulated, a candidate, and found."""
    from flexarm import vocabulary as V
    from flexarm.diagnose import effects as EF
    from flexarm.sim import plant as P

    kind = V.EffectKind(
        "link_softness", ("link",), "fraction", "link compliance is (1 + value) times the arm file's",
        depends_on=lambda p, n: [f"q{j}" for j in range(1, n + 1)],
        explaining=lambda p: f"link {p['link']} angle", words="apparent softness of link {link}",
        scale=lambda ctx, p: 0.01, proof_size=(0.05, 0.2, True, None))

    def softer(f, v):          # the physics: every compliance of the link scaled
        k = (1.0 + v)[:, None]
        return {**f, "compliance": f["compliance"] * k[:, :, None], "cw": f["cw"] * k}

    monkeypatch.setitem(V.REGISTRY, kind.name, kind)
    monkeypatch.setitem(P.STATICS, kind.name, softer)
    assert EF.REGISTRY is V.REGISTRY

    arm_text = (REPO / "arms" / "feng3.yaml").read_text()
    arm_file = tmp_path / "soft.yaml"
    arm_file.write_text(arm_text + "\neffects:\n  - {effect: link_softness, link: 2, value: 0.15}\n")
    arm = load_arm(arm_file)                                   # the reader knows it
    assert arm.effects[0].effect == "link_softness"
    nominal = load_arm(REPO / "arms" / "feng3.yaml")
    q = np.radians([[30.0, -40.0, 10.0]])
    D0 = P.Plant(nominal).solve(q, 10.0).D
    D1 = P.Plant(arm).solve(q, 10.0).D                          # the plant simulates it
    assert D1[0, 1] == pytest.approx(1.15 * D0[0, 1], rel=0.02)
    assert D1[0, 0] == pytest.approx(D0[0, 0], rel=0.02)
    cands = EF.candidates(3, with_strain=False)
    assert EF.Candidate("link_softness", link=2) in cands       # a candidate of the search

    # A pose-only recording of the soft arm, diagnosed against the nominal one: it is found.
    rng = np.random.default_rng(4)
    qd = rng.uniform([-20, -150, -90], [110, -15, 90], size=(80, 3))
    pay = rng.choice([0.0, 5.0, 10.0, 20.0], size=80)
    st = P.Plant(arm).solve(np.radians(qd), pay)
    rows = ["q1,q2,q3,payload,x,y,phi"]
    for k in range(80):
        x, y, ph = st.pose[k]
        rows.append(",".join(f"{v:.4f}" for v in (*qd[k], pay[k], x + rng.normal(0, 0.003),
                                                     y + rng.normal(0, 0.003), np.degrees(ph))))
    rec = parse_recording("\n".join(rows) + "\n", nominal, path="soft.csv")
    res = diagnose(nominal, rec)
    assert res.findings and res.findings[0].effect == "link_softness" and res.findings[0].place.link == 2
    assert res.findings[0].value == pytest.approx(0.15, rel=0.1)
