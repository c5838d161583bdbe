"""The arm-file reader: the spec's list of errors, through the command line, and the thesis arms.

Every case of ../shared/spec/arm-file.md "Errors the reader must catch" runs `flexarm zconstants`
in a new process (tests/support.py `cli`) on a small bad file and checks exit status 2, a one-line message that names the
file, the line and the field, and no traceback.
"""
from __future__ import annotations

import json
import math
import pathlib

import numpy as np
import pytest

from flexarm import data
from flexarm.derive.armfile import ArmFileError, load_arm, loads_arm
from tests.support import cli

ROOT = pathlib.Path(__file__).resolve().parents[1]
ARMS = sorted((ROOT / "arms").glob("*.yaml"))


def arm_text(link: str, top: str = "") -> str:
    return f"name: bad\n{top}links:\n  - length: 20.0\n{link}"


GOOD_GAUGES = "    gauges:\n      - {at: 5.0, offset: 0.25}\n      - {at: 15.0, offset: 0.25}\n"

# (id, file text, field the message must name, words it must contain)
BAD = [
    ("unknown-top-field", arm_text("    EI: 3.0e4\n", top="colour: red\n"), "colour", "unknown field"),
    ("unknown-link-field", arm_text("    EI: 3.0e4\n    stiffness: 2\n"), "links[0].stiffness", "unknown field"),
    ("unknown-gauge-field", arm_text("    EI: 3.0e4\n    gauges:\n      - {at: 5.0, offset: 0.25, gain: 2}\n"
                                     "      - {at: 15.0, offset: 0.25}\n"), "links[0].gauges[0].gain", "unknown field"),
    ("missing-name", "links:\n  - {length: 20.0, EI: 3.0e4}\n", "name", "missing"),
    ("missing-links", "name: bad\n", "links", "missing"),
    ("missing-length", "name: bad\nlinks:\n  - {EI: 3.0e4}\n", "links[0].length", "missing"),
    ("missing-EI-and-Z", arm_text("    weight_per_length: 0.1\n"), "links[0].EI", "missing"),
    ("missing-gauge-offset", arm_text("    EI: 3.0e4\n    gauges:\n      - {at: 5.0}\n      - {at: 15.0, offset: 0.25}\n"),
     "links[0].gauges[0].offset", "missing"),
    ("zero-length", "name: bad\nlinks:\n  - {length: 0.0, EI: 3.0e4}\n", "links[0].length", "positive"),
    ("negative-length", "name: bad\nlinks:\n  - {length: -3, EI: 3.0e4}\n", "links[0].length", "positive"),
    ("negative-EI", arm_text("    EI: -3.0e4\n"), "links[0].EI", "positive"),
    ("EI-negative-near-root", arm_text("    EI: \"1e5*(1 - 0.06*l)\"\n"), "links[0].EI", "positive"),
    ("EI-zero-in-a-segment", arm_text("    EI: [{until: 5.0, value: 3e4}, {until: 20.0, value: 0}]\n"),
     "links[0].EI", "positive"),
    ("EI-not-finite", arm_text("    EI: \"1/(l - 10)**2\"\n"), "links[0].EI", "finite"),
    ("negative-weight", arm_text("    EI: 3.0e4\n    weight_per_length: -0.1\n"), "links[0].weight_per_length", "negative"),
    ("weight-negative-somewhere", arm_text("    EI: 3.0e4\n    weight_per_length: \"0.1 - 0.01*l\"\n"),
     "links[0].weight_per_length", "negative"),
    ("negative-tip-weight", arm_text("    EI: 3.0e4\n    tip_weight: -1\n"), "links[0].tip_weight", "negative"),
    ("gauge-beyond-root", arm_text("    EI: 3.0e4\n    gauges:\n      - {at: 5.0, offset: 0.25}\n      - {at: 25.0, offset: 0.25}\n"),
     "links[0].gauges[1].at", "outside"),
    ("gauge-before-tip", arm_text("    EI: 3.0e4\n    gauges:\n      - {at: -1.0, offset: 0.25}\n      - {at: 15.0, offset: 0.25}\n"),
     "links[0].gauges[0].at", "outside"),
    ("gauges-same-place", arm_text("    EI: 3.0e4\n    gauges:\n      - {at: 7.0, offset: 0.25}\n      - {at: 7.0, offset: 0.5}\n"),
     "links[0].gauges[1].at", "both gauges"),
    ("gauges-unsolvable", arm_text("    EI: 3.0e4\n    gauges:\n      - {at: 0.0, offset: 0.25}\n      - {at: 0.001, offset: 0.25}\n"),
     "links[0].gauges", "condition number"),
    ("one-gauge", arm_text("    EI: 3.0e4\n    gauges:\n      - {at: 7.0, offset: 0.25}\n"), "links[0].gauges", "exactly two"),
    ("gauge-on-neutral-surface", arm_text("    EI: 3.0e4\n    gauges:\n      - {at: 5.0, offset: 0.0}\n      - {at: 15.0, offset: 0.25}\n"),
     "links[0].gauges[0].offset", "neutral"),
    ("gauge-on-a-step-of-EI", arm_text("    EI: [{until: 5.0, value: 3e4}, {until: 20.0, value: 5e4}]\n" + GOOD_GAUGES),
     "links[0].gauges[0].at", "step"),
    ("expr-unknown-name", arm_text("    EI: \"3e4*(1 + x)\"\n"), "links[0].EI", "unknown name 'x'"),
    ("expr-attribute", arm_text("    EI: \"l.real + 3e4\"\n"), "links[0].EI", "attribute"),
    ("expr-other-function", arm_text("    EI: \"abs(l) + 3e4\"\n"), "links[0].EI", "not allowed"),
    ("expr-dunder-import", arm_text("    EI: \"__import__('os').system('touch x')\"\n"), "links[0].EI", "not allowed"),
    ("expr-lambda", arm_text("    EI: \"(lambda: 3e4)()\"\n"), "links[0].EI", "not allowed"),
    ("expr-comprehension", arm_text("    EI: \"[3e4 for _ in l]\"\n"), "links[0].EI", "not allowed"),
    ("expr-import-statement", arm_text("    EI: \"import os\"\n"), "links[0].EI", "syntax"),
    ("expr-syntax", arm_text("    EI: \"3e4*(1 + l\"\n"), "links[0].EI", "syntax"),
    ("expr-string-constant", arm_text("    EI: \"'3e4'\"\n"), "links[0].EI", "not a real number"),
    ("expr-huge-power", arm_text("    EI: \"9**9**9\"\n"), "links[0].EI", "exponent"),
    ("expr-modulo", arm_text("    EI: \"3e4 % 7\"\n"), "links[0].EI", "not allowed"),
    ("expr-keyword-argument", arm_text("    EI: \"sqrt(x=l)\"\n"), "links[0].EI", "one argument"),
    ("segments-overlap", arm_text("    EI: [{until: 10.0, value: 3e4}, {until: 8.0, value: 4e4}, {until: 20.0, value: 5e4}]\n"),
     "links[0].EI[1].until", "overlap"),
    ("segments-repeat-a-break", arm_text("    EI: [{until: 10.0, value: 3e4}, {until: 10.0, value: 4e4}, {until: 20.0, value: 5e4}]\n"),
     "links[0].EI[1].until", "empty segment"),
    ("segments-end-short", arm_text("    EI: [{until: 10.0, value: 3e4}, {until: 18.0, value: 4e4}]\n"),
     "links[0].EI[1].until", "not at the link's length"),
    ("segments-run-past", arm_text("    EI: [{until: 10.0, value: 3e4}, {until: 22.0, value: 4e4}]\n"),
     "links[0].EI[1].until", "past the link's length"),
    ("segments-with-a-gap", arm_text("    EI: [{until: 10.0, value: 3e4}, {from: 12.0, until: 20.0, value: 5e4}]\n"),
     "links[0].EI[1].from", "unknown field"),
    ("segments-missing-until", arm_text("    EI: [{value: 3e4}]\n"), "links[0].EI[0].until", "missing"),
    ("segments-empty", arm_text("    EI: []\n"), "links[0].EI", "empty"),
    ("weight-segments-short", arm_text("    EI: 3e4\n    weight_per_length: [{until: 12.0, value: 0.1}]\n"),
     "links[0].weight_per_length[0].until", "not at the link's length"),
    ("Z-five-numbers", arm_text("    Z: [1, 2, 3, 4, 5]\n"), "links[0].Z", "six numbers"),
    ("Z-seven-numbers", arm_text("    Z: [1, 2, 3, 4, 5, 6, 7]\n"), "links[0].Z", "six numbers"),
    ("Z-not-a-list", arm_text("    Z: 133.3\n"), "links[0].Z", "six numbers"),
    ("Z-not-numbers", arm_text("    Z: [1, 2, three, 4, 5, 6]\n"), "links[0].Z[2]", "expected a number"),
    ("length-not-a-number", "name: bad\nlinks:\n  - {length: long, EI: 3.0e4}\n", "links[0].length", "expected a number"),
    ("bad-name", "name: Bad Name\nlinks:\n  - {length: 20.0, EI: 3.0e4}\n", "name", "must match"),
    ("too-many-links", "name: bad\nlinks:\n" + "  - {length: 1.0, EI: 3.0e4}\n" * 7, "links", "1 to 6"),
    ("no-links", "name: bad\nlinks: []\n", "links", "1 to 6"),
    ("gravity-zero", "name: bad\ngravity: [0, 0]\nlinks:\n  - {length: 20.0, EI: 3.0e4}\n", "gravity", "no direction"),
    ("gravity-three", "name: bad\ngravity: [0, -1, 0]\nlinks:\n  - {length: 20.0, EI: 3.0e4}\n", "gravity", "two numbers"),
    ("negative-payload", "name: bad\npayload: -1\nlinks:\n  - {length: 20.0, EI: 3.0e4}\n", "payload", "negative"),
    ("field-twice", "name: bad\nname: worse\nlinks:\n  - {length: 20.0, EI: 3.0e4}\n", "name", "twice"),
    ("python-tag", "name: bad\nlinks:\n  - length: !!python/object/apply:os.system ['touch x']\n    EI: 3.0e4\n",
     "", "tag"),
    ("number-too-large", arm_text("    EI: \"1e400*l + 1\"\n"), "links[0].EI", "not finite"),
    ("yaml-alias-cycle", "name: bad\nlinks: &x [*x]\n", "", "refers to the value that contains it"),
    ("yaml-billion-laughs", "name: bad\n" + "".join(
        f"k{i}: &a{i} [" + ", ".join([f"*a{i - 1}" if i else "x"] * 9) + "]\n" for i in range(8))
     + "links:\n  - {length: 20.0, EI: 3.0e4}\n", "", "YAML values"),
    ("yaml-too-deep", "name: bad\nlinks: " + "[" * 3000 + "]" * 3000 + "\n", "", "nested too deeply"),
    ("unknown-effect", "name: bad\nlinks:\n  - {length: 20.0, EI: 3.0e4}\neffects:\n  - {effect: magic, value: 1}\n",
     "effects[0].effect", "unknown effect"),
]


