"""The embedded builds (embedded/build.py) and the bench harness.

Cross-toolchain tests skip, saying which package is missing, where the toolchain is absent;
.ci/run installs them, so in CI they run. No timing is asserted anywhere.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexarm import conventions
from flexarm import tolerances as tol
from embedded import build as E

REPO = Path(__file__).resolve().parents[1]
ARMS = E.find_arms()
THESIS = [a for a in ARMS if a.name in ("feng3", "feng2")]


def needs(*tools):
    missing = [t for t in tools if shutil.which(t) is None]
    return pytest.mark.skipif(bool(missing), reason=(
        f"{', '.join(missing)} not installed (Debian: apt-get install --no-install-recommends "
        + " ".join(E.INSTALL_HINT.get(t, t) for t in missing) + "); .ci/run installs it"))


def test_thesis_arms_have_generated_c():
    assert {a.name for a in THESIS} == {"feng3", "feng2"}
    assert {a.name: a.n for a in THESIS} == {"feng3": 3, "feng2": 2}


@needs("gcc", "arm-linux-gnueabihf-gcc", "qemu-arm")
@pytest.mark.parametrize("arm", THESIS, ids=lambda a: a.name)
def test_arm_linux_under_qemu_equals_host(arm, tmp_path):
    lines, hostile = E.vector_lines(arm, count=40), E.hostile_lines(arm)
    report = E.armlinux_step(arm, tmp_path, lines, hostile)     # raises on any difference
    v = report["vectors"]
    assert v["max_abs_diff_double"] <= tol.EMBEDDED_DOUBLE_ABS
    assert v["max_rel_diff_float"] <= tol.EMBEDDED_FLOAT_REL
    # Every interior case was solved, so the comparison covered all of them, not just statuses.
    so = {"ctlso:1": 40, "ctlsof:1": 40} if E.so_step(arm) else {}     # the second-order step
    assert v["statuses"] == {"ctl:1": 40, "ctlf:1": 40, "fk:0": 40, "fkf:0": 40, "ik:0": 80, "ikf:0": 80, **so}


@needs("gcc", "arm-none-eabi-gcc", "qemu-system-arm")
@pytest.mark.parametrize("arm", THESIS, ids=lambda a: a.name)
def test_bare_metal_cortex_m4f_equals_host(arm, tmp_path):
    """The same driver bare-metal on an emulated Cortex-M4F (newlib's libm, not glibc's): float
    within the float tolerance, statuses equal, hostile inputs included."""
    lines, hostile = E.vector_lines(arm, count=40), E.hostile_lines(arm)
    report = E.m4f_qemu_step(arm, tmp_path, lines, hostile)    # raises on any difference
    v = report["vectors"]
    assert v["max_abs_diff_double"] <= tol.EMBEDDED_DOUBLE_ABS
    assert 0 < v["max_rel_diff_float"] <= tol.EMBEDDED_FLOAT_REL   # another libm: not bit-equal
    # the second-order controller's step (docs/adr/0012) where the arm has its link statics
    so = {"ctlso:1": 40, "ctlsof:1": 40} if E.so_step(arm) else {}
    assert v["statuses"] == {"ctl:1": 40, "ctlf:1": 40, "fk:0": 40, "fkf:0": 40, "ik:0": 80, "ikf:0": 80, **so}


def test_hex_floats_of_the_driver_are_exact(tmp_path):
    """replay.c prints hex floats by hand (newlib has no %a): every kind of double comes back."""
    import shutil as sh
    if sh.which("gcc") is None:
        pytest.skip("gcc not installed")
    src = tmp_path / "hex.c"
    text = (REPO / "embedded" / "replay.c").read_text()
    body = text[text.index("static void print_hex"):text.index("static int print_result")]
    src.write_text("#include <math.h>\n#include <stdio.h>\n#include <stdlib.h>\n" + body + """
