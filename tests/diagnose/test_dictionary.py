"""The dictionary of terms as data (flexarm.diagnose.dictionary): what each basis carries, the
families' order and readings, and a new family added in one place that the search takes, folds
into one term, names and the open-world proof counts as localised on a recording it never saw."""
import re

import numpy as np
import pytest

from flexarm.derive.armfile import load_arm
from flexarm.diagnose import dictionary as DI
from flexarm.diagnose import interpretations as IN
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.model import RecordingModel
from flexarm.diagnose.proofs import generate_open as G
from flexarm.diagnose.proofs import prove_open as PO
from flexarm.diagnose.recording import parse_recording
from flexarm.diagnose.result import TermFinding
from tests.support import feng3_recording

# The dictionary per joint of a 3-joint arm, as the module's table and ADR 0016 say it: harmonics
# 1-3 (sin, cos) of 3 angles, the 3 angles, harmonics 1-2 of phi2, phi3, the step and the step
# times the torque, two torque powers, the 2 other torques, payload, sample, one column.
PER_JOINT = {"harmonic": 18, "angle": 3, "orientation": 8, "history": 1, "history_torque": 1,
             "torque_power": 2, "torque_other": 2, "payload": 1, "drift": 1, "column": 1}
PER_GAUGE = {"constant": 1, "drift": 1, "column": 1}


@pytest.fixture(scope="module")
def feng3_dictionary():
    arm = load_arm("feng3")
    rec = parse_recording(feng3_recording(arm, 5, N=60, strains=True), arm, path="feng3.csv")
    model = RecordingModel(arm, rec)
    tau = model.state(model.base).tau
    return model, tau, DI.build(model, tau)


def test_every_basis_carries_its_family_variable_and_harmonic(feng3_dictionary):
    model, tau, groups = feng3_dictionary
    values = DI.basis_values(model, tau)
    for _, bases in groups:
        for b in bases:
            assert DI.FAMILIES[b.family.name] is b.family
            assert b.variable == (b.variables[0] if b.variables else "")
            m = re.match(r"(sin|cos)\((\d+)\*pi/180\*", b.form)      # the harmonic as its form writes it
            assert b.harmonic == (int(m.group(2)) if m else None), b.form
            raw = b.fn(values)
            assert b.center == (pytest.approx(float(np.mean(raw))) if b.family.centred else 0.0)
            assert np.max(np.abs(b(values))) == pytest.approx(1.0)


def test_the_dictionary_per_place_follows_the_families_order(feng3_dictionary):
    _, _, groups = feng3_dictionary
    order = list(DI.FAMILIES)
    by_place = {}
    for _, bases in groups:
        for b in bases:
            by_place.setdefault((b.quantity, b.index), []).append(b.family.name)
    for (quantity, index), names in by_place.items():
        assert [order.index(f) for f in names] == sorted(order.index(f) for f in names), (quantity, index)
        counts = {f: names.count(f) for f in dict.fromkeys(names)}
        if quantity == "joint_angle":
            assert counts == PER_JOINT, index
        elif quantity == "gauge":
            assert counts == PER_GAUGE, index
        else:
            assert counts == {"payload": 1, "drift": 1, "column": 1}, index


def test_a_centred_family_folds_the_constant_at_its_place_into_its_term(feng3_dictionary):
    """drift and column fold: a*(x - c) is the term plus the constant correction at every pose."""
    model, tau, groups = feng3_dictionary
    values = DI.basis_values(model, tau)
    for _, bases in groups:
        for b in bases:
            if b.family.fold is None:
                assert b.family.name not in ("drift", "column")
                continue
            coef, constant = 0.37, -0.05
            m = re.fullmatch(r"([-0-9.e]+)\*\((\w+) ([-+]) ([0-9.e]+)\)", b.family.fold(b, coef, constant))
            assert m and m.group(2) == b.form, b.form
            a, c = float(m.group(1)), float(m.group(4)) * (1 if m.group(3) == "-" else -1)
            x = np.asarray(values[b.form], dtype=float)
            assert np.allclose(a * (x - c), coef * b(values) + constant, rtol=1e-4, atol=1e-5)     # 6 digits
            assert b.family.fold(b, 0.0, constant) is None


@pytest.mark.parametrize("family, quantity, variable, place, name", [
    ("harmonic", "joint_angle", "q2", {"joint": 2}, "transmission_error"),
    ("harmonic", "joint_angle", "q1", {"joint": 2}, "joint_coupling"),
    ("angle", "joint_angle", "q1", {"joint": 2}, "joint_coupling"),
    ("angle", "joint_angle", "q2", {"joint": 2}, "encoder_scale"),
    ("orientation", "joint_angle", "phi3", {"joint": 2}, "cable_along_arm"),
    ("orientation", "joint_angle", "phi2", {"joint": 2}, "counterweight"),
    ("orientation", "joint_angle", "phi2", {"joint": 3}, "orientation_load"),
    ("history", "joint_angle", "dir1", {"joint": 1}, "encoder_play"),
    ("history_torque", "joint_angle", "dir1", {"joint": 1}, "friction_hysteresis"),
    ("column", "link_length", "temperature", {"link": 1}, "thermal_expansion"),
    ("column", "gauge", "temp_c", {"link": 1, "gauge": 2}, "gauge_thermal_drift"),
    ("column", "link_length", "humidity", {"link": 1}, "unnamed_term"),
    ("drift", "link_length", "sample", {"link": 2}, "drift"),
])
def test_a_family_names_its_terms_by_its_rules(family, quantity, variable, place, name):
    got, sentence = DI.FAMILIES[family].interpret(quantity, variable, place, 2)
    assert got == name
    assert all(str(v) in sentence for v in place.values())


