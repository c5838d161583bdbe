"""C double against the generated Python bit for bit, also on a machine where numpy's own SIMD
arctan2 is one ulp from the C library's (AVX-512: tests/support.py `NUMPY_ROUNDS_AS_LIBM`).

There the comparisons of IK with effects (Newton steps) run at 1e-12 in the suite's own process;
this test runs them again in a process whose numpy leaves its AVX-512 code aside
(NPY_DISABLE_CPU_FEATURES=X86_V4), where numpy's arctan2 is glibc's, and so the check that the
generated Python and C make the same operations in the same order stays bit for bit."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest

from tests.support import NUMPY_ROUNDS_AS_LIBM, REPO

BIT_FOR_BIT = ["tests/test_effects_codegen.py::test_c_double_matches_python_and_float_close",
               "tests/test_effects_redundant.py::test_c_double_matches_python_and_float_close",
               "tests/test_effects_redundant.py::test_controller_with_effects_reaches_the_target_on_the_plant",
               "tests/test_open_variables.py::test_casadi_and_c_agree"]


@pytest.mark.skipif(NUMPY_ROUNDS_AS_LIBM, reason="numpy rounds as the C library here: the suite's own run is bit for bit")
@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed (the comparisons need it)")
def test_ik_with_effects_bit_for_bit_with_numpys_simd_left_aside():
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES="X86_V4")
    probe = subprocess.run([sys.executable, "-c", "from tests.support import NUMPY_ROUNDS_AS_LIBM as r; print(r)"],
                           cwd=REPO, env=env, capture_output=True, text=True)
    assert probe.stdout.strip() == "True", probe.stderr     # else the run below would not be bit for bit
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:xdist", "-p", "no:cacheprovider",
                          *BIT_FOR_BIT], cwd=REPO, env=env, capture_output=True, text=True)
    assert res.returncode == 0 and f"{len(BIT_FOR_BIT)} passed" in res.stdout, res.stdout[-3000:] + res.stderr[-2000:]
