"""Precision of the diagnosis: no finding beyond what the recording shows (issue 16).

Backward elimination takes out an effect the data do not need, wherever the forward search put
it; a finding below "strong" evidence is tentative and stays out of --improved unless asked; the
proof counts findings beyond the concealed effects per kind of case; sparse recordings have the
poses and the noise they claim (checked against the plant, not the diagnosis)."""
from dataclasses import replace

import numpy as np
import pytest
import yaml

from flexarm.data import SPEC_EXAMPLES
from flexarm.derive.armfile import load_arm
from flexarm.diagnose.proofs import generate as G
from flexarm.diagnose.proofs import prove as P
from flexarm.diagnose import selector as SL
from flexarm.diagnose.diagnosis import diagnose, result_of
from flexarm.diagnose.result import CONFIDENT
from flexarm.diagnose.effects import Candidate
from flexarm.diagnose.improved import write_improved
from flexarm.diagnose.recording import load_recording
from flexarm.diagnose.search import Named
from tests.support import cli

JC = Candidate("joint_compliance", joint=1)     # what example_joint_compliance conceals


@pytest.fixture(scope="module")
def jc():
    arm = load_arm(SPEC_EXAMPLES / "example_joint_compliance.arm.yaml")
    rec = load_recording(SPEC_EXAMPLES / "example_joint_compliance.recording.csv", arm)
    return arm, rec, diagnose(arm, rec)


def _forced(res, order):
    """A selection whose forward steps were `order` (the effect the data need least forced in)."""
    s = res.search
    fitter, K = s.fitter, s.K
    idle = fitter.screen(s.final, fitter.cands)[-1][1]       # the smallest chi-square drop at the fit
    cands = [JC if c == "jc" else idle for c in order]
    steps, prev = [], s.start
    cv_prev = SL.held_out(fitter, prev)["crit"]
    for k, c in enumerate(cands):
        fit = fitter.fit(cands[:k + 1], K)
        cv_new = SL.held_out(fitter, fit)["crit"]
        steps.append(SL.Step(SL.Move.of(c), fit, prev, cv_prev, cv_new))
        prev, cv_prev = fit, cv_new
    forced = SL.Selection(fitter, K, s.start, prev, SL.held_out(fitter, prev), steps)
    return forced, idle


def _pruned(forced):
    """The named search's exchange and elimination (flexarm.diagnose.search.Named) of `forced`."""
    return SL.backward(Named(forced.fitter), forced)


@pytest.mark.parametrize("order", [("jc", "idle"), ("idle", "jc")])
def test_backward_elimination_takes_out_what_the_data_do_not_need(jc, order):
    _, _, res = jc
    forced, idle = _forced(res, order)
    pruned = _pruned(forced)
    assert [st.cand for st in pruned.steps] == [JC]
    assert pruned.final.cands == (JC,)
    # Rebuilt from the nominal model: the kept finding's gain is its own, not the forced one's.
    assert pruned.steps[0].prev is res.search.start
    assert pruned.final.crit == pytest.approx(res.search.fitter.fit([JC], res.search.K).crit, abs=1e-6)
    # Exchanged for a better one first or taken out directly: either way said, not dropped silently.
    assert SL.Move.of(idle) in [m for m, _ in pruned.rejected]
    assert any("taken out" in why for _, why in pruned.rejected)
    # ... and on the path: the idle effect taken out (or exchanged away), the criterion not raised
    # unless the held-out poses improved
    gone = [p for p in pruned.path if SL.Move.of(idle) in (p.move, *p.replaced) and p.action != "add"]
    assert gone and all(p.crit_after <= p.crit_before or p.cv_after <= p.cv_before for p in pruned.path)
    # What the kept one earns against the final model is what it gained over the nominal one.
    assert pruned.steps[0].earned == pytest.approx(res.search.start.crit - pruned.final.crit)


def test_a_finding_below_strong_is_tentative_and_not_written_unless_asked(jc, tmp_path):
    arm, _, res = jc
    f = res.findings[0]
    assert f.strength in CONFIDENT and f.tentative is False and f.entered.delta_ebic_final < -10
    weak = replace(res, findings=(replace(f, strength="positive", tentative=True),))
    write_improved(arm, weak, tmp_path / "a.yaml")
    assert load_arm(tmp_path / "a.yaml").effects == ()
    write_improved(arm, weak, tmp_path / "b.yaml", tentative=True)
    assert [(e.effect, e.joint) for e in load_arm(tmp_path / "b.yaml").effects] == [("joint_compliance", 1)]
    assert "tentative" in yaml.safe_load((tmp_path / "b.yaml").read_text())["effects"][-1]["note"]


