"""Hostile input (issue 12): each of the seventeen reproductions through the command line.

Every refusal is checked the same way (`refused`): exit status 2, nothing on stdout, one line on
stderr naming the file or the option, no traceback, no warning; and where a command writes, the
folder it would write into is compared before and after (`tree`): nothing written, nothing lost.
"""
from __future__ import annotations

import json
import pathlib
import re
import shutil
import signal
import subprocess

import pytest

from tests.support import (ALU, ARM, FENG3, FLEXARM, GAUGES, REC, REPO, clean, cli, messages, one_link, refused,
                           run_c_controller, tree, write)

ROOT = REPO


def strict_json(text):
    def no(c):
        raise ValueError(f"not JSON: {c}")
    return json.loads(text, parse_constant=no)


# --------------------------------------------------------------------------- 1, 16: names

def test_1_spec_example_derives_to_valid_c(tmp_path):
    out = cli(["derive", ARM, "--out", tmp_path / "g"], tmp_path)
    clean(out)
    assert out.returncode == 0, out.stderr
    folder = tmp_path / "g" / "example-joint-compliance"
    assert (folder / "example-joint-compliance.c").exists()
    if shutil.which("gcc"):
        cc = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c",
                             "example-joint-compliance.c", "-I.", "-o", str(tmp_path / "x.o")],
                            cwd=folder, capture_output=True, text=True)
        assert cc.returncode == 0, cc.stderr
        # the functions carry the one identifier flexarm.names makes of the name
        assert "int example_joint_compliance_ik(" in (folder / "example-joint-compliance.h").read_text()


@pytest.mark.parametrize("name", ["a-b", "_", "-", "0abc"])
def test_1_names_the_spec_allows_derive(tmp_path, name):
    arm = write(tmp_path, "a.yaml", one_link(name=f'"{name}"'))
    out = cli(["derive", arm, "--out", tmp_path / "g"], tmp_path)
    clean(out)
    assert out.returncode == 0, out.stderr
    folder = tmp_path / "g" / name
    assert (folder / f"{name}.h").exists() and (folder / "kinematics.py").exists()
    if shutil.which("gcc"):
        cc = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c",
                             f"./{name}.c", "-I.", "-o", str(tmp_path / "x.o")],
                            cwd=folder, capture_output=True, text=True)
        assert cc.returncode == 0, cc.stderr


@pytest.mark.parametrize("name", ["__pycache__", "math", "float", "stdint"])
def test_16_reserved_names_refused_by_the_reader(tmp_path, name):
    arm = write(tmp_path, "a.yaml", one_link(name=name))
    before = tree(tmp_path)
    refused(cli(["derive", arm, "--out", tmp_path / "g"], tmp_path), "a.yaml:1: name:", "reserved")
    assert tree(tmp_path) == before


# --------------------------------------------------------------------------- 2-5: numbers

@pytest.mark.parametrize("ei, lo, hi", [
    ("1e6*((l-15.05)**2 - 0.0001)", 15.04, 15.06),     # negative between two sample points
    ("1e6*(l-5)**2", 5.0, 5.0),                        # zero (double root)
    ("1e6/(l-5)**2", 5.0, 5.0),                        # pole
    ("1e6*(l-7.123456789)**2", 7.123456, 7.123458),    # zero no binary fraction hits
])
def test_2_EI_zero_or_negative_between_samples_refused_with_the_place(tmp_path, ei, lo, hi):
    arm = write(tmp_path, "a.yaml", one_link(ei=f'"{ei}"'))
    msg = refused(cli(["zconstants", arm, "--json"], tmp_path), "a.yaml:4: links[0].EI:")
    at = float(msg.rsplit("l=", 1)[1])
    assert lo - 1e-6 <= at <= hi + 1e-6, msg


def test_2_EI_positive_with_a_narrow_margin_accepted(tmp_path):
    # the same parabola lifted: min 1e6 * 1e-4 = 100 > 0; Z against the closed form's signs
    arm = write(tmp_path, "a.yaml", one_link(ei='"1e6*((l-15.05)**2 + 0.0001)"'))
    out = cli(["zconstants", arm, "--json"], tmp_path)
    clean(out)
    assert out.returncode == 0, out.stderr
    link = strict_json(out.stdout)["links"][0]
    assert link["compliance"]["D"]["Ft"] > 0 and link["compliance"]["dth"]["M0"] > 0


