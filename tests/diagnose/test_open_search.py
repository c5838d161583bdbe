"""Physics outside the vocabulary (spec diagnosis.md, *open world*): the structure test, the term
search, its findings, the improved model checked on a second recording, and bad input."""
from __future__ import annotations

import json

import numpy as np
import pytest

from flexarm.derive.armfile import load_arm, loads_arm
from flexarm.diagnose import structure as ST
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.improved import write_improved
from flexarm.diagnose.recording import parse_recording
from flexarm.diagnose.result import NamedFinding, TermFinding

from tests.support import FENG3, cli, feng3_recording


def _truth(entry: str):
    return loads_arm(FENG3.read_text() + "effects:\n  - " + entry + "\n", "feng3 truth")


# --------------------------------------------------------------------------- structure test

def test_smoother_test_is_calibrated_on_noise_and_sees_a_smooth_function():
    rng = np.random.default_rng(0)
    N = 90
    v = {"q1": rng.uniform(-20, 110, N), "q2": rng.uniform(-150, -15, N), "sample": np.arange(N, dtype=float)}
    ps = [ST.smoother_test({"xy": rng.normal(size=(N, 2))}, v, seed=s)["p"] for s in range(40)]
    assert np.mean(np.array(ps) < 0.05) <= 0.15          # about 5 % under pure noise
    r = rng.normal(size=(N, 2)) + 1.5 * np.sin(np.radians(3 * v["q2"]))[:, None]
    res = ST.smoother_test({"xy": r}, v)
    assert res["p"] < 0.01 and res["variable"] == "q2"


def test_declared_noise_excess_and_suspicious():
    rng = np.random.default_rng(1)
    r = rng.normal(0, 0.005, size=(100, 2))
    ok = ST.declared_check({"xy": r}, {"x": 0.005, "y": 0.005})[0]
    assert not ok["excess"] and not ok["suspicious"]
    assert ST.declared_check({"xy": 2 * r}, {"x": 0.005, "y": 0.005})[0]["excess"]
    assert ST.declared_check({"xy": 0.3 * r}, {"x": 0.005, "y": 0.005})[0]["suspicious"]


# --------------------------------------------------------------------------- the search

def test_a_periodic_joint_error_is_found_as_a_term_and_predicts_a_second_recording(tmp_path):
    truth = _truth('{effect: te, joint: 2, quantity: joint_angle, expression: "0.3*sin(3*q2*pi/180 + 0.4)"}')
    arm = load_arm(FENG3)
    res = diagnose(arm, parse_recording(feng3_recording(truth, 1), arm, path="a.csv"))
    assert res.explained
    terms = [f for f in res.findings if isinstance(f, TermFinding)]
    assert len(terms) == 1 and len(res.findings) == 1
    f = terms[0]
    assert (f.effect, f.place.joint, f.quantity, f.depends_on) == ("transmission_error", 2, "joint_angle", ("q2",))
    amp = float(f.expression.split("*")[0])
    assert amp == pytest.approx(0.3, rel=0.05) and "3*pi/180*q2" in f.expression
    assert res.rms_after["pose"] < 0.0065 < res.rms_before["pose"] / 5
    # The plot draws the term's evidence against the variable it depends on.
    from flexarm.diagnose.plot import plot
    assert res.evidence[0]["variable"] == "q2"
    plot(res, tmp_path / "term.png")
    assert (tmp_path / "term.png").stat().st_size > 1000
    # The check a user makes: the improved arm file on another recording of the same arm.
    improved = tmp_path / "improved.yaml"
    write_improved(arm, res, improved)
    arm2 = load_arm(improved)
    assert len(arm2.terms) == 1 and arm2.terms[0].variables == ("q2",)
    res2 = diagnose(arm2, parse_recording(feng3_recording(truth, 2), arm2, path="b.csv"))
    assert res2.rms_before["pose"] < 1.5 * 0.0055 and not [g for g in res2.findings if isinstance(g, TermFinding)]
    assert any("part of the nominal model" in n for n in res2.notes)