def test_tentative_findings_are_reported_apart(jc):
    from flexarm.diagnose.report import report_text
    _, _, res = jc
    s = _pruned(_forced(res, ("jc", "idle"))[0])
    # Grade the kept finding as if it had only just passed: the report and summary must say so.
    s.steps[0].earned = 3.0
    weak = result_of(s, [], [])
    assert weak.findings[0].strength == "positive" and weak.findings[0].tentative is True
    text = report_text(weak)
    assert "Tentative findings" in text and "Findings (most important first)" not in text
    assert weak.summary.startswith("The model may leave out")


def test_improved_tentative_needs_improved():
    out = cli(["diagnose", SPEC_EXAMPLES / "example_null.arm.yaml", SPEC_EXAMPLES / "example_null.recording.csv",
               "--improved-tentative"])
    assert out.returncode == 2 and "--improved-tentative" in out.stderr and out.stdout == ""


def test_beyond_truth_counts_each_recording_once_at_its_strongest_extra():
    def r(kind, *grades):
        return {"kind": kind, "extras": [{"strength": g} for g in grades]}
    results = [r("single"), r("single", "weak", "strong"), r("single", "positive"),
               r("pair", "very strong", "weak"), r("pair"), r("null")]
    b = P.beyond_truth(results)
    assert b["single"]["cases"] == 3 and b["single"]["with_extra"] == 2
    assert b["single"]["by_grade"] == {"very strong": 0, "strong": 1, "positive": 1, "weak": 0}
    assert b["single"]["confident"] == 1 and b["pair"]["confident"] == 1 and b["pair"]["cases"] == 2
    assert b["null"]["with_extra"] == 0 and "sparse" not in b


def test_a_stand_in_that_names_the_truth_is_not_beyond_it():
    from flexarm.derive.armfile import Effect
    truths = (Effect("joint_backlash", 0.2, joint=2),)
    stand_in = {"effect": "joint_offset", "joint": 2, "value": 0.1, "unit": "deg", "strength": "very strong",
                "delta_ebic": -50.0, "aliases": ["joint_backlash at joint 2"]}
    extra = dict(stand_in, joint=1, aliases=[])
    assert P.extras([stand_in], truths) == []
    assert [e["finding"] for e in P.extras([stand_in, extra], truths)] == ["joint_offset at joint 1"]


def test_sparse_recordings_have_fewer_poses_and_twice_the_noise():
    from flexarm.sim.plant import Plant
    arms = G.arms()
    spread = {}
    for sparse in (False, True):
        dev = []
        for k in range(6):
            case = G.make_case(k, 5, (), arm_set=arms, sparse=sparse)
            lo, hi = G.SPARSE_POSES if sparse else G.POSES
            assert lo <= case.n_poses <= hi
            arm = arms[case.arm_name]
            rows = [l.split(",") for l in case.csv.splitlines() if l and not l.startswith("#")]
            head, data = rows[0], np.array(rows[1:], dtype=float)
            q = np.radians(data[:, [head.index(f"q{i + 1}") for i in range(len(arm.links))]])
            pose = Plant(arm).solve(q, data[:, head.index("payload")]).pose
            dev += list(data[:, head.index("x")] - pose[:, 0]) + list(data[:, head.index("y")] - pose[:, 1])
        spread[sparse] = float(np.std(dev))
    assert spread[False] == pytest.approx(G.NOISE_POSE, rel=0.25)
    assert spread[True] == pytest.approx(G.SPARSE_NOISE * G.NOISE_POSE, rel=0.25)


def test_plan_keeps_the_earlier_cases_when_sparse_ones_join():
    a = P.plan(5, 2, 1, 2, 1)
    b = P.plan(5, 2, 1, 2, 1, 3)
    assert b[:len(a)] == a
    assert [c[1] for c in b[len(a):]] == ["sparse"] * 3 and len({c[0] for c in b}) == len(b)