def run_cli(args, cwd):
    # The bound is a hang guard (a broken reader must not stall CI), not a speed assertion.
    return cli(args, cwd)


@pytest.mark.parametrize("text, fieldname, words", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_arm_file_exit_2_names_field(tmp_path, text, fieldname, words):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    out = run_cli(["zconstants", "bad.yaml"], tmp_path)
    assert out.returncode == 2, out.stdout + out.stderr
    msg = out.stderr.strip()
    assert "Traceback" not in out.stderr
    assert len(msg.splitlines()) == 1, msg
    assert "bad.yaml:" in msg
    if fieldname:
        assert f" {fieldname}:" in msg, msg
    assert words.lower() in msg.lower(), msg
    assert out.stdout == ""
    assert not (tmp_path / "x").exists()          # nothing in the file ran


def test_error_gives_the_line_of_the_field(tmp_path):
    text = arm_text("    EI: 3.0e4\n    gauges:\n      - {at: 5.0, offset: 0.25}\n      - {at: 25.0, offset: 0.25}\n")
    with pytest.raises(ArmFileError) as exc:
        loads_arm(text, "bad.yaml")
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "25.0" in s)
    assert exc.value.line == line
    assert str(exc.value).startswith(f"bad.yaml:{line}: links[0].gauges[1].at:")


