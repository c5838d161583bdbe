"""Encoder noise in the noise line (spec recording.md, issue 23 item 2): `q=` (every encoder) and
`q2=` (one) are carried through the kinematics and the deflections into the noise the pose
residual is judged against, so a truthful noise line on a recording with nothing left out is no
alarm, and a real joint offset on such a recording is found and called confident."""
from __future__ import annotations

import numpy as np
import pytest

from flexarm.derive.armfile import load_arm, loads_arm
from flexarm.diagnose import structure as ST
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.model import RecordingModel
from flexarm.diagnose.recording import RecordingError, parse_recording
from flexarm.sim.plant import Plant

SIGMA_Q = 0.01                   # deg, every encoder
LINE = f"# noise: x=0.005, y=0.005, phi=0.02, eps=2.0, q={SIGMA_Q}"


def _recording(truth_arm, seed, N=60, line=LINE, sigma_q=SIGMA_Q, strains=False):
    """The plant's poses at the true angles; the encoders read them with N(0, sigma_q) noise."""
    rng = np.random.default_rng(seed)
    qd = rng.uniform([-20, -150, -90], [110, -15, 90], size=(N, 3))
    pay = rng.choice([0.0, 5.0, 10.0, 15.0], size=N)
    st = Plant(truth_arm).solve(np.radians(qd), pay)
    head = ["q1", "q2", "q3"] + ([f"eps{i}_{g}" for i in (1, 2, 3) for g in (1, 2)] if strains else [])
    rows = ([line] if line else []) + [",".join(head + ["payload", "x", "y", "phi"])]
    for k in range(N):
        e = list((st.strains[k].ravel() + rng.normal(0, 2e-6, 6)) * 1e6) if strains else []
        vals = [*(qd[k] + rng.normal(0, sigma_q, 3)), *e, pay[k], st.pose[k, 0] + rng.normal(0, 0.005),
                st.pose[k, 1] + rng.normal(0, 0.005), np.degrees(st.pose[k, 2]) + rng.normal(0, 0.02)]
        rows.append(",".join(f"{v:.6f}" for v in vals))
    return "\n".join(rows) + "\n"


def test_the_noise_line_takes_every_encoder_and_one():
    arm = load_arm("feng3")
    rec = parse_recording(_recording(arm, 1, line="# noise: x=0.005, q=0.01, q2=0.03, eps1_2=3"), arm, path="r.csv")
    assert rec.noise["q"] == pytest.approx(np.radians(0.01)) and rec.noise["q2"] == pytest.approx(np.radians(0.03))
    sig = RecordingModel(arm, rec).encoder_covariance
    assert sig is not None
    for bad, words in (("q4=0.01", "3 joint"), ("q0=0.01", "expected CHANNEL"), ("eps1_3=2", "expected CHANNEL")):
        with pytest.raises(RecordingError, match=words):
            parse_recording(_recording(arm, 1, line=f"# noise: x=0.005, {bad}"), arm, path="r.csv")


def test_encoder_covariance_is_the_kinematics_jacobian():
    """Rigid check of the propagation: with no payload and a stiff arm the pose moves as the
    rigid forward kinematics, whose Jacobian is known in closed form."""
    text = load_arm("feng3").source_bytes.decode().replace("10e6*pi", "10e12*pi")
    arm = loads_arm(text, "stiff feng3")
    rec = parse_recording(_recording(arm, 2, N=8), arm, path="r.csv")
    cov = RecordingModel(arm, rec).encoder_covariance(RecordingModel(arm, rec).base)
    L = np.array(arm.lengths)
    s = np.radians(SIGMA_Q)
    for k in range(rec.n):
        phi = np.cumsum(rec.q[k])
        J = np.array([[-np.sum(L[j:] * np.sin(phi[j:])) for j in range(3)],
                      [np.sum(L[j:] * np.cos(phi[j:])) for j in range(3)]])
        np.testing.assert_allclose(cov["xy"][k], s * s * J @ J.T, rtol=2e-3, atol=1e-12)
        assert cov["phi"][k] == pytest.approx(3 * s * s, rel=1e-3)


def _alarm(res) -> bool:
    return (not res.explained) or any(not f.tentative for f in res.findings)


@pytest.mark.parametrize("strains", [False, True], ids=["weights", "strains"])
def test_twenty_truthful_nulls_raise_no_alarm(strains):
    """0.01 deg on every encoder moves feng3's tip by up to 0.01 in, twice the declared x, y
    noise: declared, it is no alarm on any of 20 recordings (each a test at p < 1e-3)."""
    arm = load_arm("feng3")
    ratios, alarms = [], []
    for seed in range(20):
        rec = parse_recording(_recording(arm, 100 + seed, strains=strains), arm, path=f"null{seed}.csv")
        res = diagnose(arm, rec)
        alarms.append(_alarm(res))
        m = RecordingModel(arm, rec)
        fit = m.residuals(m.base)
        ratios.append(ST.declared_check(fit, rec.noise, m.encoder_covariance(m.base))[0]["ratio"])
    assert not any(alarms), [i for i, a in enumerate(alarms) if a]
    assert 0.85 < np.median(ratios) < 1.15            # truthful: about one declared sigma


def test_without_the_encoders_in_the_line_the_same_recording_is_an_excess():
    """The reference: the same recordings declared without q show the encoders' share as excess."""
    arm = load_arm("feng3")
    rec = parse_recording(_recording(arm, 100, line=LINE.replace(f", q={SIGMA_Q}", "")), arm, path="n.csv")
    m = RecordingModel(arm, rec)
    d = ST.declared_check(m.residuals(m.base), rec.noise, m.encoder_covariance(m.base))[0]
    assert d["excess"] and d["ratio"] > 1.25


def test_a_joint_offset_under_encoder_noise_is_confident():
    truth = loads_arm(load_arm("feng3").source_bytes.decode()
                      + "effects:\n  - {effect: joint_offset, joint: 2, value: 0.3}\n", "truth")
    arm = load_arm("feng3")
    res = diagnose(arm, parse_recording(_recording(truth, 7), arm, path="off.csv"))
    assert res.explained
    f = res.findings
    assert [(x.effect, x.place.joint) for x in f] == [("joint_offset", 2)]
    assert not f[0].tentative and f[0].value == pytest.approx(0.3, abs=0.03)


def test_times_the_declared_noise_is_printed_once():
    """One meaning (the residual's RMS in declared standard deviations), one place: beside the
    pose RMS; the sentence that calls it too much says so without a second number."""
    arm = load_arm("feng3")
    rec = parse_recording(_recording(arm, 100, line=LINE.replace(f", q={SIGMA_Q}", "")), arm, path="n.csv")
    res = diagnose(arm, rec)
    assert not res.explained
    assert res.summary.count("times the declared noise") == 2           # pose and phi, once each
    assert "exceeds the declared noise (p = " in res.summary
    pose = res.summary.split("pose RMS")[1].split(";")[0]
    assert "times the declared noise" in pose and "(noise " not in pose
