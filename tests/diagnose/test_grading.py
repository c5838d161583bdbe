"""flexarm.diagnose.grading: a finding's last grade (issue 22 item 5): the weaker of how the search
took it and what it earns in the final model, and tentative below what the recording resolves."""
import math
from dataclasses import replace

import numpy as np
import pytest

from flexarm.diagnose import grading as GR
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.proofs import generate as G
from flexarm.diagnose.recording import parse_recording
from flexarm.diagnose.result import CONFIDENT, NamedFinding


@pytest.fixture(scope="module")
def offset_case():
    """A recording with a joint offset concealed, diagnosed."""
    arms = G.arms()
    case = G.make_case(8, 1993, ("joint_offset",), arm_set=arms)
    arm = arms[case.arm_name]
    rec = parse_recording(case.csv, arm, path="offset.csv")
    return case, rec, diagnose(arm, rec)


def test_encoder_step_is_the_recorded_decimal_or_the_declared_noise(offset_case):
    _, rec, _ = offset_case
    # the generator writes the angles with two decimals (flexarm.diagnose.proofs.generate)
    assert GR.encoder_step(rec) == pytest.approx(0.01)
    coarse = replace(rec, noise={**(rec.noise or {}), "q": math.radians(0.05)})
    assert GR.encoder_step(coarse) == pytest.approx(0.05)


def test_a_resolved_finding_keeps_its_grade_and_a_tiny_one_is_tentative(offset_case):
    case, rec, res = offset_case
    (truth,) = case.truths
    (f,) = [f for f in res.findings if isinstance(f, NamedFinding) and f.effect == "joint_offset"]
    assert f.place.joint == truth.joint and f.strength in CONFIDENT and not f.tentative
    search = res.search
    fit, fitter = search.final, search.fitter
    (cs,) = [cs for _, cs in GR.moves(fit.cands) if cs[0].effect == "joint_offset"]
    assert GR.resolved(f, cs, fitter, fit, rec, GR.encoder_step(rec))
    # the same offset a third of the encoders' step: not resolved, whatever its evidence
    k = fit.cands.index(cs[0])
    tiny = replace(fit, values=np.where(np.arange(len(fit.values)) == k, 0.003, fit.values))
    assert not GR.resolved(replace(f, value=0.003), cs, fitter, tiny, rec, GR.encoder_step(rec))
    # with encoders taken as exact: an offset whose largest displacement is half the pose noise
    # is not resolved, one of twice the noise is
    sigma = GR.block_noise(fit, rec)["xy"]
    reach = float(np.max(np.hypot(rec.x, rec.y)))
    for share, seen in ((0.5, False), (2.0, True)):
        v = math.degrees(share * sigma / reach)
        at = replace(fit, values=np.where(np.arange(len(fit.values)) == k, v, fit.values))
        assert GR.resolved(replace(f, value=v), cs, fitter, at, rec, 0.0) == seen, share


def test_regrade_caps_what_the_recording_does_not_resolve(offset_case):
    """regrade on a diagnosis whose offset is replaced by one below the encoders' step: tentative,
    positive at most; the other findings as they were."""
    _, rec, res = offset_case
    search = res.search
    k = [i for i, c in enumerate(search.final.cands) if c.effect == "joint_offset"][0]
    search_tiny = replace(search, final=replace(search.final, values=np.where(
        np.arange(len(search.final.values)) == k, 0.003, search.final.values)))
    findings = [replace(f, value=0.003) if isinstance(f, NamedFinding) and f.effect == "joint_offset" else f
                for f in res.findings]
    out = GR.regrade(findings, search_tiny, None)
    for a, b in zip(findings, out):
        if a.effect == "joint_offset":
            assert b.tentative and b.strength not in CONFIDENT
        else:
            assert b == a


def test_the_report_and_json_carry_the_number_and_why():
    """A regraded finding prints the number its grade was read from, and why its size is not
    resolved (spec diagnosis.md: the number shown with a grade is the one that made it)."""
    from flexarm.diagnose.report import grade_text
    from flexarm.vocabulary import Place
    why = "its 0.003 deg is below the encoders' resolution (0.01 deg)"
    f = NamedFinding("joint_offset", Place(joint=1), 0.003, "deg", 0.001, ("q1",), -40.0, -40.0, "pose", "",
                     "positive", True, graded_on=-3.0, unresolved=why)
    assert grade_text(f) == f"delta EBIC -3.0 (positive; -40.0 when it entered; {why})"
    js = f.as_json()
    assert js["delta_ebic_graded"] == -3.0 and js["unresolved"] == why and js["tentative"] is True
    plain = replace(f, graded_on=None, unresolved="", strength="very strong", tentative=False)
    assert "unresolved" not in plain.as_json() and "delta_ebic_graded" not in plain.as_json()
