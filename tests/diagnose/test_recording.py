"""The recording reader (../shared/spec/recording.md): every bad input of the spec's list is a
clear error naming file, line and column; nothing is silently dropped."""
import math

import numpy as np
import pytest

from flexarm.data import SPEC_EXAMPLES
from flexarm.derive.armfile import load_arm
from flexarm.errors import InputError
from flexarm.diagnose.recording import RecordingError, load_recording, parse_recording
from tests.support import REPO, cli

ROOT = REPO
EXAMPLES = SPEC_EXAMPLES
NULL_ARM = EXAMPLES / "example_null.arm.yaml"
NULL_REC = EXAMPLES / "example_null.recording.csv"


@pytest.fixture(scope="module")
def arm2():
    return load_arm(NULL_ARM)


GOOD = """sample,q1,q2,eps1_1,eps1_2,eps2_1,eps2_2,payload,x,y,phi
1,57.61,-43.04,78.69,94.47,55.6,261.17,3.0,39.5955,25.0317,13.5521
2,36.56,-120.46,11.41,24.2,0.76,1.17,0.0,20.3284,-15.9079,-83.9441
3,48.23,-141.7,8.36,28.33,1.94,-5.16,1.0,12.5702,-12.785,-93.4742
4,76.9,-67.88,6.9,11.43,-3.0,11.83,0.0,33.398,25.4478,8.9568
5,57.61,-43.04,78.69,94.47,55.6,261.17,3.0,39.5955,25.0317,13.5521
6,36.56,-120.46,11.41,24.2,0.76,1.17,0.0,20.3284,-15.9079,-83.9441
"""


def test_examples_read_in_computation_units(arm2):
    rec = load_recording(NULL_REC, arm2)
    lines = [l for l in NULL_REC.read_text().splitlines() if l.strip() and not l.startswith("#")]
    assert rec.n == len(lines) - 1
    first = lines[1].split(",")
    assert rec.q[0, 0] == pytest.approx(math.radians(float(first[1])))
    assert rec.eps[0, 0, 0] == pytest.approx(float(first[3]) * 1e-6)
    assert rec.phi[0] == pytest.approx(math.radians(float(first[-1])))
    assert rec.has_strain and rec.payload is not None
    arm3 = load_arm(EXAMPLES / "example_joint_compliance.arm.yaml")
    rec3 = load_recording(EXAMPLES / "example_joint_compliance.recording.csv", arm3)
    assert rec3.q.shape == (rec3.n, 3) and rec3.eps.shape == (rec3.n, 3, 2)


def test_good_text_columns_in_any_order_and_counted_skips(arm2):
    lines = GOOD.splitlines()
    header = lines[0].split(",")
    order = list(reversed(range(len(header))))
    text = "# a comment\n\n" + "\n".join(",".join(l.split(",")[k] for k in order) for l in lines) + "\n"
    text = text.replace("sample", "sample,extra", 1)
    text = "\n".join(l if i < 3 else l + ",7" for i, l in enumerate(text.splitlines())) + "\n"
    rec = parse_recording(text, arm2, path="r.csv")
    ref = parse_recording(GOOD, arm2)
    assert np.allclose(rec.q, ref.q) and np.allclose(rec.eps, ref.eps)
    # A numeric column beyond the spec's is a candidate variable, reported (recording.md).
    assert rec.ignored_columns == () and np.all(rec.extra["extra"] == 7.0)
    joined = " ".join(rec.notes)
    assert "1 comment and 1 blank" in joined and "candidate variables: extra" in joined


def test_declared_noise_line_and_extra_columns(arm2):
    text = "# noise: x=0.005, y=0.004, phi=0.02, eps=2.0\n" + GOOD.replace("\n", ",21.5\n").replace(
        GOOD.splitlines()[0] + ",21.5", GOOD.splitlines()[0] + ",temperature", 1)
    rec = parse_recording(text, arm2, path="r.csv")
    assert rec.noise == pytest.approx({"x": 0.005, "y": 0.004, "phi": math.radians(0.02), "eps": 2e-6})
    assert rec.noise_line == 1 and np.all(rec.extra["temperature"] == 21.5)
    assert rec.subset([0, 1]).noise == rec.noise and rec.subset([0, 1]).extra["temperature"].shape == (2,)


@pytest.mark.parametrize("line, says", [
    ("# noise: x=0.005, y=-1", "y=-1: a standard deviation must be a positive number"),
    ("# noise: x=0.005, z=1", "'z=1': expected CHANNEL=VALUE"),
    ("# noise: x 0.005", "expected CHANNEL=VALUE"),
    ("# noise:", "empty noise line"),
    ("# noise: x=0.005, x=0.006", "x given twice"),
    ("# noise: x=nan", "x=nan: a standard deviation must be a positive number"),
])
def test_malformed_noise_line_names_the_line(arm2, line, says):
    with pytest.raises(RecordingError) as exc:
        parse_recording("# first\n" + line + "\n" + GOOD, arm2, path="r.csv")
    assert str(exc.value).startswith("r.csv:2:") and says in str(exc.value)


def test_rows_without_phi_or_payload_are_counted(arm2):
    lines = GOOD.splitlines()
    parts = lines[2].split(",")
    parts[-1] = ""
    parts[7] = ""
    lines[2] = ",".join(parts)
    rec = parse_recording("\n".join(lines), arm2, path="r.csv")
    assert np.isnan(rec.phi[1]) and np.isnan(rec.payload[1])
    assert any("1 row(s) without phi" in n for n in rec.notes)
    assert any("1 row(s) without payload" in n for n in rec.notes)