def test_3_gauge_offset_subnormal(tmp_path):
    arm = write(tmp_path, "a.yaml", one_link(gauges=GAUGES.replace("0.25", "1e-320")))
    refused(cli(["zconstants", arm], tmp_path), "a.yaml:3: links[0]", "double precision")


@pytest.mark.parametrize("field", ["length", "EI"])
def test_4_three_hundred_digit_integer(tmp_path, field):
    big = "1" * 300 if field == "length" else "1" * 320
    text = one_link(length=big, gauges="") if field == "length" else one_link(ei=big)
    arm = write(tmp_path, "a.yaml", text)
    refused(cli(["zconstants", arm, "--json"], tmp_path), "a.yaml:", "links[0]")


@pytest.mark.parametrize("json_flag", [[], ["--json"]])
def test_5_length_1e308_refused_not_printed(tmp_path, json_flag):
    arm = write(tmp_path, "a.yaml", one_link(length="1e308", gauges=""))
    # beyond what the IK carries, so refused by the reader (issue 24 item 6)
    refused(cli(["zconstants", arm, *json_flag], tmp_path), "a.yaml:3: links[0].length", "outside")


# --------------------------------------------------------------------------- 6-9: simulate, plots


def test_6_simulate_payload_1e300(tmp_path):
    refused(cli(["simulate", FENG3, "--target", 40, 20, 0, "--payload", "1e300", "--json"], tmp_path),
            "feng3.yaml", "not finite")


def test_7_steps_bounded_with_the_limit_in_the_message(tmp_path):
    refused(cli(["simulate", FENG3, "--target", 40, 20, 0, "--target", 40, 10, 0, "--mode", "path",
                 "--steps", 1000000000], tmp_path), "--steps", "10000")
    many = [a for _ in range(1001) for a in ("--target", "40", "20", "0")]
    refused(cli(["simulate", FENG3, *many], tmp_path), "--target", "1000")


def test_8_simulate_plot_into_a_missing_directory(tmp_path):
    before = tree(tmp_path)
    refused(cli(["simulate", FENG3, "--target", 40, 20, 0, "--plot", tmp_path / "no" / "x.png"],
                tmp_path), "--plot", "no such directory")
    assert tree(tmp_path) == before


