"""The generated CMakeLists.txt of every committed arm: configure, build, and a firmware-style
project (tests/cmake_consumer) that links flexarm_<arm> and flexarm_controller and runs the IK
and the control loop, checked against a textbook IK and against the Python controller."""
from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from flexarm import conventions as cv
from flexarm.derive.armfile import load_arm
from flexarm.status import Status
from flexarm.sim.experiment import Setup
from tests.support import DERIVED, REPO, rigid_ik

CMAKE = shutil.which("cmake")
CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CMAKE is None or CC is None,
                                reason="cmake or a C compiler missing (apt-get install cmake gcc)")
CONSUMER = REPO / "tests" / "cmake_consumer"
SAME = 1e-9          # C double against the Python controller, on the same measurements
FLOAT = 2e-4         # C float: rad, against the same (single precision through the IK)


def _cmake(src, build, *defs):
    subprocess.run([CMAKE, "-S", str(src), "-B", str(build), "-DFLEXARM_WERROR=ON", *defs],
                   check=True, capture_output=True, text=True)
    res = subprocess.run([CMAKE, "--build", str(build)], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def _libm_symbols() -> set[str]:
    path = subprocess.run([CC, "-print-file-name=libm.so.6"], capture_output=True, text=True).stdout.strip()
    out = subprocess.run(["nm", "-D", "--defined-only", path], capture_output=True, text=True).stdout
    return {line.split()[-1].split("@")[0] for line in out.splitlines() if line.strip()}


@pytest.mark.parametrize("name", DERIVED)
def test_generated_cmake_project_builds_with_libm_only(name, tmp_path):
    build = tmp_path / "build"
    _cmake(REPO / "generated" / name, build)
    lib, ctl = build / f"libflexarm_{name}.a", build / "libflexarm_controller.a"
    assert lib.exists() and ctl.exists()
    if shutil.which("nm") is None:
        return
    defined = subprocess.run(["nm", "--defined-only", str(lib)], capture_output=True, text=True).stdout
    for fn in ("fk", "ik", "fk_f", "ik_f"):                 # both precisions in the one target
        assert f" T {name}_{fn}\n" in defined, fn
    undefined = set(subprocess.run(["nm", "-u", str(lib), str(ctl)], capture_output=True,
                                   text=True).stdout.split()) - {"U"}
    undefined = {s for s in undefined if not s.endswith(":") and not s.endswith(".o")}
    # what one object of the controller library takes from another (second_order.o calls
    # controller.o's step) is no outside dependency
    own = subprocess.run(["nm", "--defined-only", str(ctl)], capture_output=True, text=True).stdout
    undefined -= {ln.split()[-1] for ln in own.splitlines() if len(ln.split()) == 3}
    libm = _libm_symbols()
    if libm:
        assert undefined <= libm, sorted(undefined - libm)


@pytest.fixture(scope="module")
def consumer(tmp_path_factory):
    build = tmp_path_factory.mktemp("consumer")
    _cmake(CONSUMER, build, "-DARM=feng3", f"-DARM_DIR={REPO / 'generated' / 'feng3'}")
    return build / "consumer"


def _run(exe, precision, lines):
    res = subprocess.run([str(exe), precision], input="\n".join(lines) + "\n",
                         capture_output=True, text=True, check=True)
    return [line.split() for line in res.stdout.splitlines()]


def _fmt(values):
    return " ".join(repr(float(v)) for v in np.ravel(values))


@pytest.mark.parametrize("precision, atol", [("double", 1e-12), ("float", FLOAT)])
def test_consumer_ik_against_the_textbook_ik(consumer, precision, atol):
    lengths = load_arm(REPO / "arms" / "feng3.yaml").lengths
    rng = np.random.default_rng(17)
    qs = rng.uniform(-2.5, 2.5, (20, 3))
    qs[:, 1] = np.sign(qs[:, 1]) * np.maximum(np.abs(qs[:, 1]), 0.2)    # away from the straight elbow
    zero = np.zeros(3)
    poses = [np.array(cv.forward(q, zero, zero, lengths)) for q in qs]
    lines = [f"ik {_fmt(p)} {b}" for p in poses for b in (1, -1)] + ["ik 100 0 0 1", "ik nan 0 0 1"]
    out = _run(consumer, precision, lines)
    for k, p in enumerate(poses):
        for j, b in enumerate((1, -1)):
            row = out[2 * k + j]
            assert row[:2] == ["ik", "0"], row
            np.testing.assert_allclose([float(v) for v in row[2:]], rigid_ik(p, lengths, b),
                                       rtol=0, atol=atol)
    assert int(out[-2][1]) == Status.UNREACHABLE and int(out[-1][1]) == Status.NONFINITE


@pytest.mark.parametrize("precision, atol", [("double", SAME), ("float", FLOAT)])
@pytest.mark.parametrize("target", [(40.0, 20.0, 0.0), (30.0, 15.0, 0.2), (25.0, -10.0, -0.5)])
def test_consumer_control_loop_matches_python(consumer, precision, atol, target):
    """The Python controller runs the loop on the plant; the C one, fed the same measurements,
    gives the same status, iteration count and commands."""
    setup = Setup.of(load_arm(REPO / "arms" / "feng3.yaml"), branch=-1)
    py = setup.controller()
    res = py.run(target, setup.sense(10.0), py.rigid_command(target))
    assert res.status == Status.CONVERGED and res.iterations >= 1
    lines = [f"init {setup.branch} {py.tolerance!r} {py.max_iterations}", f"target {_fmt(target)}"]
    q = py.rigid_command(target)
    for s in res.history:
        q_meas, strains = setup.sense(10.0)(q)
        lines.append(f"step {_fmt(q_meas)} {_fmt(strains)}")
        q = s.q_cmd
    out = _run(consumer, precision, lines)
    assert out[0] == ["init", "0"]
    for s, row in zip(res.history, out[1:], strict=True):
        assert row[0] == "step" and int(row[1]) == int(s.status), (row, s.status)
        np.testing.assert_allclose([float(v) for v in row[3:]], s.q_cmd, rtol=0, atol=atol)
    assert int(out[-1][2]) == res.iterations