def test_thermal_expansion_follows_an_extra_column():
    truth = _truth('{effect: th, link: 1, quantity: link_length, expression: "0.004*(temperature - 20)"}')
    arm = load_arm(FENG3)
    res = diagnose(arm, parse_recording(feng3_recording(truth, 3, declared=True), arm, path="a.csv"))
    f = [f for f in res.findings if isinstance(f, TermFinding)]
    assert f and (f[0].effect, f[0].place.link, f[0].depends_on) == ("thermal_expansion", 1, ("temperature",))
    slope, ref = f[0].expression.split("*(temperature - ")
    assert float(slope) == pytest.approx(0.004, rel=0.15) and float(ref.rstrip(")")) == pytest.approx(20, abs=2.0)


def test_a_named_effect_stays_named():
    """A joint offset is not turned into a term: the vocabulary's explanation wins."""
    truth = loads_arm(FENG3.read_text() + "effects:\n  - {effect: joint_offset, joint: 2, value: 0.3}\n", "t")
    arm = load_arm(FENG3)
    res = diagnose(arm, parse_recording(feng3_recording(truth, 4), arm, path="a.csv"))
    assert [(f.effect, f.place.joint) for f in res.findings] == [("joint_offset", 2)]
    assert isinstance(res.findings[0], NamedFinding) and res.findings[0].depends_on == ()


def test_nulls_raise_no_alarm_with_or_without_a_noise_line():
    """No finding on nothing; "not explained" is a test at p < 0.01, so one of a few may say so
    by chance (the rate over many nulls is `flexarm prove --open-world`'s)."""
    arm = load_arm(FENG3)
    results = [diagnose(arm, parse_recording(feng3_recording(arm, seed, declared=seed % 2 == 0), arm, path="n.csv"))
               for seed in (5, 6, 7, 8)]
    assert not any(r.findings for r in results)
    assert sum(not r.explained for r in results) <= 1


def test_few_poses_propose_no_term():
    truth = _truth('{effect: te, joint: 2, quantity: joint_angle, expression: "0.3*sin(3*q2*pi/180 + 0.4)"}')
    arm = load_arm(FENG3)
    res = diagnose(arm, parse_recording(feng3_recording(truth, 7, N=12), arm, path="s.csv"))
    assert not [f for f in res.findings if isinstance(f, TermFinding)]
    assert any("too few" in n for n in res.notes)


# --------------------------------------------------------------------------- command line

def _cli(*args, cwd=None):
    return cli(args, cwd)


