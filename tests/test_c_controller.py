"""The C controller (runtime/c) against the Python one, driven with the same plant strains."""
import math
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

from flexarm import tolerances as tol
from flexarm.derive.armfile import load_arm, loads_arm
from flexarm.runtime.cbinding import C_DIR, GENERATED, CController, build
from flexarm.runtime.controller import Status
from flexarm.sim.experiment import Setup

ROOT = pathlib.Path(__file__).resolve().parents[1]
CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")
SAME = 1e-9
TARGETS = [(20, 20, 0), (40, 20, 0), (40, 10, 0), (20, 10, 0), (30, 15, 0.2), (25, -10, -0.5)]


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return build("feng3", tmp_path_factory.mktemp("ctl"))


@pytest.fixture(scope="module")
def setup():
    return Setup.of(load_arm(ROOT / "arms/feng3.yaml"), branch=-1)


def _c(lib, setup, **kw):
    kw = {"reach": setup.params.reach, "tolerance": setup.params.tolerance, **kw}
    return CController(lib, "feng3", 3, setup.Z, setup.arm.gravity, setup.branch, **kw)


@pytest.mark.parametrize("payload", [10.0, 20.0])
@pytest.mark.parametrize("target", TARGETS)
def test_same_commands_and_iterations(lib, setup, target, payload):
    py, c = setup.controller(), _c(lib, setup)
    q0 = py.rigid_command(target)
    qc = c.rigid_command(target)
    np.testing.assert_allclose(qc, q0, rtol=0, atol=SAME)
    sense = setup.sense(payload)
    a, b = py.run(target, sense, q0), c.run(target, sense, q0)
    assert a.status == b.status == Status.CONVERGED
    assert a.iterations == b.iterations and a.iterations >= 1
    assert len(a.history) == len(b.history)
    for sa, sb in zip(a.history, b.history):
        np.testing.assert_allclose(sb.q_cmd, sa.q_cmd, rtol=0, atol=SAME)
        assert sb.error == pytest.approx(sa.error, rel=1e-9, abs=1e-12)
        np.testing.assert_allclose(sb.D, sa.D, rtol=0, atol=SAME)


def test_path_mode_same_in_c(lib, setup):
    from flexarm.sim.experiment import path
    a = path(setup, (20, 10, 0), (40, 20, 0), 20.0, 20, 10.0)
    b = path(setup, (20, 10, 0), (40, 20, 0), 20.0, 20, 10.0, controller=_c(lib, setup))
    np.testing.assert_array_equal(a.iterations, b.iterations)
    np.testing.assert_allclose(b.compensated, a.compensated, rtol=0, atol=SAME)
    assert all(s == Status.CONVERGED for s in b.status)


def test_statuses_match(lib, setup):
    # target leaving the workspace as the deflection grows
    t = (5.0, -49.9999, 0.0)
    py, c = setup.controller(), _c(lib, setup)
    q0 = py.rigid_command(t)
    a, b = py.run(t, setup.sense(20.0), q0), c.run(t, setup.sense(20.0), q0)
    assert a.status == b.status == Status.UNREACHABLE
    # NaN strains
    c.reset((30, 10, 0))
    q = py.rigid_command((30, 10, 0))
    s = setup.plant.solve(q, 10).strains.copy()
    s[2, 1] = np.nan
    assert c.step(q, s).status == Status.NONFINITE
    # unreachable from the start
    from flexarm.runtime.kinematics import Unreachable
    with pytest.raises(Unreachable):
        c.rigid_command((60, 10, 0))


def test_non_convergence_is_bounded(lib):
    text = (ROOT / "arms/feng3.yaml").read_text().replace("10e6*pi", "0.1e6*pi")
    soft = Setup.of(loads_arm(text), branch=-1)
    py = soft.controller()
    c = _c(lib, soft)
    q0 = py.rigid_command((30, 10, 0))
    a, b = py.run((30, 10, 0), soft.sense(10.0), q0), c.run((30, 10, 0), soft.sense(10.0), q0)
    assert a.status == b.status == Status.NO_CONVERGENCE
    assert a.iterations == b.iterations == tol.MAX_CONTROL_ITERATIONS


def test_z_changed_at_run_time(lib, setup):
    c = _c(lib, setup)
    c.ctl.Z[1][0] = 0.0                       # a bad calibration, edited in the caller's struct
    c.reset((30, 10, 0))
    q = setup.controller().rigid_command((30, 10, 0))
    s = setup.plant.solve(q, 10).strains
    step = c.step(q, s)
    from flexarm.runtime.controller import deflections
    Z = setup.Z.copy()
    Z[1, 0] = 0.0
    D, _ = deflections(Z, s, q, setup.arm.gravity)
    np.testing.assert_allclose(step.D, D, atol=1e-15)