int main(int argc, char **argv)
{
    int i;
    for (i = 1; i < argc; ++i) {
        print_hex(strtod(argv[i], 0));
    }
    printf("\\n");
    return 0;
}
""")
    exe = tmp_path / "hex"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", str(src), "-o", str(exe), "-lm"],
                   check=True)
    values = [0.0, -0.0, 1.0, -1.5, math.pi, 1e-310, -5e-324, 2.2250738585072014e-308,
              1.7976931348623157e308, 0.1, float("inf"), float("-inf")]
    out = subprocess.run([str(exe), *[v.hex() for v in values]], capture_output=True, text=True,
                         check=True).stdout.split()
    back = [float.fromhex(t) for t in out]
    assert [v.hex() for v in back] == [v.hex() for v in values]
    assert [math.copysign(1, v) for v in back] == [math.copysign(1, v) for v in values]


@needs("gcc")
@pytest.mark.parametrize("arm", THESIS, ids=lambda a: a.name)
def test_replay_driver_feeds_the_c_the_right_inputs(arm, tmp_path):
    """The host replay's FK and IK results against the conventions' numpy FK (independent of the
    generated code): a swapped argument in the driver would show here, not only as a cross-machine
    difference."""
    exe = E.build("gcc", arm, E.FUZZ / "replay.c", tmp_path / "replay", ("-O2", *E.STRICT))
    c = E.sample_cases(arm, 30, seed=11)
    lines = E.vector_lines(arm, count=30, seed=11)
    res = E.parse_results(E.run([exe], stdin="\n".join(lines) + "\n").stdout)
    fk = np.array([v for op, st, v in res if op == "fk"])
    ik = [(v, st) for op, st, v in res if op == "ik"]
    x, y, phi = conventions.forward(c["q"], c["D"], c["T"], arm.lengths())
    np.testing.assert_allclose(fk, np.stack([x, y, phi], axis=-1), atol=1e-12, rtol=0)
    for i, (q, st) in enumerate(ik):
        assert st == 0
        k = i // 2
        gx, gy, gphi = conventions.forward(np.array(q), c["D"][k], c["T"][k], arm.lengths())
        np.testing.assert_allclose([gx, gy], [x[k], y[k]], atol=1e-9)
        if arm.n >= 3:               # IK angles come back wrapped: compare phi modulo 2 pi
            assert abs(math.remainder(gphi - phi[k], 2 * math.pi)) < 1e-9


@needs("arm-none-eabi-gcc")
@pytest.mark.parametrize("arm", THESIS, ids=lambda a: a.name)
def test_cortex_m4f_build_is_strict_and_float_only(arm, tmp_path):
    m4f = E.m4f_step(arm, tmp_path)          # -Werror -Wdouble-promotion; raises on double in float code
    sizes = m4f["function_bytes"]
    for fn in (f"{arm.name}_fk_f", f"{arm.name}_ik_f", "fa_control_step_f", "fa_deflections_f",
               "fa_so_control_step_f", "fa_so_link_statics_f"):
        assert sizes[fn]["-O2"] > 0 and sizes[fn]["-Os"] > 0, fn
    assert m4f["image"]["text"] > sum(sizes[f"{arm.name}_{f}_f"]["-O2"] for f in ("fk", "ik"))
    assert m4f["image_soft_double"] == []     # float constants: no double helper even at init


@needs("gcc")
@pytest.mark.parametrize("arm", THESIS, ids=lambda a: a.name)
def test_float_constants_are_the_nearest_floats_of_the_double_ones(arm, tmp_path):
    """<arm>_PARAMS_F_DEFAULTS holds, field by field, what the compiler makes of (float) of the
    double defaults: the float controller gets the same constants without converting them."""
    fields = ["length", "Z", "compliance", "sensitivity", "gauge_at", "gauge_offset", "weight",
              "tip_weight", "gravity"]
    up = arm.name.upper()
    checks = "\n".join(
        f"    for (i = 0; i < (int)(sizeof d.{f} / sizeof(double)); ++i) "
        f"bad += ((const float *)&f.{f})[i] != (float)((const double *)&d.{f})[i];" for f in fields)
    src = tmp_path / "consts.c"
    src.write_text(f"""#include <stdio.h>