def test_cli_json_of_a_term_and_bad_input(tmp_path):
    truth = _truth('{effect: te, joint: 2, quantity: joint_angle, expression: "0.3*sin(3*q2*pi/180 + 0.4)"}')
    rec = tmp_path / "a.csv"
    rec.write_text(feng3_recording(truth, 1))
    out = _cli("diagnose", FENG3, rec, "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    f = [f for f in d["findings"] if "quantity" in f][0]
    assert set(f) >= {"effect", "joint", "quantity", "expression", "depends_on", "interpretation"}
    # a malformed noise line: exit 2, file and line, nothing on stdout
    bad = tmp_path / "bad.csv"
    bad.write_text("# noise: x=0.005, y=oops\n" + feng3_recording(truth, 1))
    out = _cli("diagnose", FENG3, bad, "--json")
    assert out.returncode == 2 and out.stdout == "" and out.stderr.count("\n") == 1
    assert f"{bad}:1:" in out.stderr and "y=oops" in out.stderr
    # a term that needs a column the recording lacks: exit 2 naming the arm file's line and field
    arm = tmp_path / "arm.yaml"
    arm.write_text(FENG3.read_text() + "effects:\n  - {effect: th, link: 1, quantity: link_length, "
                   "expression: \"0.004*(humidity - 20)\"}\n")
    improved = tmp_path / "out.yaml"
    out = _cli("diagnose", arm, rec, "--improved", improved)
    assert out.returncode == 2 and "effects[0].expression" in out.stderr and "humidity" in out.stderr
    assert not improved.exists()
    # an unknown function or variable in a term
    arm.write_text(FENG3.read_text() + "effects:\n  - {effect: th, link: 1, quantity: link_length, "
                   "expression: \"erf(q1)\"}\n")
    out = _cli("simulate", arm, "--target", "40", "20", "0")
    assert out.returncode == 2 and ":" in out.stderr and "erf" in out.stderr and "Traceback" not in out.stderr


def test_a_term_says_which_moves_it_competed_with():
    """Issue 22 item 3: where another move of the dictionary came within what a term must earn
    (tol.OPEN_MIN_GAIN) of the chosen one, the finding, its JSON and the report name it. Checked
    independently: the rival group, fitted instead of the chosen one beside the same named
    effects, scores that close by the extended BIC."""
    from flexarm import tolerances as tol
    from flexarm.diagnose import dictionary as DI
    from flexarm.diagnose.proofs import generate_open as G
    from flexarm.diagnose.proofs import prove_open as PO
    from flexarm.diagnose.report import report_text
    from flexarm.diagnose.selector import criterion
    arms = PO.arm_set()
    # prove's case 3: a scale error of joint 1, a harmonic of q1 close behind
    case = G.make_case(3, 1993, "encoder_scale", declared=True, arm_set=arms)
    arm = arms[case.arm_name]
    res = diagnose(arm, parse_recording(case.a.csv, arm, path="a.csv"))
    term = next(f for f in res.findings if isinstance(f, TermFinding))
    assert term.competing and all(0 <= d < tol.OPEN_MIN_GAIN for _, d in term.competing)
    assert term.as_json()["competing"] == [{"move": m, "delta_ebic": d} for m, d in term.competing]
    assert all(f"competes with: {m}" in report_text(res) for m, _ in term.competing)
    # refit: the named fit the open search started from, plus the chosen or a rival group
    search = res.search
    model, fitter = search.model, search.fitter
    groups = dict(DI.build(model, model.state(search.final.physics).tau))
    K = len(fitter.cands) + len(groups)
    named = list(search.final.cands)

    def score(label):
        return criterion(fitter.fit([*named, *(b.candidate() for b in groups[label])], K), K)
    chosen = f"{term.quantity} ({term.place.words()}): {term.term_group}"
    assert chosen in groups
    for move, d in term.competing:
        assert abs(score(move) - score(chosen) - d) < 1.0


def test_a_named_stand_in_and_a_term_give_way_to_the_term_alone():
    """Issue 22 item 3: a periodic coupling of joint 1 to q2 over q2's 135 deg range is first
    stood in for by a joint-1 offset (the named search) and then a term linear in q2 (the
    forward pass); no one-for-one exchange helps, but the harmonic of q2 alone has the lower
    extended BIC, and the exchange of the pair takes it. Checked against the generator's truth
    and against the criterion of the stand-in model itself."""
    from flexarm.diagnose import dictionary as DI
    from flexarm.diagnose import open_search as OS
    from flexarm.diagnose import search as SR
    from flexarm.diagnose import selector as SL
    from flexarm.diagnose.model import RecordingModel
    from flexarm.diagnose.proofs import generate_open as GO
    arms = GO.arms()
    case = GO.make_case(9, 1993, "joint_coupling", arm_set=arms)
    assert "sin(q2*pi/180" in case.term["expression"] and case.place == {"joint": 1}
    arm = arms[case.arm_name]
    rec = parse_recording(case.a.csv, arm, path="coupling.csv")
    res = diagnose(arm, rec)
    terms = [f for f in res.findings if isinstance(f, TermFinding)]
    assert [(t.place.joint, t.depends_on) for t in terms] == [(1, ("q2",))]
    assert "sin(1*pi/180*q2 " in terms[0].expression
    amplitude = lambda e: abs(float(e.split("*sin(")[0]))      # noqa: E731
    assert amplitude(terms[0].expression) == pytest.approx(amplitude(case.term["expression"]), rel=0.25)
    assert not any(isinstance(f, NamedFinding) for f in res.findings)
    # the exchange lowered the criterion below that of the stand-ins' model
    model = RecordingModel(arm, rec)
    named = SR.run(model)
    osr = OS.run(named)
    assert [p.action for p in osr.path].count("exchange") >= 1
    offset = [c for c in named.final.cands if c.effect == "joint_offset"]
    groups = dict(DI.build(model, model.state(named.final.physics).tau))
    linear = [b.candidate() for b in groups["joint_angle (joint 1): q2"]]
    stand_in = named.fitter.fit([*offset, *linear], osr.K)
    assert osr.final.crit < SL.criterion(stand_in, osr.K)