def test_code_in_an_expression_is_never_run(tmp_path):
    """The parser builds SymPy objects node by node; an injection attempt is refused, and the
    file it would create does not appear (also not through sympify-style evaluation of strings)."""
    attempts = ["__import__('os').system('touch x')",
                "exp(l).__class__.__base__",
                "sin(__import__('os').system('touch x'))",
                "l + (lambda: __import__('os').system('touch x'))()"]
    for i, a in enumerate(attempts):
        (tmp_path / f"a{i}.yaml").write_text(arm_text(f"    EI: \"{a}\"\n"))
        out = run_cli(["zconstants", f"a{i}.yaml"], tmp_path)
        assert out.returncode == 2 and "links[0].EI" in out.stderr, out.stderr
    assert not (tmp_path / "x").exists()


def test_aliases_that_repeat_a_link_are_fine():
    arm = loads_arm("name: a\nlinks:\n  - &rod {length: 20.0, EI: 3.0e4}\n  - *rod\n")
    assert arm.lengths == (20.0, 20.0)


def test_cli_missing_file(tmp_path):
    out = run_cli(["zconstants", "nope.yaml"], tmp_path)
    assert out.returncode == 2 and "nope.yaml" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize("path", ARMS, ids=[p.stem for p in ARMS])
def test_committed_arms_read(path):
    arm = load_arm(path)
    assert arm.name == path.stem
    assert 1 <= len(arm.links) <= 6
    for k in arm.links:
        assert k.EI is not None or k.Z is not None