#include "{arm.name}_constants.h"
int main(void)
{{
    const {arm.name}_params d = {up}_PARAMS_DEFAULTS;
    const {arm.name}_params_f f = {up}_PARAMS_F_DEFAULTS;
    int i, bad = 0;
{checks}
    bad += f.payload != (float)d.payload;
    printf("%d\\n", bad);
    return 0;
}}
""")
    exe = tmp_path / "consts"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", f"-I{arm.directory}", str(src),
                    "-o", str(exe)], check=True)
    assert subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.strip() == "0"


@needs("arm-none-eabi-gcc")
def test_double_promotion_in_float_code_is_caught(tmp_path):
    """The per-function check finds a double call in float code (a sinf written as sin)."""
    arm = THESIS[0]
    d = tmp_path / arm.name
    shutil.copytree(arm.directory, d)
    src = d / f"{arm.name}.c"
    text = src.read_text()
    body = text[text.index(f"int {arm.name}_fk_f("):]
    broken = body.replace("sinf(", "(float)sin((double)", 1)
    assert broken != body
    src.write_text(text[:text.index(f"int {arm.name}_fk_f(")] + broken)
    with pytest.raises(E.StepFailed, match=rf"{arm.name}_fk_f: .*\bsin\b"):
        E.m4f_step(E.ArmC(arm.name, d, arm.n, arm.functions), tmp_path)


@needs("gcc")
@pytest.mark.parametrize("arm", THESIS, ids=lambda a: a.name)
def test_sanitized_replay_of_hostile_inputs_is_clean(arm, tmp_path):
    E.sanitizer_step(arm, tmp_path, E.vector_lines(arm, count=10), E.hostile_lines(arm))


def test_hostile_inputs_cover_the_listed_kinds():
    lines = E.hostile_lines(THESIS[0])
    text = " ".join(lines)
    for kind in ("nan", "inf", "0x1.fffffffffffffp+1023", "0x0.0000000000001p-1022", "0x1.7e43c8800759cp+996"):
        assert kind in text, kind
    assert {ln.split()[0] for ln in lines} == {"fk", "fkf", "ik", "ikf", "ctl", "ctlf"}


def test_compare_flags_value_and_status_differences():
    ref = [("fk", 0, [1.0, 2.0, 3.0]), ("ikf", 0, [0.5, 0.25, 1.0]), ("ctl", 2, [math.nan])]
    assert E.compare(ref, ref, scaled=False) == []
    off = [("fk", 0, [1.0, 2.0 + 2 * tol.EMBEDDED_DOUBLE_ABS, 3.0])] + ref[1:]
    assert "output 1" in E.compare(ref, off, scaled=False)[0]
    offf = ref[:1] + [("ikf", 0, [0.5, 0.25 + 2 * tol.EMBEDDED_FLOAT_REL, 1.0])] + ref[2:]
    assert len(E.compare(ref, offf, scaled=False)) == 1
    status = ref[:2] + [("ctl", 3, [math.nan])]
    assert "status" in E.compare(ref, status, scaled=False)[0]


def test_missing_toolchain_is_reported_and_required_in_ci(tmp_path):
    env = {**os.environ, "PATH": str(tmp_path)}            # no compilers at all
    cmd = [sys.executable, str(REPO / "embedded" / "build.py"), "--out", str(tmp_path / "b"), "--arms", "feng2"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert "SKIPPED cortex-m4f for feng2: arm-none-eabi-gcc not found" in proc.stdout
    assert "apt-get install --no-install-recommends gcc-arm-none-eabi" in proc.stdout
    proc = subprocess.run(cmd + ["--require-toolchains"], capture_output=True, text=True, env=env, cwd=REPO)
    assert proc.returncode == 1
    assert "--require-toolchains" in proc.stderr


# ---------------------------------------------------------------------------------- bench harness

sys.path.insert(0, str(REPO / "bench"))


@needs("gcc")
def test_floor_counts_the_calls_the_compiler_emits(tmp_path):
    """bench/mathcalls.py reads the calls from the IR; the object code GCC makes of the C printed
    from it is the independent count (sin+cos of one argument become one sincos call)."""
    from mathcalls import arm_ir, math_calls
    arm = next(a for a in THESIS if a.name == "feng3")
    fns = arm_ir(arm.name, arm.lengths())
    obj = tmp_path / "k.o"
    E.run(["gcc", "-O2", "-std=c99", "-c", arm.source, "-o", obj])
    dump = E.run(["objdump", "-dr", "--no-show-raw-insn", obj]).stdout
    for fn in ("fk", "ik"):
        name = f"{arm.name}_{fn}"
        section = dump[dump.index(f"<{name}>:"):]
        section = section[:section.index("\n\n")]
        relocs = re.findall(r"R_X86_64_PLT32\s+(\w+)-0x4", section)
        calls = math_calls(fns[fn], name).counts
        for kind in ("sincos", "atan2", "sqrt"):
            assert calls.get(kind, 0) == relocs.count(kind), (name, kind, calls, relocs)


def test_floor_chain_follows_the_data_flow():
    import sympy as sp
    from mathcalls import Calls, floor_c, math_calls
    from flexarm.derive import ir
    p0, p1, p2 = pose = sp.symbols("p0 p1 p2", real=True)
    t = sp.symbols("t0:6", real=True)
    body = (ir.Assign(t[0], p0), ir.Assign(t[1], sp.sin(t[0])), ir.Assign(t[2], sp.cos(t[0])),
            ir.Assign(t[3], sp.sqrt(t[1] ** 2 + 2)), ir.Assign(t[4], sp.atan2(t[3], t[2])),
            ir.Assign(t[5], sp.atan2(p1, p2)))
    fn = ir.Function("f_ik", (("pose", pose),), (("q", (t[4] + t[5],)),), body)
    c = math_calls(fn)
    assert [n.fn for n in c.nodes] == ["sincos", "sqrt", "atan2", "atan2"]
    assert [sorted(n.deps) for n in c.nodes] == [[], [0], [0, 1], []]
    assert isinstance(c, Calls) and c.edges == 3 and c.function == "f_ik"
    chained, free = floor_c(c, "fl", True), floor_c(c, "fl", False)
    assert "atan2(a[2] + r0 + r1, a[3])" in chained and "atan2(a[2], a[3])" in free
    # a lone sin stays a sin; x**-1/2 is a sqrt call, x**2 and 1/x are none
    lone = ir.Function("g", (("pose", pose),), (("q", (t[1] + t[2],)),),
                       (ir.Assign(t[1], sp.sin(p0)), ir.Assign(t[2], 1 / sp.sqrt(p1) + p2 ** 2 + 1 / p2)))
    assert [n.fn for n in math_calls(lone).nodes] == ["sin", "sqrt"]


@needs("gcc")
def test_floor_arguments_are_the_generated_codes_own(tmp_path):
    """The recording copy of feng3's C sees the calls the real one makes: per case sin and cos of
    one angle, a sqrt, two atan2s; the last atan2 of the recorded arguments is the IK's q1, bit
    for bit; the floor's rows give those arguments back through its chain of adds."""
    import run as bench
    arm = next(a for a in THESIS if a.name == "feng3")
    dll, calls = bench.build_library(arm, tmp_path)
    c = bench.cases(arm, 16)
    rows = bench.recorded_arguments(dll, "ik", calls["ik"], c)
    assert rows is not None and rows.shape == (16, 6)
    import importlib
    mod = importlib.import_module("flexarm.generated.feng3.kinematics")
    q = mod.ik_batch(*c["pose"].T, c["D"], c["T"], c["branch"])[0]
    r0 = np.sin(rows[:, 0])                            # the sincos node: the tool angle + T3
    # each reduced to (-pi, pi] first (the IK's input reduction), so the sum is phi + T3 up to
    # whole turns
    turns = np.round((rows[:, 0] - (c["pose"][:, 2] + c["T"][:, 2])) / (2 * np.pi))
    np.testing.assert_allclose(rows[:, 0] - 2 * np.pi * turns, c["pose"][:, 2] + c["T"][:, 2],
                               rtol=0, atol=1e-15)
    r1 = np.sqrt(np.abs(rows[:, 1] + r0))
    q1 = np.arctan2(rows[:, 4] + r0 + r1, rows[:, 5])  # the last atan2, as floor_c chains it
    np.testing.assert_allclose(q1, q[:, 0], rtol=0, atol=1e-12)
    fk = bench.recorded_arguments(dll, "fk", calls["fk"], c)
    assert fk is not None and fk.shape == (16, 3)
    np.testing.assert_allclose(fk[:, 0], c["q"][:, 0], rtol=0, atol=0)


