"""flexarm.diagnose.result: the typed findings and the frozen Diagnosis, against the spec's
output fields (../shared/spec/diagnosis.md, *Output*) and Kass & Raftery's grades."""
import dataclasses
import json

import pytest

from flexarm.diagnose.result import (CONFIDENT, GRADES, Diagnosis, Entered, NamedFinding, TermFinding,
                                     strength)
from flexarm.vocabulary import Place

# The spec's fields of every finding, and those of a term (spec diagnosis.md, Output and Open world)
SPEC_FINDING = {"effect", "value", "unit", "stderr", "delta_bic", "channel", "aliases", "evidence",
                "strength", "tentative", "delta_ebic", "depends_on"}
SPEC_TERM = {"quantity", "expression", "depends_on", "interpretation"}


def _named(**kw):
    base = dict(effect="joint_compliance", place=Place(joint=2), value=2.1e-4, unit="deg/(lbf*in)", stderr=4e-6,
                depends_on=("tau_2",), delta_bic=-812.4, delta_ebic=-800.0, channel="pose",
                evidence="pose residual grows with tau_2 (r = 0.97)", strength="very strong", tentative=False)
    return NamedFinding(**(base | kw))


def _entered():
    return Entered(coordinate="y", where="most at high payloads", variable="tau_2", delta_ebic_final=-790.0,
                   delta_ebic_graded=-790.0, held_out=(120.0, 80.0), rivals=(("joint_offset at joint 2", "cos 0.99"),))


def _term():
    return TermFinding(effect="transmission_error", place=Place(joint=2), quantity="joint_angle",
                       expression="0.3*sin(3*pi/180*q2 + 0.4000)", depends_on=("q2",), interpretation="a periodic error",
                       value=0.3, unit="deg", stderr=0.01, delta_ebic=-50.0, channel="pose", variable="q2",
                       evidence="follows q2", term_group="h3", strength="very strong", tentative=False)


@pytest.mark.parametrize("f", [_named(entered=_entered()), _named(), _term()], ids=["named", "added", "term"])
def test_every_finding_carries_the_spec_fields_and_its_place(f):
    out = f.as_json()
    assert SPEC_FINDING <= set(out), SPEC_FINDING - set(out)
    assert out["joint"] == 2 and "link" not in out and "gauge" not in out
    assert json.loads(json.dumps(out)) == out          # plain JSON: lists, numbers, strings
    if isinstance(f, TermFinding):
        assert SPEC_TERM <= set(out) and out["depends_on"] == ["q2"]
    assert f.label == "joint_compliance at joint 2" or isinstance(f, TermFinding)


def test_a_finding_the_search_took_says_how_it_was_graded():
    f = _named(entered=_entered(), leave_one_out="11/12")
    out = f.as_json()
    assert out["delta_ebic_final"] == -790.0 and out["delta_ebic_graded"] == -790.0
    assert out["leave_one_out"] == "11/12" and out["coordinate"] == "y"
    assert "delta_ebic_graded" not in _named().as_json() and "leave_one_out" not in _named().as_json()


def test_findings_and_the_diagnosis_are_frozen():
    f = _named()
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.value = 1.0
    assert dataclasses.replace(f, value=1.0).value == 1.0 and f.value == 2.1e-4
    assert all(dataclasses.is_dataclass(c) and c.__dataclass_params__.frozen
               for c in (NamedFinding, TermFinding, Entered, Diagnosis))


def test_the_grades_are_kass_and_rafterys():
    # 2 log Bayes factor above 10 very strong, 6-10 strong, 2-6 positive, below weak (1995, sec. 3.2)
    assert [strength(d) for d in (-10.5, -7.0, -3.0, -1.0)] == list(GRADES)
    assert CONFIDENT == ("very strong", "strong")
