"""Fuzzing the C contract: the generated kinematics and the C controller, double and float, fed
random, NaN, Inf, huge and denormal inputs (hypothesis through ctypes; and a bounded libFuzzer
run with AddressSanitizer and UBSan where clang has it).

The contract (generated <name>.h, runtime/c/controller.h, second_order.h): a declared status always; a success
status (kinematics OK, controller CONVERGED or MOVE) only with finite outputs; a failure leaves
the kinematics' outputs untouched and gives back q_cmd = q_meas from the controller.
"""
from __future__ import annotations

import ctypes
import math
import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from embedded import build as E
from flexarm.status import KINEMATICS, Status

KINEMATICS_STATUSES = {int(Status[k]) for k in KINEMATICS}   # what a header declares

THESIS = [a for a in E.find_arms() if a.name in ("feng3", "feng2")]
SENTINEL = 12345.0
HOSTILE = [math.nan, -math.nan, math.inf, -math.inf, 1e300, -1e300, 3.4e38, 1e38, 5e-324, -1e-310,
           1e-40, 0.0, -0.0, 1.7976931348623157e308]

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

value = st.one_of(st.floats(min_value=-60.0, max_value=60.0), st.floats(), st.sampled_from(HOSTILE))
branch = st.sampled_from([1, -1, 1, -1, 0, 2, -7])


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    out = {}
    for arm in THESIS:
        lib = tmp_path_factory.mktemp(arm.name) / f"lib{arm.name}_fuzz.so"
        E.build("gcc", arm, None, lib, ("-O1", "-fPIC", *E.STRICT), ("-shared",))
        out[arm.name] = (arm, ctypes.CDLL(str(lib)))
    return out


def _arr(ctype, values):
    return (ctype * len(values))(*values)


def _call_kinematics(dll, arm, fn, precision, values, br):
    n = arm.n
    ctype = ctypes.c_double if precision == "double" else ctypes.c_float
    f = getattr(dll, f"{arm.name}_{fn}{'' if precision == 'double' else '_f'}")
    f.restype = ctypes.c_int
    if fn == "fk":
        out = _arr(ctype, [SENTINEL] * 3)
        status = f(_arr(ctype, values[:n]), _arr(ctype, values[n:2 * n]), _arr(ctype, values[2 * n:3 * n]), out)
    else:
        out = _arr(ctype, [SENTINEL] * n)
        status = f(_arr(ctype, values[:3]), _arr(ctype, values[3:3 + n]), _arr(ctype, values[3 + n:3 + 2 * n]),
                   ctypes.c_int(br), out)
    return status, list(out)


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("fn", ["fk", "ik"])
@pytest.mark.parametrize("name", [a.name for a in THESIS])
def test_kinematics_contract(libs, name, fn, precision):
    arm, dll = libs[name]

    @settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(st.lists(value, min_size=3 * arm.n, max_size=3 * arm.n), branch)
    def check(values, br):
        status, out = _call_kinematics(dll, arm, fn, precision, values, br)
        assert status in KINEMATICS_STATUSES
        if status == 0:
            assert all(math.isfinite(v) for v in out), (values, br, out)
        else:
            assert all(v == SENTINEL for v in out), (values, br, status, out)
    check()


@pytest.mark.parametrize("step", ["shim_ctl_step", "shim_so_step"])
@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("name", [a.name for a in THESIS])
def test_controller_contract(libs, name, precision, step):
    """The linear step and the second-order one (docs/adr/0012, arms with its link statics)."""
    arm, dll = libs[name]
    n = arm.n
    if step == "shim_so_step" and not E.so_step(arm):
        pytest.skip(f"{name} has no second-order link statics")
    f = getattr(dll, step + ("" if precision == "double" else "_f"))
    f.restype = ctypes.c_int
    # Strains near gauge size too, so that steps also get past the input checks to FK and IK.
    strain = st.one_of(st.floats(min_value=-E.STRAIN, max_value=E.STRAIN), value)

    @settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(st.lists(value, min_size=3 + n, max_size=3 + n), st.lists(strain, min_size=2 * n, max_size=2 * n), branch)
    def check(head, strains, br):
        values = head + strains + [float(br)]
        out = _arr(ctypes.c_double, [SENTINEL] * (3 * n + 4))
        status = f(_arr(ctypes.c_double, values), ctypes.c_int(br), out)
        assert status in range(6)
        if status <= 1:
            assert all(math.isfinite(v) for v in out), (values, status, list(out))
        else:
            with np.errstate(over="ignore"):        # huge doubles become inf in float, as in C
                q_meas = np.array(head[3:3 + n], dtype=np.float64 if precision == "double" else np.float32)
            np.testing.assert_array_equal(np.array(out[:n]), q_meas.astype(float))
    check()


@pytest.mark.skipif(shutil.which("clang") is None, reason="clang not installed (Debian: clang libclang-rt-dev)")
@pytest.mark.parametrize("arm", THESIS, ids=lambda a: a.name)
def test_bounded_libfuzzer_run_is_clean(arm, tmp_path):
    try:
        res = E.fuzz_step(arm, tmp_path, runs=30_000, seconds=15, lines=E.vector_lines(arm, count=20))
    except E.ToolMissing as e:
        pytest.skip(str(e))
    assert res["executions"] > 0


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("fn", ["fk", "ik"])
@pytest.mark.parametrize("name", [a.name for a in THESIS])
def test_every_non_finite_input_reads_nonfinite(libs, name, fn, precision):
    """NaN, inf or -inf in any one input slot gives NONFINITE (2) and leaves the outputs alone,
    on reachable cases and on zeros (sin 0 = 0: inf * 0). The C tests at the end only the inputs
    that reach no guard and no result (derive/backends/c/render.py `_reaches`); this is the
    check that the others do reach one."""
    arm, dll = libs[name]
    n = arm.n
    c = E.sample_cases(arm, 6, seed=3)
    bases = []
    for i in range(6):
        if fn == "fk":
            bases.append(list(c["q"][i]) + list(c["D"][i]) + list(c["T"][i]))
        else:
            bases.append(list(c["pose"][i]) + list(c["D"][i]) + list(c["T"][i]))
    zero_q = [0.0] * n + [0.0] * n + [0.0] * n
    if fn == "fk":
        bases.append(zero_q)
    else:
        x0 = sum(arm.lengths())
        bases.append([x0, 0.0, 0.0] + [0.0] * (2 * n))        # straight arm along x
    for base in bases:
        for slot in range(len(base)):
            if fn == "ik" and n < 3 and slot == 2:
                continue                                       # phi: not an input of a 2-link IK
            for bad in (math.nan, math.inf, -math.inf):
                values = list(base)
                values[slot] = bad
                for br in ((1,) if fn == "fk" else (1, -1)):
                    status, out = _call_kinematics(dll, arm, fn, precision, values, br)
                    assert status == Status.NONFINITE, (fn, precision, slot, bad, base, status)
                    assert all(v == SENTINEL for v in out)