def test_8_simulate_plot_written_whole(tmp_path):
    out = cli(["simulate", FENG3, "--target", 40, 20, 0, "--plot", "arm.png"], tmp_path)
    clean(out)
    assert out.returncode == 0, out.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["arm.png"]          # no temporary left
    assert (tmp_path / "arm.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def spec_copy(tmp_path):
    shutil.copy(ARM, tmp_path / "a.yaml")
    shutil.copy(REC, tmp_path / "r.csv")
    return tmp_path


@pytest.mark.parametrize("plot, words", [("r.csv", "unsupported file type"), (".", "not a file name"),
                                         ("sub", "directory")])
def test_9_diagnose_plot_path_refused_before_the_work(spec_copy, plot, words):
    (spec_copy / "sub").mkdir()
    before = tree(spec_copy)
    refused(cli(["diagnose", "a.yaml", "r.csv", "--plot", plot], spec_copy), "--plot", words)
    assert tree(spec_copy) == before            # r.csv intact, no sub.png, no ..png


def test_also_improved_onto_an_input_refused(spec_copy):
    before = tree(spec_copy)
    for target in ("a.yaml", "./r.csv"):
        refused(cli(["diagnose", "a.yaml", "r.csv", "--improved", target], spec_copy),
                "--improved", "input file")
    assert tree(spec_copy) == before


# --------------------------------------------------------------------------- 10-12: derive's folder


def test_10_out_on_a_file(tmp_path):
    write(tmp_path, "f", "mine")
    before = tree(tmp_path)
    refused(cli(["derive", ALU, "--out", "f"], tmp_path), "--out", "not a directory")
    refused(cli(["derive", ALU, "--out", "f/sub"], tmp_path), "--out", "not a directory")
    assert tree(tmp_path) == before


def test_10_out_unwritable(tmp_path):
    # /proc refuses a new folder to anyone, root included (chmod would not stop root)
    refused(cli(["derive", ALU, "--out", "/proc/flexarm-out"], tmp_path), "--out", "/proc")


def test_10_name_too_long(tmp_path):
    arm = write(tmp_path, "a.yaml", one_link(name="n" * 300))
    before = tree(tmp_path)
    refused(cli(["derive", arm, "--out", tmp_path / "g"], tmp_path), "a.yaml:1: name:", "64")
    assert tree(tmp_path) == before


def test_11_derive_never_deletes_a_file_it_did_not_write(tmp_path):
    g = tmp_path / "g"
    assert cli(["derive", ALU, "--out", g], tmp_path).returncode == 0
    folder = g / "alu_bar"
    (folder / "notes.txt").write_text("my notes")
    before = tree(tmp_path)
    refused(cli(["derive", ALU, "--out", g], tmp_path), "notes.txt", "not written by flexarm")
    assert tree(tmp_path) == before
    # derive's mark in a file is no proof derive wrote it (a user's copy quotes it): only what the
    # manifest lists goes (issue 24 item 1, tests/test_hostile24.py)
    (folder / "notes.txt").unlink()
    (folder / "alu_bar_old.c").write_text("/* Generated by `flexarm derive` from x.yaml */\n")
    refused(cli(["derive", ALU, "--out", g], tmp_path), "alu_bar_old.c")
    assert (folder / "alu_bar_old.c").exists()
    (folder / "alu_bar_old.c").unlink()
    assert cli(["derive", ALU, "--out", g, "--check"], tmp_path).returncode == 0


def test_12_replace_folder_interrupted_keeps_the_old_folder(tmp_path, monkeypatch):
    from flexarm import outpaths
    folder = tmp_path / "arm"
    outpaths.replace_folder("t", folder, {"a.c": b"old a", "a.py": b"old py"}, lambda p: True)
    calls = []
    real = pathlib.Path.write_bytes

    def interrupted(self, data):
        calls.append(self.name)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, data)
    monkeypatch.setattr(pathlib.Path, "write_bytes", interrupted)
    with pytest.raises(KeyboardInterrupt):
        outpaths.replace_folder("t", folder, {"a.c": b"new a", "a.py": b"new py"}, lambda p: True)
    monkeypatch.undo()
    assert tree(folder) == {"a.c": b"old a", "a.py": b"old py"}
    assert [p.name for p in tmp_path.iterdir()] == ["arm"]       # no temporary folder left


def test_12_ctrl_c_exits_130_with_one_line(tmp_path):
    g = tmp_path / "g"
    assert cli(["derive", FENG3, "--out", g], tmp_path).returncode == 0
    before = tree(tmp_path)
    import os
    # feng3, not the one-link bar: its backends take a second, time for the signal to land while
    # they render even when the other test worker loads the machine. A run that still finished
    # first (a race of the test, not of the command) is tried again.
    # SIGINT at its default in the command, as a terminal starts it: a test run started in the
    # background by a non-interactive shell (`(make test &)`) ignores SIGINT, every process below
    # it inherits that, and flexarm rightly keeps an ignored signal ignored (2026-12-24: why this
    # test failed five tries in a row).
    terminal = [FLEXARM[0], "-c", "import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
                "runpy.run_module('flexarm.cli', run_name='__main__', alter_sys=True)"]
    for _ in range(5):
        proc = subprocess.Popen([*terminal, "derive", str(FENG3), "--out", str(g)], cwd=tmp_path,
                                stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                env={**os.environ, "FLEXARM_PROGRESS": "1"})   # its lines on the pipe
        seen = []
        for line in proc.stderr:              # interrupt once the backends render
            seen.append(line)
            if "backend" in line:
                proc.send_signal(signal.SIGINT)
                break
        rest = proc.communicate(timeout=900)[1]
        stderr = "".join(seen) + rest
        if proc.returncode != 0:
            break
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert messages(stderr) == ["flexarm derive: interrupted"]
    after = tree(tmp_path)
    assert {k: v for k, v in after.items() if "__pycache__" not in k} == \
        {k: v for k, v in before.items() if "__pycache__" not in k}


# --------------------------------------------------------------------------- 13-15

def nested_sqrt(n=55):
    s = "l+1"
    for _ in range(n):
        s = f"sqrt({s})"
    return s


def test_13_timed_out_symbolic_worker_prints_nothing(tmp_path):
    arm = write(tmp_path, "a.yaml", one_link(ei=f'"1e5*{nested_sqrt()}"'))
    for timeout in ("0.05", "0.3"):
        out = cli(["zconstants", arm, "--json", "--timeout", timeout], tmp_path)
        assert out.returncode == 0, out.stderr
        assert out.stderr == ""
        link = strict_json(out.stdout)["links"][0]
        assert link["method"] == "numeric"


