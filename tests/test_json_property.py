"""Property (issue 12): every subcommand's `--json`, on random valid and invalid input, gives
either one strict JSON document on stdout (exit 0 or 1) or nothing on stdout and a final
one-line `flexarm ...` message on stderr (exit 2); never a traceback, never a warning.

Run in-process (flexarm.cli.main) so that a few hundred inputs cost minutes, not hours; the
subprocess checks of each reproduction are in test_hostile.py. `prove --json FILE` is a long run
and writes a file: its bad options are covered by the argparse layer this test exercises too.
"""
from __future__ import annotations

import contextlib
import io
import json
import pathlib
import tempfile
import warnings

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexarm import cli, data

ROOT = pathlib.Path(__file__).resolve().parents[1]
SPEC = pathlib.Path(data.__file__).parent / "spec_examples"
LOADINGS = pathlib.Path(data.__file__).parent / "thesis_tables" / "table02_aluminum_identification.csv"
SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def strict(text):
    def no(c):
        raise AssertionError(f"not strict JSON: {c}")
    return json.loads(text, parse_constant=no)


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(record=True) as caught, \
            contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        warnings.simplefilter("always")
        try:
            rc = cli.main([str(a) for a in argv])
        except SystemExit as exc:          # argparse's own usage errors
            rc = exc.code
    stdout, stderr = out.getvalue(), err.getvalue()
    assert not caught, [str(w.message) for w in caught]
    assert "Traceback" not in stderr and "Warning" not in stderr, stderr
    assert rc in (0, 1, 2), (rc, stderr)
    if rc == 2:
        assert stdout == "", stdout[:300]
        lines = stderr.splitlines()
        # one line, argparse's usage errors too (issue 24 item 23)
        assert len(lines) == 1 and lines[0].startswith("flexarm"), stderr
    else:
        strict(stdout)
    return rc, stdout, stderr


NUMBER_TEXT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr),
    st.integers(-10 ** 400, 10 ** 400).map(str),
    st.sampled_from(["1_000", "010", "0x10", "1:30", "\u0662\u0660", "\uff12\uff10", "1e-320",
                     "1e308", "-0", "", "abc", ".5", "5.", "1e400", "nan", "-inf", "20"]),
)
GOOD = st.sampled_from(["20.0", "5", "30", "0.25", "3.0e4", "490873.85", "1e5"])
NUM = st.one_of(GOOD, GOOD, GOOD, GOOD, NUMBER_TEXT)       # mostly valid: the deep paths run too
ATOM = st.one_of(st.just("l"), st.just("pi"), GOOD, NUMBER_TEXT.filter(lambda s: s and "\n" not in s))
EXPR = st.recursive(ATOM, lambda e: st.one_of(
    st.tuples(e, st.sampled_from(["+", "-", "*", "/", "**"]), e).map(lambda t: f"({t[0]}{t[1]}{t[2]})"),
    st.tuples(st.sampled_from(["sqrt", "exp", "log", "sin", "cos", "tan", "abs", "__import__"]), e)
    .map(lambda t: f"{t[0]}({t[1]})")), max_leaves=6)
NAME = st.one_of(st.just("t"), st.just("t"), st.just("t"), st.text(max_size=6),
                 st.sampled_from(["a-b", "_", "0abc", "math", "x\n", "__pycache__", "n" * 70]))


@st.composite
def arm_text(draw):
    # half the files hostile anywhere, half with good numbers and a random EI expression
    num = NUM if draw(st.booleans()) else GOOD
    links = []
    for _ in range(draw(st.integers(1, 2))):
        ei = draw(st.one_of(num, EXPR.map(lambda e: f'"1e5*(2+{e})"'), EXPR.map(lambda e: f'"{e}"')))
        g = ""
        if draw(st.booleans()):
            g = (f"\n    gauges:\n      - {{at: {draw(num)}, offset: {draw(num)}}}"
                 f"\n      - {{at: {draw(num)}, offset: {draw(num)}}}")
        w = f"\n    weight_per_length: {draw(num)}" if draw(st.booleans()) else ""
        links.append(f"  - length: {draw(num)}\n    EI: {ei}{w}{g}")
    name = draw(NAME)
    return f"name: {json.dumps(name)}\npayload: {draw(num)}\nlinks:\n" + "\n".join(links) + "\n"


@settings(max_examples=40, **SETTINGS)
@given(arm_text())
def test_zconstants_json(text):
    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "a.yaml"
        p.write_bytes(text.encode("utf-8", "replace"))
        run(["zconstants", p, "--json", "--timeout", "0.5"])


def _mutate_csv(text, draw, cells=1):
    rows = [r.split(",") for r in text.splitlines()]
    for _ in range(cells):
        i = draw(st.integers(0, len(rows) - 1))
        j = draw(st.integers(0, len(rows[i]) - 1))
        rows[i][j] = draw(st.one_of(NUMBER_TEXT, st.text(max_size=4)))
    return "\n".join(",".join(r) for r in rows) + "\n"


@settings(max_examples=40, **SETTINGS)
@given(st.data())
def test_identify_json(data_):
    text = LOADINGS.read_text()
    if data_.draw(st.booleans()):
        text = _mutate_csv(text, data_.draw, data_.draw(st.integers(1, 3)))
    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "l.csv"
        p.write_bytes(text.encode("utf-8", "replace"))
        run(["identify", p, "--json", *(["--offset"] if data_.draw(st.booleans()) else [])])


COORD = st.sampled_from(["20", "30", "5", "0", "10", "-10", "40", "25.5"])


@settings(max_examples=20, **SETTINGS)
@given(st.data())
def test_simulate_json(data_):
    draw = data_.draw
    hostile = draw(st.booleans())        # half hostile, half targets in reach or near it
    num = NUM if hostile else COORD
    mode = draw(st.sampled_from(["point", "path"]))
    steps = draw(st.sampled_from(["1", "3", "0", "20000", "x"] if hostile else ["1", "3"]))
    argv = ["simulate", ROOT / "arms" / "feng3.yaml", "--json", "--mode", mode, "--steps", steps]
    for _ in range(draw(st.integers(1, 2))):
        argv += ["--target", draw(num), draw(num), draw(num)]
    payload = draw(st.one_of(st.none(), num))
    if payload is not None:
        argv += ["--payload", payload]
    run(argv)


@settings(max_examples=6, **SETTINGS)
@given(st.data())
def test_diagnose_json(data_):
    rec = (SPEC / "example_joint_compliance.recording.csv").read_text()
    if data_.draw(st.booleans()):
        rec = _mutate_csv(rec, data_.draw)
    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "r.csv"
        p.write_bytes(rec.encode("utf-8", "replace"))
        run(["diagnose", SPEC / "example_joint_compliance.arm.yaml", p, "--json"])


@settings(max_examples=10, **SETTINGS)
@given(st.lists(st.sampled_from(["--json", "--all", "feng3", "", "-"]), max_size=2))
def test_arms_json(extra):
    run(["arms", "--json", *extra])