# ----------------------------------------------------------------------------- a new family
# A transmission whose stiffness ripples with its own angle (a harmonic drive's wave generator):
# the joint yields c(q_j) * tau_j with c rippling twice per turn. Nothing of the dictionary has
# this form (the harmonics lack the torque, joint_compliance the angle).
K = 2


def _ripple_bases(at):
    if at.quantity != "joint_angle":
        return []
    q, t = f"q{at.joint}", f"tau{at.joint}"
    group = f"{t}*h{K}{q}"
    return [DI.Form(group, f"{t}*sin({K}*pi/180*{q})", (q, t), lambda v: v[t] * np.sin(K * np.radians(v[q])), K),
            DI.Form(group, f"{t}*cos({K}*pi/180*{q})", (q, t), lambda v: v[t] * np.cos(K * np.radians(v[q])), K)]


def _ripple_join(parts):
    """The pair as the torque times one phase-shifted sine."""
    return f"{parts[0][0].variables[1]}*({DI.phase_shifted(parts)})"


RIPPLE = DI.Family("stiffness_ripple", _ripple_bases, (IN.Rule(
    "stiffness_ripple", lambda q, v, p: q == "joint_angle" and IN.joint_of(v, "q") == p.get("joint"),
    "joint {joint}'s compliance ripples {k} time(s) per turn of its own angle ({var}): a transmission "
    "whose stiffness follows its wave generator's position"),), join=_ripple_join)
# the same physics as the proof's generator conceals it (its own expression, not the dictionary's)
CONCEALED = G.Concealed("stiffness_ripple", "joint", "joint_angle", lambda rng, place, n, N: (
    f"C*tau{place['joint']}*sin({K}*pi/180*q{place['joint']} + 0.7)", f"q{place['joint']}"), unit=1e-4)
CASE = 0             # seed 1993: feng3, joint 1, 7.5 times the pose noise


@pytest.fixture
def with_ripple(monkeypatch):
    monkeypatch.setattr(DI, "FAMILIES", dict(DI.FAMILIES))     # the registration ends with the test
    DI.register(RIPPLE)
    return RIPPLE


def _phase_shifted(expression):
    m = re.fullmatch(r"tau(\d)\*\(([-0-9.e]+)\*sin\(2\*pi/180\*q(\d) ([-+]) ([0-9.]+)\)\)", expression)
    assert m, expression
    a, ph = float(m.group(2)), float(m.group(5)) * (1 if m.group(4) == "+" else -1)
    return int(m.group(1)), int(m.group(3)), a, ph


def test_a_new_family_is_searched_folded_named_and_proven(with_ripple):
    arms = PO.arm_set()
    case = G.make_case(CASE, 1993, declared=True, arm_set=arms, concealed=CONCEALED)
    arm = arms[case.arm_name]
    rec = parse_recording(case.a.csv, arm, path="ripple-A.csv")
    model = RecordingModel(arm, rec)
    groups = [label for label, _ in DI.build(model, model.state(model.base).tau)]
    j = case.place["joint"]
    assert f"joint_angle (joint {j}): tau{j}*h2q{j}" in groups          # searched: in the pool
    res = diagnose(arm, rec)
    terms = [f for f in res.findings if isinstance(f, TermFinding)]
    assert len(terms) == 1, res.findings
    f = terms[0]
    assert (f.effect, f.place.joint, f.quantity, f.term_group) == ("stiffness_ripple", j, "joint_angle", f"tau{j}*h2q{j}")
    assert f.interpretation.startswith(f"joint {j}'s compliance ripples 2 time(s) per turn of its own angle (q{j})")
    assert set(f.depends_on) == {f"q{j}", f"tau{j}"} and not f.tentative
    # folded: the pair is one term, the truth's own form, its amplitude and phase near the truth's
    jt, jq, a, ph = _phase_shifted(f.expression)
    c = float(re.match(r"([-0-9.e]+)\*", case.term["expression"]).group(1))
    a_true, ph_true = abs(c), (0.7 if c > 0 else 0.7 - np.pi)
    assert (jt, jq) == (j, j) and a == pytest.approx(a_true, rel=0.1)
    assert np.cos(ph - ph_true) > np.cos(0.1)
    # proven: the open-world proof's scoring of the same case counts it localised, and the
    # improved arm file predicts recording B (other poses, same physics) to the proof's ratio
    out = PO.run_case(1993, CASE, None, True, concealed=CONCEALED)
    assert out["family"] == "stiffness_ripple" and out["localised"]
    assert out["held_out_ratio"] <= PO.HELD_OUT_RATIO < out["nominal_ratio"]


def test_without_the_family_the_dictionary_has_no_such_term(feng3_dictionary):
    _, _, groups = feng3_dictionary
    assert "stiffness_ripple" not in DI.FAMILIES
    assert not any("*h2q" in label for label, _ in groups)