def test_13_derive_of_a_deeply_nested_expression(tmp_path):
    arm = write(tmp_path, "a.yaml", one_link(ei=f'"1e5*{nested_sqrt()}"'))
    out = cli(["derive", arm, "--out", tmp_path / "g"], tmp_path)
    assert out.returncode == 0, out.stderr
    clean(out)                  # no "Exception in thread flexarm-symbolic"
    assert any(re.search(r"\bt: \d+ files", m) for m in messages(out.stderr)), out.stderr


def test_14_identify_huge_field(tmp_path):
    head = "load,P_lbf,A_in,eps1_microstrain,eps2_microstrain,dLt_in,dtheta_rad\n"
    p = write(tmp_path, "l.csv", head + "\n" + f'a,1,2,3,4,5,"{"1" * 200000}"\n')
    refused(cli(["identify", p, "--json"], tmp_path), "l.csv:3:", "field")


def test_15_diagnose_row_beyond_the_model_refused_by_line(spec_copy):
    lines = (spec_copy / "r.csv").read_text().splitlines()
    header = lines[0].split(",")
    k = header.index("payload")
    row = lines[2].split(",")
    row[k] = "1e300"
    lines[2] = ",".join(row)
    (spec_copy / "r.csv").write_text("\n".join(lines) + "\n")
    refused(cli(["diagnose", "a.yaml", "r.csv", "--json"], spec_copy), "r.csv:3:", "payload")


# --------------------------------------------------------------------------- 17: lenient parsing

@pytest.mark.parametrize("text, words", [
    ('name: "x\\n"\nlinks: [{length: 20, EI: 3e4}]\n', "name:"),
    ("name: x\nlinks: [{length: 1_000, EI: 3e4}]\n", "links[0].length: '1_000'"),
    ("name: x\nlinks: [{length: 010, EI: 3e4}]\n", "links[0].length: '010'"),
    ("name: x\nlinks: [{length: 1:30, EI: 3e4}]\n", "links[0].length: '1:30'"),
    ('name: x\nlinks: [{length: "٢٠", EI: 3e4}]\n', "links[0].length: expected a number"),
    ("name: x\n? [a]\n: 1\nlinks: [{length: 20, EI: 3e4}]\n", "mapping key must be a name"),
    ("name: x\nlinks:\n  - {length: 20, length: 30, EI: 3e4}\n", "links[0].length: given twice"),
])
def test_17_arm_file_strict(tmp_path, text, words):
    arm = write(tmp_path, "a.yaml", text)
    msg = refused(cli(["zconstants", arm], tmp_path), words)
    assert "object at 0x" not in msg


def _recording_with(spec_copy, header_from=None, header_to=None, cell=None):
    lines = (spec_copy / "r.csv").read_text().splitlines()
    if header_from:
        lines[0] = lines[0].replace(header_from, header_to)
    if cell:
        k = lines[0].split(",").index(cell[0])
        row = lines[2].split(",")
        row[k] = cell[1]
        lines[2] = ",".join(row)
    (spec_copy / "r.csv").write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("change, words", [
    (dict(header_from=",phi", header_to=",q01"), "column q01"),
    (dict(header_from=",phi", header_to=",eps01_1"), "column eps01_1"),
    (dict(header_from=",phi", header_to=",q\uff11"), "column q\uff11"),
    (dict(cell=("x", "3_8.6")), "r.csv:3: column x: not a number"),
    (dict(cell=("x", "\u0663\u0668")), "r.csv:3: column x: not a number"),
])
def test_17_recording_strict(spec_copy, change, words):
    _recording_with(spec_copy, **change)
    refused(cli(["diagnose", "a.yaml", "r.csv", "--json"], spec_copy), words)


def test_17_identify_counts_file_lines(tmp_path):
    head = "load,P_lbf,A_in,eps1_microstrain,eps2_microstrain,dLt_in,dtheta_rad\n"
    p = write(tmp_path, "l.csv", head + '\n"first\nload",1,2,3,4,5,6\n\nb,1,2,3,4,5,1_0\n')
    # the header is line 1, a blank line 2, the quoted load lines 3-4, a blank line 5
    refused(cli(["identify", p], tmp_path), "l.csv:6: dtheta_rad:", "'1_0'")