@pytest.mark.parametrize("flags", [[], ["-DFA_FLOAT"]])
def test_strict_c99_build(tmp_path, flags):
    """-Wall -Wextra -Werror -pedantic, double and float, with a caller that reads Z from the
    generated constants struct (no malloc, no globals in the controller)."""
    main = tmp_path / "main.c"
    suffix = "_f" if flags else ""
    real = "float" if flags else "double"
    main.write_text(f"""
#include <stdio.h>
#include "controller.h"
#include "feng3.h"
int main(void) {{
    feng3_params p = FENG3_PARAMS_DEFAULTS;
    {real} Z[FENG3_N_LINKS * 6], g[2] = {{({real})p.gravity[0], ({real})p.gravity[1]}};
    {real} t[3] = {{20, 20, 0}}, q[3], qc[3], e[6] = {{0}};
    fa_controller{suffix} c;
    int i, k, st;
    for (i = 0; i < FENG3_N_LINKS; ++i) for (k = 0; k < 6; ++k) Z[6 * i + k] = ({real})p.Z[i][k];
    if (fa_control_init{suffix}(&c, FENG3_N_LINKS, Z, g, feng3_fk{suffix}, feng3_ik{suffix}, -1, ({real})55, ({real})5.5e-5, 50)) return 1;
    fa_control_reset{suffix}(&c, t);
    if (fa_rigid_command{suffix}(&c, q)) return 2;
    st = fa_control_step{suffix}(&c, q, e, qc);
    printf("%d %d\\n", st, c.iterations);
    return 0;
}}
""")
    exe = tmp_path / "a.out"
    cmd = [CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", *flags, f"-I{C_DIR}",
           f"-I{GENERATED / 'feng3'}", str(main), str(C_DIR / "controller.c"), str(GENERATED / "feng3/feng3.c"),
           "-o", str(exe), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    assert out == ["1", "1"]        # zero strains still leave the Z3 c self-weight term: one command
    nm = subprocess.run(["nm", str(exe)], capture_output=True, text=True).stdout if shutil.which("nm") else ""
    assert "malloc" not in nm


ARM_CC = shutil.which("arm-none-eabi-gcc")


@pytest.mark.skipif(ARM_CC is None, reason="no arm-none-eabi-gcc")
@pytest.mark.parametrize("flags", [[], ["-DFA_FLOAT"]])
def test_compiles_for_cortex_m4f(tmp_path, flags):
    cmd = [ARM_CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-mcpu=cortex-m4", "-mthumb",
           "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", *flags, "-c", str(C_DIR / "controller.c"),
           "-o", str(tmp_path / "controller.o")]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    assert (tmp_path / "controller.o").stat().st_size > 0


@pytest.mark.parametrize("name", ["chain4", "chain6"])
def test_redundant_arm_same_commands_in_c(name, tmp_path):
    """A 4- and a 6-link arm in the loop (plant of the arm file): the C controller, whose IK is
    seeded with the measured angles, issues the same commands as the Python one and converges."""
    arm = load_arm(ROOT / f"arms/{name}.yaml")
    setup = Setup.of(arm, branch=1)
    n = len(arm.links)
    c = CController(build(name, tmp_path), name, n, setup.Z, arm.gravity, 1,
                    reach=setup.params.reach, tolerance=setup.params.tolerance)
    reach = sum(arm.lengths)
    for target in ((0.5 * reach, 0.2 * reach, 0.3), (0.3 * reach, -0.4 * reach, -1.0)):
        py = setup.controller()
        q0 = py.rigid_command(target)
        np.testing.assert_allclose(c.rigid_command(target), q0, rtol=0, atol=SAME)
        a, b = py.run(target, setup.sense(2.0), q0), c.run(target, setup.sense(2.0), q0)
        assert a.status == b.status == Status.CONVERGED and a.iterations == b.iterations >= 1
        for sa, sb in zip(a.history, b.history):
            np.testing.assert_allclose(sb.q_cmd, sa.q_cmd, rtol=0, atol=SAME)


@pytest.mark.parametrize("name", ["feng2", "feng2_sim", "feng3"])
def test_one_status_enumeration(tmp_path, name):
    """controller.h's fa_status and a generated header's statuses, compiled side by side: every
    name the kinematics declare has the value of the controller's name and of flexarm.status."""
    from flexarm.status import KINEMATICS, Status as Shared
    up = name.upper()
    prints = "\n".join(f'    printf("{k} %d %d\\n", (int){up}_{k}, (int)FA_{k});' for k in KINEMATICS)
    prints += "\n" + "\n".join(f'    printf("FA_{k} %d\\n", (int)FA_{k});' for k in Shared.__members__)
    main = tmp_path / "status.c"
    main.write_text(f'#include <stdio.h>\n#include "controller.h"\n#include "{name}.h"\n'
                    f"int main(void) {{\n{prints}\n    return 0;\n}}\n")
    exe = tmp_path / "status"
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", f"-I{C_DIR}",
                    f"-I{GENERATED / name}", str(main), "-o", str(exe)], check=True, capture_output=True, text=True)
    rows = [ln.split() for ln in subprocess.run([str(exe)], check=True, capture_output=True,
                                                text=True).stdout.splitlines()]
    for k, *vals in rows:
        shared = int(Shared[k.removeprefix("FA_")])
        assert [int(v) for v in vals] == [shared] * len(vals), (k, vals)
    assert len(rows) == len(KINEMATICS) + len(Shared.__members__)
    assert len(set(KINEMATICS)) == len({int(Shared[k]) for k in KINEMATICS})   # one name per code