SPEC_EXAMPLES = sorted(data.SPEC_EXAMPLES.glob("*.arm.yaml"))


@pytest.mark.parametrize("path", SPEC_EXAMPLES, ids=[p.stem for p in SPEC_EXAMPLES])
def test_spec_example_arms_read(path):
    arm = load_arm(path)
    assert arm.links and all(k.EI is not None or k.Z is not None for k in arm.links)


def test_feng3_matches_table_ix():
    """Table IX (tables/table09_simulation_arm.csv): lengths 30, 20, 5 in; rods of radius 0.5 in,
    E = 1e7 psi; payload 10 lbf; aluminium's weight density 0.0975 lbf/in^3 (thesis README)."""
    arm = load_arm(ROOT / "arms" / "feng3.yaml")
    assert arm.lengths == (30.0, 20.0, 5.0)
    assert arm.payload == 10.0 and arm.gravity == (0.0, -1.0)
    EI = 1e7 * np.pi * 0.5**4 / 4
    G = 0.0975 * np.pi * 0.5**2
    for k in arm.links:
        x = np.linspace(0, k.length, 7)
        np.testing.assert_allclose(k.EI(x), EI, rtol=1e-15)
        np.testing.assert_allclose(k.weight(x), G, rtol=1e-15)
        assert [g.at / k.length for g in k.gauges] == pytest.approx([0.2, 0.7])


def test_feng2_and_composite_carry_the_thesis_z():
    feng2 = load_arm(ROOT / "arms" / "feng2.yaml")
    assert [k.Z for k in feng2.links] == [(79.89, 186.41, 0.0, 26.21, 0.83, 0.0),
                                          (185.68, 584.90, 0.0, 11.85, 31.96, 0.0)]
    assert all(k.EI is None for k in feng2.links)
    comp = load_arm(ROOT / "arms" / "composite_beam.yaml")
    row = data.thesis_table("table06_composite_z.csv").read_text().splitlines()[1].split(",")[1:]
    assert comp.links[0].Z == tuple(float(v) for v in row)