def test_17_empty_phi_field_gives_no_warning(spec_copy):
    _recording_with(spec_copy, cell=("phi", ""))
    out = cli(["diagnose", "a.yaml", "r.csv", "--json"], spec_copy)
    clean(out)
    assert out.returncode == 0 and out.stderr == "", out.stderr
    strict_json(out.stdout)


def test_17_quadrature_warnings_become_notes(tmp_path):
    # oscillating EI, SymPy given no time: quad's own warning must not reach stderr
    arm = write(tmp_path, "a.yaml", one_link(ei='"1e5*(1.5 + sin(400*l))"'))
    out = cli(["zconstants", arm, "--json", "--timeout", "0.05"], tmp_path)
    clean(out)
    assert out.returncode == 0 and out.stderr == "", out.stderr
    assert strict_json(out.stdout)["links"][0]["method"] == "numeric"


# --------------------------------------------------------------------------- also seen: the C controller


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")
def test_also_c_controller_refuses_nan_configuration(tmp_path):
    out = run_c_controller(tmp_path, """
#include <math.h>
#include <stdio.h>
#include "controller.h"
#include "feng3.h"
int main(void) {
    feng3_params p = FENG3_PARAMS_DEFAULTS;
    double Z[18], g[2] = {0, -1}, t[3] = {20, 20, 0}, q[3], qc[3], e[6] = {0}, D[3], T[3];
    double huge[6] = {1e300, 1e300, 1e300, 1e300, 1e300, 1e300};
    fa_controller c;
    int i, k, st[7];
    for (i = 0; i < 3; ++i) for (k = 0; k < 6; ++k) Z[6 * i + k] = p.Z[i][k];
    Z[4] = NAN;
    st[0] = fa_control_init(&c, 3, Z, g, feng3_fk, feng3_ik, -1, 55.0, 5.5e-5, 50);  /* NaN Z */
    Z[4] = p.Z[0][4];
    g[1] = INFINITY;
    st[1] = fa_control_init(&c, 3, Z, g, feng3_fk, feng3_ik, -1, 55.0, 5.5e-5, 50);  /* inf gravity */
    g[1] = -1;
    st[2] = fa_control_init(&c, 3, Z, g, feng3_fk, feng3_ik, -1, 55.0, 5.5e-5, 50);
    fa_control_reset(&c, t);
    c.branch = 0;                                            /* edited between steps */
    st[3] = fa_rigid_command(&c, q);
    c.branch = -1;
    st[4] = fa_rigid_command(&c, q);
    for (k = 0; k < 6; ++k) e[k] = 1e300;
    for (k = 0; k < 6; ++k) c.Z[0][k] = huge[k];
    st[5] = fa_deflections(&c, q, e, D, T);                  /* overflow: inf */
    c.error = 1.0;                                           /* a value from an earlier step */
    st[6] = fa_control_step(&c, q, e, qc);
    printf("%d %d %d %d %d %d %d %d\\n", st[0], st[1], st[2], st[3], st[4], st[5], st[6], isnan(c.error) != 0);
    return 0;
}
""").stdout.split()
    # BAD_ARGUMENT 5 for NaN Z, inf gravity and a bad branch; NONFINITE 3 for the overflowed
    # deflections, in fa_deflections and in the step, whose error is then NaN, not the stale 1.0
    assert out == ["5", "5", "0", "5", "0", "3", "3", "1"], out


def test_also_repeated_rows_are_reported(spec_copy):
    lines = (spec_copy / "r.csv").read_text().splitlines()
    header, rows = lines[0], lines[1:]
    k = header.split(",").index("sample")
    out_rows = []
    for rep in range(3):                       # the recording three times, samples renumbered
        for i, r in enumerate(rows):
            f = r.split(",")
            f[k] = str(rep * len(rows) + i + 1)
            out_rows.append(",".join(f))
    (spec_copy / "r.csv").write_text("\n".join([header, *out_rows]) + "\n")
    out = cli(["diagnose", "a.yaml", "r.csv", "--json"], spec_copy)
    clean(out)
    assert out.returncode == 0, out.stderr
    notes = strict_json(out.stdout)["notes"]
    assert any(f"{2 * len(rows)} row(s) repeat an earlier row" in n for n in notes), notes