@needs("gcc")
def test_bench_harness_runs_on_tiny_counts(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, str(REPO / "bench" / "run.py"), "--quick", "--no-derive",
                           "--no-diagnose", "--arms", "feng3", "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(out.read_text())["arms"]["feng3"]
    for fn in ("fk", "ik"):
        for k in ("generated_c", "casadi_c", "floor", "floor_inline", "floor_independent"):
            assert r["c"][fn][k] > 0
        assert r["c"]["floor_arguments"][fn].startswith("the generated code's own")
        assert r["numpy"][fn] > 0
    assert r["c"]["controller_step"] > 0
    assert json.loads(out.read_text())["plant_statics"]["ratio"] > 0
    assert r["controller_check"]["statuses"] == "all MOVE (IK solved)"
    assert r["ik_agreement"] < 1e-12          # generated and CasADi's C solve the same IK
    assert "gen/CasADi" in proc.stdout


def test_redundant_ik_is_compared_by_the_pose_it_reaches():
    """A 4-link IK may give another exact answer on another libm: accepted; a wrong one is not."""
    from flexarm.generated.chain4 import kinematics as k
    arm = next(a for a in E.find_arms() if a.name == "chain4")
    q = np.array([0.3, -0.4, 0.5, -0.2])
    D, T = np.full(4, 0.02), np.full(4, 0.001)
    pose = np.array(k.fk(q, D, T), dtype=float)
    other = np.array(k.ik(*pose, D=D, T=T, seed=np.array([1.0, 1.0, -1.0, 0.5])), dtype=float)
    assert np.max(np.abs(other - q)) > 1e-3                 # really another solution
    line = "ik " + E._fmt([*pose, *D, *T, 0])
    ref, same, wrong = [("ik", 0, list(q))], [("ik", 0, list(other))], [("ik", 0, list(q + 1e-6))]
    assert E.compare(ref, same, False, arm, [line]) == []
    assert E.compare(ref, wrong, False, arm, [line])
    assert E.compare(ref, same, False)                      # value by value they differ


@needs("arm-none-eabi-gcc", "qemu-system-arm")
def test_m4f_cost_counts_both_controller_steps(tmp_path):
    """`make embedded`'s instruction count of one float controller step on the Cortex-M4F: the
    second-order step (docs/adr/0012) costs more than the linear one, and an arm without the
    link statics (feng2: identified Z only) says so."""
    arms = {a.name: a for a in ARMS}
    cost = E.m4f_cost_step(arms["feng3"], tmp_path)
    ins = cost["instructions"]
    assert 500 < ins["linear"] < ins["second_order"] and cost["so_nodes"] == 10
    assert cost["text_bytes"]["second_order"] > cost["text_bytes"]["linear"]
    assert E.m4f_cost_step(arms["feng2"], tmp_path) == {"skipped": "no second-order link statics"}