def test_zconstants_json_shape(tmp_path):
    out = run_cli(["zconstants", str(ROOT / "arms" / "feng3.yaml"), "--json"], tmp_path)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert len(doc["links"]) == 3
    for link in doc["links"]:
        assert len(link["Z"]) == 6 and all(isinstance(z, float) for z in link["Z"])
        assert link["method"] in ("symbolic", "numeric")
        assert set(link["compliance"]) == {"D", "dth"}
        for row in link["compliance"].values():
            assert set(row) == {"Ft", "M0", "c"}
    # Uniform links with their own weight: D(c=1) is the textbook cantilever sag G L^4 / (8 EI).
    EI, G = 1e7 * np.pi * 0.5**4 / 4, 0.0975 * np.pi * 0.5**2
    for link, L in zip(doc["links"], (30.0, 20.0, 5.0)):
        assert link["compliance"]["D"]["c"] == pytest.approx(G * L**4 / (8 * EI), rel=1e-12)
        assert link["compliance"]["dth"]["Ft"] == pytest.approx(L**2 / (2 * EI), rel=1e-12)


def test_zconstants_text_and_symbolic(tmp_path):
    out = run_cli(["zconstants", str(ROOT / "arms" / "alu_bar.yaml"), "--symbolic"], tmp_path)
    assert out.returncode == 0, out.stderr
    assert "method symbolic" in out.stdout and "133.333, 666.667, 0, 40, 40, 0" in out.stdout
    assert "Z1 = -L**2*(3*H_2 - 2*L)/(6*U_1*(H_1 - H_2))" in out.stdout
    assert "Integral(l**2/EI(l), (l, 0, L))" in out.stdout       # the general form, eq. (2.15)


def test_id_only_arm_json(tmp_path):
    out = run_cli(["zconstants", str(ROOT / "arms" / "feng2.yaml"), "--json"], tmp_path)
    doc = json.loads(out.stdout)
    assert [d["method"] for d in doc["links"]] == ["none", "none"]
    assert doc["links"][0]["compliance"] is None and doc["links"][0]["Z"][0] == 79.89


def test_numbers_in_several_spellings():
    """PyYAML reads 10e6 (no dot) as a string; the reader accepts it as the number it is."""
    a = loads_arm("name: n\nlinks:\n  - {length: 20, EI: 3e4, weight_per_length: 1e-2}\n")
    b = loads_arm("name: n\nlinks:\n  - {length: 20.0, EI: 30000.0, weight_per_length: 0.01}\n")
    x = np.linspace(0, 20, 5)
    np.testing.assert_array_equal(a.links[0].EI(x), b.links[0].EI(x))
    np.testing.assert_array_equal(a.links[0].weight(x), b.links[0].weight(x))


def test_segments_are_evaluated_piecewise():
    a = loads_arm("name: s\nlinks:\n  - length: 30\n    EI: [{until: 10, value: 2e5}, {until: 30, value: \"4e5*(1 + 0.01*l)\"}]\n")
    p = a.links[0].EI
    assert p(np.array([0.0, 9.999]))[1] == 2e5
    assert p(np.array([10.0]))[0] == pytest.approx(4e5 * 1.1)
    assert p(np.array([30.0]))[0] == pytest.approx(4e5 * 1.3)
    assert len(p.segments) == 2 and p.segments[-1].end == 30.0


# --------------------------------------------------------------------------- fuzzing the parsers

from hypothesis import HealthCheck, given, settings, strategies as st

import sympy as sp

from flexarm.derive import expr as E

_TOKENS = ["l", "pi", "1", "2.5", "1e3", "0", "+", "-", "*", "/", "**", "(", ")", "sqrt", "exp", "log",
           "sin", "cos", "tan", "abs", "x", ".", ",", "[", "]", "'", "_", "__import__", "lambda", ":", "=",
           "%", "//", "@", "if", "else", "1j", " ", "9" * 30]