def _bad(text, arm, *, line=None, column=None, words=()):
    with pytest.raises(InputError) as ei:
        parse_recording(text, arm, path="bad.csv")
    msg = str(ei.value)
    assert msg.startswith("bad.csv"), msg
    if line is not None:
        assert f"bad.csv:{line}:" in msg, msg
    if column is not None:
        assert f"column {column}" in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


def _with(text, row, col, value):
    lines = text.splitlines()
    parts = lines[row].split(",")
    parts[col] = value
    lines[row] = ",".join(parts)
    return "\n".join(lines) + "\n"


def test_missing_required_column(arm2):
    text = "\n".join(",".join(p for k, p in enumerate(l.split(",")) if k != 2) for l in GOOD.splitlines())
    _bad(text, arm2, line=1, column="q2", words=("missing required column",))
    text = "\n".join(",".join(p for k, p in enumerate(l.split(",")) if k != 9) for l in GOOD.splitlines())
    _bad(text, arm2, line=1, column="y")


def test_wrong_number_of_fields(arm2):
    lines = GOOD.splitlines()
    lines[3] = lines[3] + ",1.0"
    _bad("\n".join(lines), arm2, line=4, words=("12 fields", "11"))
    lines = GOOD.splitlines()
    lines[5] = ",".join(lines[5].split(",")[:-1])
    _bad("\n".join(lines), arm2, line=6, words=("10 fields",))


@pytest.mark.parametrize("value", ["abc", "1.2.3", "0x10", "--1"])
def test_non_numeric(arm2, value):
    _bad(_with(GOOD, 2, 4, value), arm2, line=3, column="eps1_2", words=("not a number",))


@pytest.mark.parametrize("value", ["nan", "inf", "-Infinity", "1e400"])
def test_non_finite(arm2, value):
    _bad(_with(GOOD, 4, 9, value), arm2, line=5, column="y", words=("not a finite number",))


def test_empty_required_field(arm2):
    _bad(_with(GOOD, 1, 1, ""), arm2, line=2, column="q1", words=("empty field",))
    _bad(_with(GOOD, 1, 5, ""), arm2, line=2, column="eps2_1", words=("empty field",))


def test_fewer_rows_than_the_model_needs(arm2):
    text = "\n".join(GOOD.splitlines()[:4])
    _bad(text, arm2, line=4, words=("3 data row(s)", "at least"))
    _bad("# nothing\n", arm2, words=("no header",))
    _bad("", arm2, words=("no header",))


def test_columns_that_cannot_be(arm2):
    _bad(GOOD.replace("sample,q1", "sample,q3", 1), arm2, line=1, column="q3", words=("2 joint",))
    _bad(GOOD.replace("x,y,phi", "x,x,phi", 1), arm2, line=1, column="x", words=("twice",))
    _bad(GOOD.replace("eps2_2", "eps2_3", 1), arm2, line=1, column="eps2_3", words=("no such gauge",))
    partial = "\n".join(",".join(p for k, p in enumerate(l.split(",")) if k not in (5, 6)) for l in GOOD.splitlines())
    _bad(partial, arm2, line=1, column="eps2_1", words=("every link",))
    _bad(GOOD.replace("sample,q1", ",q1", 1), arm2, line=1, words=("empty column name",))


def test_strains_on_a_link_without_gauges():
    arm = load_arm(ROOT / "arms" / "feng3.yaml")
    from dataclasses import replace
    arm = replace(arm, links=(replace(arm.links[0], gauges=()), *arm.links[1:]))
    text = "q1,q2,q3,eps1_1,eps1_2,eps2_1,eps2_2,eps3_1,eps3_2,x,y\n" + "1,2,3,4,5,6,7,8,9,10,11\n" * 6
    _bad(text, arm, line=1, column="eps1_1", words=("neither gauges nor Z",))


def test_negative_payload_and_repeated_sample(arm2):
    _bad(_with(GOOD, 3, 7, "-2"), arm2, line=4, column="payload", words=("negative",))
    _bad(_with(GOOD, 3, 0, "1"), arm2, line=2, column="sample", words=("more than once",))


def test_not_utf8_and_unreadable(arm2, tmp_path):
    _bad(b"q1,q2,x,y\n\xff\xfe,1,2,3\n", arm2, words=("UTF-8",))
    with pytest.raises(InputError, match="cannot read"):
        load_recording(tmp_path / "missing.csv", arm2)


def test_cli_bad_recording_exit_2_no_json(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text(_with(GOOD, 2, 3, "oops"))
    out = cli(["diagnose", NULL_ARM, bad, "--json"])
    assert out.returncode == 2
    assert out.stdout == ""
    assert "bad.csv:3" in out.stderr and "column eps1_1" in out.stderr and "Traceback" not in out.stderr


def test_any_text_is_read_or_refused_cleanly(arm2):
    """Whatever the bytes, the reader returns a recording or raises InputError: never a traceback."""
    from hypothesis import given, settings, strategies as st
    field = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=6),
                      st.integers(-10**6, 10**6).map(str), st.just(""))
    header = st.lists(st.sampled_from(["q1", "q2", "q3", "x", "y", "phi", "payload", "sample", "eps1_1",
                                       "eps1_2", "eps2_1", "eps2_2", "q1_cmd", "junk", ""]), max_size=12)
    rows = st.lists(st.lists(field, max_size=12), max_size=9)

    @settings(max_examples=150, deadline=None)
    @given(header, rows, st.binary(max_size=40))
    def check(h, rs, noise):
        text = "\n".join([",".join(h)] + [",".join(r) for r in rs])
        for raw in (text, text.encode() + noise):
            try:
                rec = parse_recording(raw, arm2, path="fuzz.csv")
            except InputError as exc:
                assert str(exc).startswith("fuzz.csv")
            else:
                assert rec.n >= 6 and np.all(np.isfinite(rec.q))

    check()
