"""The Operon anchor of `flexarm prove --open-world` (flexarm.diagnose.proofs.anchor_operon):
on recordings of the open-world generator whose concealed term is known, Operon's regression at
the place it picks finds the term's place and variable and its arm file predicts recording B;
on a null it writes nothing."""
from __future__ import annotations

import pytest

from flexarm.diagnose.proofs import anchor_operon as A
from flexarm.diagnose.proofs import generate_open as G
from flexarm.diagnose.proofs import prove_open as P

SEED = 1993
pytestmark = pytest.mark.skipif(not A.available(), reason="pyoperon not installed (pip install pyoperon)")


def _case(family):
    index = next(i for i, fam, _ in P.plan(15, 20) if fam == family)
    declared = next(d for i, fam, d in P.plan(15, 20) if i == index)
    return G.make_case(index, SEED, family, declared=declared, arm_set=P.arm_set())


def _diagnosed(case):
    from flexarm.diagnose.diagnosis import diagnose
    from flexarm.diagnose.recording import parse_recording
    arm = P.arm_set()[case.arm_name]
    return arm, diagnose(arm, parse_recording(case.a.csv, arm, path="a.csv"))


@pytest.mark.parametrize("family", ["thermal_expansion", "hysteresis"])
def test_operon_finds_the_place_and_variable_and_predicts_b(family, tmp_path):
    case = _case(family)
    arm, res = _diagnosed(case)
    terms, scored, names = A.anchor(res.search)
    assert len(terms) == 1 and case.variable in names
    assert all(s["delta_bic"] is None or s["delta_bic"] == s["delta_bic"] for s in scored)
    out = P.operon_anchor(arm, res, case, tmp_path / "operon.yaml")
    assert out["localised"], (case.place, case.variable, out["terms"])
    assert case.variable in A.variables_of(out["terms"][0], names)
    nominal = P.pose_rms_on_b(arm, case) / G.NOISE_POSE
    assert out["held_out_ratio"] <= min(P.HELD_OUT_RATIO, nominal)


def test_operon_writes_nothing_on_a_null(tmp_path):
    case = _case(None)
    assert case.null
    arm, res = _diagnosed(case)
    terms, scored, _ = A.anchor(res.search)
    assert terms == [] and scored and all(s["delta_bic"] is None or s["delta_bic"] > -A.OPERON_MIN_GAIN
                                          for s in scored)
    out = P.operon_anchor(arm, res, case, tmp_path / "operon.yaml")
    assert out["localised"] is None and out["terms"] == []


def test_operon_expressions_are_read_by_the_arm_files_parser():
    """Operon's `^` is the grammar's `**`."""
    from flexarm.derive.expr import parse_term
    import sympy as sp
    q1 = sp.Symbol("q1", real=True)
    assert sp.simplify(parse_term(A.grammar("(0.5 * (q1 ^ 2))"), ["q1"]) - q1**2 / 2) == 0