_ALLOWED_FUNCS = (sp.exp, sp.log, sp.sin, sp.cos, sp.tan)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.sampled_from(_TOKENS), max_size=25).map("".join))
def test_expression_parser_only_builds_whitelisted_trees(text):
    """Any text: an ExpressionError, or an expression in l of the whitelist. Nothing else escapes."""
    try:
        e = E.parse(text)
    except E.ExpressionError:
        return
    assert e.free_symbols <= {E.l}
    for f in e.atoms(sp.Function):
        assert isinstance(f, _ALLOWED_FUNCS), f


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(alphabet="abcdefghlnoty_:-[]{},.0123456789 \n&*!'\"", max_size=120))
def test_arm_reader_raises_only_arm_file_errors(text):
    try:
        loads_arm("name: f\nlinks:\n  - length: 20.0\n    EI: 3e4\n" + text)
    except ArmFileError:
        pass


def test_arm_pickles_after_evaluation():
    """Arms cross process boundaries (sim.prove's pool): the lambdify cache must not stop that."""
    import pickle
    arm = load_arm(ROOT / "arms" / "feng3.yaml")
    before = arm.links[0].EI(np.array([1.0, 2.0]))
    back = pickle.loads(pickle.dumps(arm))
    np.testing.assert_array_equal(back.links[0].EI(np.array([1.0, 2.0])), before)
    assert back == arm


# --------------------------------------------------------------------------- terms

TERM_ARM = "name: t\nlinks:\n  - {length: 30, EI: 4.9e5}\n  - {length: 20, EI: 4.9e5}\neffects:\n"


@pytest.mark.parametrize("entry, field, says", [
    ('{effect: te, joint: 2, quantity: joint_angle, expression: "0.1*q7"}', "effects[0].expression", "unknown variable 'q7'"),
    ('{effect: te, joint: 2, quantity: joint_angle, expression: "0.1*x"}', "effects[0].expression", "unknown variable 'x'"),
    ('{effect: te, joint: 2, quantity: joint_angle, expression: "erf(q2)"}', "effects[0].expression", "call of 'erf' is not allowed"),
    ('{effect: te, joint: 2, quantity: joint_angle, expression: "__import__(\'os\')"}', "effects[0].expression", "not allowed"),
    ('{effect: te, joint: 2, quantity: joint_angle, expression: "q2.real"}', "effects[0].expression", "attribute access"),
    ('{effect: te, link: 2, quantity: joint_angle, expression: "q2"}', "effects[0].joint", "needs joint"),
    ('{effect: te, joint: 2, quantity: torque, expression: "q2"}', "effects[0].quantity", "unknown quantity 'torque'"),
    ('{effect: joint_offset, joint: 2, quantity: joint_angle, expression: "q2"}', "effects[0].effect", "is a named effect"),
    ('{effect: te, link: 1, quantity: gauge, expression: "1"}', "effects[0].gauge", "needs gauge"),
])
def test_bad_terms_are_refused_with_the_field(tmp_path, entry, field, says):
    p = tmp_path / "t.yaml"
    p.write_text(TERM_ARM + "  - " + entry + "\n")
    with pytest.raises(ArmFileError) as exc:
        load_arm(p)
    assert exc.value.field == field and says in exc.value.message and exc.value.line == 6


def test_a_term_reads_its_variables_and_columns(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text(TERM_ARM + '  - {effect: te, joint: 2, quantity: joint_angle, expression: "0.3*sin(3*q2*pi/180) + 0.01*sign(tau1)*abs(temperature)"}\n')
    t = load_arm(p).terms[0]
    assert t.variables == ("q2", "tau1", "temperature") and t.columns == ("temperature",)
    v = t({"q2": np.array([30.0]), "tau1": np.array([-2.0]), "temperature": np.array([-20.0])})
    assert v[0] == pytest.approx(0.3 * math.sin(math.radians(90.0)) - 0.2)
