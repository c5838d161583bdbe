"""The generated C (double and float) against the generated numpy and CasADi, through ctypes.

Compiled here with the house flags plus -Wdouble-promotion (what the Cortex-M4F build needs).
"""
from __future__ import annotations

import ctypes
import math
import re
import shutil
import subprocess
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from flexarm.derive.armfile import load_arm
from flexarm.derive.codegen import arm_params
from flexarm.status import Status as S
from tests.support import COMMITTED, REDUNDANT, REPO, generate, ik_args, import_file, pose_error, wrap

GCC = shutil.which("gcc")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion", "-O2"]
AGREE = 1e-12           # double C vs numpy vs CasADi: |a - b| <= AGREE * max(1, |b|)
AGREE_FLOAT = 1e-4      # float C, relative in the same sense
# Redundant arms: which exact solution is returned goes through the free links' clamps and the
# Gauss-Newton steps (solves with the tail's Jacobian), which amplify the targets' last-bit
# differences more than a closed form does; the pose itself is exact in each (roundtrip tests).
AGREE_REDUNDANT = 1e-9
N = 3000

pytestmark = pytest.mark.skipif(GCC is None, reason="gcc not installed")

dp = ctypes.POINTER(ctypes.c_double)
fp = ctypes.POINTER(ctypes.c_float)


def compile_shared(src_dir: Path, name: str, out_dir: Path, extra_sources=()) -> ctypes.CDLL:
    lib = out_dir / f"lib{name}.so"
    cmd = [GCC, *FLAGS, "-fPIC", "-shared", "-I", str(src_dir), str(src_dir / f"{name}.c"),
           *map(str, extra_sources), "-o", str(lib), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(lib))


class CArm:
    def __init__(self, lib, name, n):
        self.n = n
        for suffix, ptr in (("", dp), ("_f", fp)):
            fk = getattr(lib, f"{name}_fk{suffix}")
            fk.argtypes = [ptr, ptr, ptr, ptr]
            ik = getattr(lib, f"{name}_ik{suffix}")
            ik.argtypes = [ptr, ptr, ptr, ctypes.c_int, ptr]
            setattr(self, "fk" + suffix, fk)
            setattr(self, "ik" + suffix, ik)

    @staticmethod
    def _buf(a, dtype):
        a = np.ascontiguousarray(a, dtype=dtype)
        return a, a.ctypes.data_as(dp if dtype == np.float64 else fp)

    def call_fk(self, q, D, T, dtype=np.float64):
        f = self.fk if dtype == np.float64 else self.fk_f
        out = np.zeros(3, dtype)
        bufs = [self._buf(v, dtype) for v in (q, D, T)]
        st = f(*[b for _, b in bufs], out.ctypes.data_as(dp if dtype == np.float64 else fp))
        return st, out

    def call_ik(self, pose, D, T, branch, dtype=np.float64, seed=None):
        f = self.ik if dtype == np.float64 else self.ik_f
        q = np.array(seed if seed is not None else np.zeros(self.n), dtype)
        bufs = [self._buf(v, dtype) for v in (np.resize(pose, 3), D, T)]
        st = f(*[b for _, b in bufs], int(branch), q.ctypes.data_as(dp if dtype == np.float64 else fp))
        return st, q


def _close(a, b, tol):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """name -> (numpy module, casadi loader module, CArm, n) for committed and random arms."""
    tmp = tmp_path_factory.mktemp("c")
    out = {}
    folders = {name: REPO / "generated" / name for name in COMMITTED}
    folders.update({name: REPO / "generated" / name for name in REDUNDANT})
    rng = np.random.default_rng(77)
    for n in (2, 3, 5):
        name = f"crand{n}"
        folders[name] = generate(tmp, name, [float(v) for v in rng.uniform(0.5, 3, n)])
    for name, folder in folders.items():
        kin = import_file(folder / "kinematics.py", f"{name}_c_kin")
        cas = import_file(folder / "casadi_functions.py", f"{name}_c_cas")
        lib = compile_shared(folder, name, tmp)
        out[name] = (kin, cas, CArm(lib, name, kin.N_LINKS))
    return out


def _cases(kin, rng, m=N, margin=0.0):
    n = kin.N_LINKS
    L = np.asarray(kin.LENGTHS)
    q = rng.uniform(-np.pi, np.pi, (m, n))
    D = rng.uniform(-0.05, 0.05, (m, n)) * L
    T = rng.uniform(-0.1, 0.1, (m, n))
    if margin and n >= 2:
        # Keep the elbow `margin` away from the workspace boundary (straight or folded, shifted
        # by the deflections: beta = q2 - dth1 = alpha or alpha + pi), where the IK's condition
        # number 1/sin(beta - alpha) amplifies rounding differences between the targets.
        alpha = np.arctan2(L[0] * D[:, 1] - L[1] * D[:, 0], L[0] * L[1] + D[:, 0] * D[:, 1])
        q[:, 1] = T[:, 0] + alpha + rng.uniform(margin, np.pi - margin, m) * rng.choice([-1, 1], m)
    return q, D, T


def test_constants_header_and_defaults(built, tmp_path):
    for name in COMMITTED:
        p = arm_params(load_arm(REPO / "arms" / f"{name}.yaml"))
        src = tmp_path / f"use_{name}.c"
        src.write_text(
            f'#include "{name}_constants.h"\n'
            f"double get(int i, int j) {{ {name}_params p = {name.upper()}_PARAMS_DEFAULTS;\n"
            f"  p.Z[0][0] += 0.0; return i < 0 ? p.length[j] : p.Z[i][j]; }}\n")
        lib = tmp_path / f"libuse_{name}.so"
        subprocess.run([GCC, *FLAGS, "-fPIC", "-shared", "-I", str(REPO / "generated" / name),
                        str(src), "-o", str(lib)], check=True, capture_output=True, text=True)
        get = ctypes.CDLL(str(lib)).get
        get.restype = ctypes.c_double
        get.argtypes = [ctypes.c_int, ctypes.c_int]
        for j, L in enumerate(p["length"]):
            assert get(-1, j) == L
        for i, z in enumerate(p["Z"]):
            assert [get(i, j) for j in range(6)] == z


def test_double_c_numpy_casadi_agree(built):
    """To 1e-12 relative (to max(1, |value|)); IK 0.05 rad off the workspace boundary."""
    rng = np.random.default_rng(1)
    for name, (kin, cas, c) in built.items():
        fk_ca = cas.load("fk")
        closed = kin.IK_METHOD == "closed-form"
        ik_ca = cas.load("ik")
        q, D, T = _cases(kin, rng, m=N if closed else 150, margin=0.05)
        x, y, phi = kin.fk(q, D, T)
        worst = {"fk C": 0.0, "fk casadi": 0.0, "ik C": 0.0, "ik casadi": 0.0}
        for i in range(len(q)):
            st, pose = c.call_fk(q[i], D[i], T[i])
            assert st == 0
            ref = [x[i], y[i], phi[i]]
            worst["fk C"] = max(worst["fk C"], _close(pose, ref, AGREE))
            worst["fk casadi"] = max(worst["fk casadi"],
                                     _close(np.array(fk_ca(q[i], D[i], T[i])).ravel(), ref, AGREE))
        for branch in (1, -1) if closed else (1, -1, 0):
            if closed:
                qp = kin.ik(*ik_args(kin, x, y, phi), D, T, branch)
            else:
                seed = q + rng.normal(0, 0.05, q.shape)
                qp = kin.ik(x, y, phi, D, T, seed, branch)
            for i in range(len(q)):
                pose = [x[i], y[i], phi[i]]
                if closed:
                    st, qc = c.call_ik(pose, D[i], T[i], branch)
                    res = ik_ca(pose[:kin.N_LINKS if kin.N_LINKS < 3 else 3], D[i], T[i], branch)
                else:
                    st, qc = c.call_ik(pose, D[i], T[i], branch, seed=seed[i])
                    res = ik_ca(pose, D[i], T[i], seed[i], branch)
                assert int(res[1]) == 0
                worst["ik casadi"] = max(worst["ik casadi"],
                                         _close(np.array(res[0]).ravel(), qp[i], AGREE))
                assert st == 0
                worst["ik C"] = max(worst["ik C"], _close(wrap(qc - qp[i]) + qp[i], qp[i], AGREE))
        print(f"\n{name}: max relative difference to numpy: "
              + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
        assert max(worst.values()) <= (AGREE if closed else AGREE_REDUNDANT), (name, worst)


def test_float_c_agrees_relative(built):
    """Float C within 1e-4 (relative to max(1, |value|)); IK away from the elbow's straight and
    folded poses, where the square root makes float IK ill-conditioned."""
    rng = np.random.default_rng(2)
    for name, (kin, cas, c) in built.items():
        closed = kin.IK_METHOD == "closed-form"
        q, D, T = _cases(kin, rng, m=N if closed else 200, margin=0.2)
        x, y, phi = kin.fk(q, D, T)
        wf, wi = 0.0, 0.0
        diffs, reach = [], 0.0
        for branch in (1, -1):
            # a redundant arm from its own solution as the seed
            seed = None if closed else q
            qp = (kin.ik(*ik_args(kin, x, y, phi), D, T, branch) if closed
                  else kin.ik(x, y, phi, D, T, q, branch))
            for i in range(len(q)):
                st, pose = c.call_fk(q[i], D[i], T[i], np.float32)
                assert st == 0
                wf = max(wf, _close(pose, [x[i], y[i], phi[i]], 0))
                st, qc = c.call_ik([x[i], y[i], phi[i]], D[i], T[i], branch, np.float32,
                                   seed=None if seed is None else seed[i])
                assert st == 0
                diffs.append(_close(wrap(qc - qp[i]) + qp[i], qp[i], 0))
                reach = max(reach, pose_error(kin, qc.astype(float), D[i], T[i], x[i], y[i], phi[i])
                            / max(kin.LENGTHS))
        diffs = np.array(diffs)
        wi = float(np.max(diffs)) if closed else float(np.median(diffs))
        print(f"\n{name} float: fk {wf:.1e}, ik {wi:.1e} ({'max' if closed else 'median'}; 99 % "
              f"{np.quantile(diffs, 0.99):.1e}), pose of the float IK {reach:.1e} of the longest link")
        assert wf <= AGREE_FLOAT and wi <= AGREE_FLOAT, (name, wf, wi)
        # Redundant arms: near a choice (an arc end, a step taken or not) float rounding may
        # pick another solution; every one still reaches the pose to float accuracy.
        assert reach <= AGREE_FLOAT, (name, reach)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_statuses(built, dtype):
    for name, (kin, cas, c) in built.items():
        n = kin.N_LINKS
        z = np.zeros(n)
        far = [10 * sum(kin.LENGTHS), 0.0, 0.0]
        seed = np.full(n, 0.3)
        st, q = c.call_ik(far, z, z, 1, dtype, seed=seed)
        expect_far = S.UNREACHABLE           # redundant arms too: outside the wrist annulus
        assert st == expect_far and np.all(q == seed.astype(dtype))    # outputs untouched
        assert c.call_ik([np.nan, 0, 0], z, z, 1, dtype, seed=seed)[0] == S.NONFINITE
        bad_branch = 0 if kin.IK_METHOD == "closed-form" else 2      # redundant: 0 = nearer
        assert c.call_ik([1.0, 0, 0], z, z, bad_branch, dtype, seed=seed)[0] == S.BAD_ARGUMENT
        if kin.IK_METHOD != "closed-form":
            seed_nan = seed.copy()
            seed_nan[-1] = np.nan
            assert c.call_ik([1.0, 0, 0], z, z, 1, dtype, seed=seed_nan)[0] == S.NONFINITE
        assert c.call_fk(np.full(n, np.inf), z, z, dtype)[0] == S.NONFINITE
        # finite but overflowing: never OK with inf/NaN outputs
        huge = np.finfo(dtype).max
        assert c.call_fk(z, np.full(n, huge), z, dtype)[0] == S.NONFINITE  # y = -sum D_i overflows
        st, q = c.call_ik([huge, huge, 0.0], np.full(n, huge), z, 1, dtype, seed=seed)
        assert st != 0 and np.all(q == seed.astype(dtype))


def test_c_roundtrip_double(built):
    rng = np.random.default_rng(5)
    for name, (kin, cas, c) in built.items():
        q, D, T = _cases(kin, rng, m=500)
        seeds = rng.uniform(-np.pi, np.pi, q.shape)
        for i in range(len(q)):
            st, pose = c.call_fk(q[i], D[i], T[i])
            for branch in (1, -1) if kin.IK_METHOD == "closed-form" else (1, -1, 0):
                st, qc = c.call_ik(pose, D[i], T[i], branch, seed=seeds[i])
                assert st == 0
                assert pose_error(kin, qc, D[i], T[i], *pose) <= 1e-9


def _wrap_reference(a: float, pi: float) -> float:
    """ir.Wrap by exact rational arithmetic: a - m*2pi in (-pi, pi], for the one integer m."""
    A, P = Fraction(a), Fraction(pi)
    m = math.ceil((A - P) / (2 * P))
    r = A - m * 2 * P
    assert -P < r <= P
    return r


def _wrap_inputs(pi, dtype):
    rng = np.random.default_rng(9)
    pi = dtype(pi)
    edges = [dtype(0), -dtype(0), pi, -pi, 2 * pi, -2 * pi, 3 * pi, -3 * pi,
             np.nextafter(pi, dtype(4)), np.nextafter(-pi, dtype(-4)),
             np.nextafter(pi, dtype(0)), np.nextafter(-pi, dtype(0)),
             np.finfo(dtype).tiny / 4, np.finfo(dtype).max, -np.finfo(dtype).max]
    k = rng.integers(-10**6, 10**6, 300).astype(dtype)
    vals = np.concatenate([np.array(edges, dtype), k * pi, k * 2 * pi,
                           rng.uniform(-20, 20, 500).astype(dtype),
                           (rng.normal(size=200) * 10.0 ** rng.integers(-30, 30, 200)).astype(dtype)])
    return vals[np.isfinite(vals)]


def test_wrap_is_exact_and_identical_in_every_target(tmp_path):
    """C double, C float, numpy and CasADi wrap to the exact value congruent mod the precision's
    2*pi in (-pi, pi] (so -pi gives pi), compared with rational arithmetic, bit for bit."""
    import casadi as ca
    import sympy as sp
    from flexarm.derive import ir
    from flexarm.derive.backends.casadi.printer import SXPrinter

    src = tmp_path / "wrap.c"
    src.write_text('#include "feng3.c"\n'
                   "double wrap_d(double a) { return feng3_wrap(a); }\n"
                   "float wrap_f(float a) { return feng3_wrap_f(a); }\n")
    lib = tmp_path / "libwrap.so"
    subprocess.run([GCC, *FLAGS, "-fPIC", "-shared", "-I", str(REPO / "generated" / "feng3"),
                    str(src), "-o", str(lib), "-lm"], check=True, capture_output=True, text=True)
    c = ctypes.CDLL(str(lib))
    c.wrap_d.restype, c.wrap_d.argtypes = ctypes.c_double, [ctypes.c_double]
    c.wrap_f.restype, c.wrap_f.argtypes = ctypes.c_float, [ctypes.c_float]
    kin = import_file(REPO / "generated" / "feng3" / "kinematics.py", "feng3_wrap_kin")
    a = sp.Symbol("a", real=True)
    sx = ca.SX.sym("a")
    cas = ca.Function("w", [sx], [SXPrinter({a: sx})(ir.Wrap(a))])

    for v in _wrap_inputs(math.pi, np.float64):
        want = _wrap_reference(float(v), math.pi)
        got = {"C": c.wrap_d(float(v)), "numpy": float(kin._wrap(v)), "casadi": float(cas(float(v)))}
        assert all(Fraction(g) == want for g in got.values()), (v, float(want), got)
    pi_f = float(np.float32(math.pi))
    for v in _wrap_inputs(pi_f, np.float32):
        want = _wrap_reference(float(v), pi_f)
        assert Fraction(c.wrap_f(float(v))) == want, (v, float(want))
    with np.errstate(invalid="ignore"):
        for bad in (math.inf, -math.inf, math.nan):
            assert math.isnan(c.wrap_d(bad)) and math.isnan(float(kin._wrap(bad)))


def test_ik_outputs_in_range_for_far_wound_angles(built):
    """Targets and deflections given as angles many turns out: every target's IK lands in
    (-pi, pi] and still agrees with numpy (the wrap's fmod path); to 1e-10, as angles of ~3000
    rad carry ~5e-13 of rounding into the sums before the wrap."""
    rng = np.random.default_rng(10)
    kin, cas, c = built["feng3"]
    q, D, T = _cases(kin, rng, m=300, margin=0.05)
    x, y, phi = kin.fk(q, D, T)
    turns = 2 * np.pi * rng.integers(-500, 500, len(q))
    T = T.copy()
    T[:, 0] += turns                                  # q2 = wrap(T1 + beta): many turns out
    phi = phi + turns                                 # q3 gets phi + T1 + ...: more turns
    ik_ca = cas.load("ik")
    for branch in (1, -1):
        qp = kin.ik(x, y, phi, D, T, branch)
        assert np.all((qp > -np.pi) & (qp <= np.pi))
        for i in range(len(q)):
            st, qc = c.call_ik([x[i], y[i], phi[i]], D[i], T[i], branch)
            assert st == 0 and np.all((qc > -np.pi) & (qc <= np.pi))
            assert _close(wrap(qc - qp[i]) + qp[i], qp[i], 0) <= 1e-10
            res = ik_ca([x[i], y[i], phi[i]], D[i], T[i], branch)
            assert _close(wrap(np.array(res[0]).ravel() - qp[i]) + qp[i], qp[i], 0) <= 1e-10


def test_closed_form_ik_library_calls():
    """What the emitted closed-form IK calls from libm: sin and cos of the orientation (3 links),
    one sqrt, two atan2 (elbow phasor, q1); wraps and the clamp call nothing in the usual case."""
    for name in COMMITTED:
        src = (REPO / "generated" / name / f"{name}.c").read_text()
        body = src[src.index(f"int {name}_ik("):]
        body = body[:body.index("\n}\n")]
        calls = {}
        for fn in re.findall(r"\b(sin|cos|atan2|sqrt|fmax|fmin|fmod|remainder|tan|acos|asin|hypot)\s*\(", body):
            calls[fn] = calls.get(fn, 0) + 1
        n = 3 if name == "feng3" else 2
        want = {"atan2": 2, "sqrt": 1, **({"sin": 1, "cos": 1} if n == 3 else {})}
        assert calls == want, (name, calls)


@pytest.mark.parametrize("name", REDUNDANT)
def test_c_redundant_rates(name, tmp_path):
    """The C IK (double) of the 4- and 6-link arms on the same >= 10^4 reachable targets and seed
    kinds as tests/test_kinematics.py's rates: 100 % success, 0 wrong, worst |FK(IK(x)) - x|
    <= 1e-9 (FK by the numpy module, angles modulo 2 pi). A C loop over the rows, no ctypes per call."""
    from tests.support import ROUNDTRIP_TOL, chain_targets, redundant_seeds
    folder = REPO / "generated" / name
    kin = import_file(folder / "kinematics.py", f"{name}_rates_kin")
    n = kin.N_LINKS
    src = tmp_path / "rows.c"
    src.write_text(f'#include "{name}.h"\n'
                   f"void ik_rows(const double *pose, const double *D, const double *T, const double *seed,\n"
                   f"             long m, double *q, int *status) {{\n"
                   f"  long i; int j;\n"
                   f"  for (i = 0; i < m; ++i) {{\n"
                   f"    for (j = 0; j < {n}; ++j) q[i * {n} + j] = seed[i * {n} + j];\n"
                   f"    status[i] = {name}_ik(pose + 3 * i, D + i * {n}, T + i * {n}, 0, q + i * {n});\n"
                   f"  }}\n}}\n")
    lib = compile_shared(folder, name, tmp_path, extra_sources=[src])
    q, D, T, (x, y, phi), _ = chain_targets(kin, np.random.default_rng(n))
    pose = np.ascontiguousarray(np.stack([x, y, phi], -1))
    D, T = np.ascontiguousarray(D), np.ascontiguousarray(T)
    for label, seed in redundant_seeds(q, np.random.default_rng(n + 100)).items():
        seed = np.ascontiguousarray(np.zeros_like(q) if seed is None else seed)
        out = np.zeros_like(q)
        status = np.zeros(len(q), dtype=np.int32)
        lib.ik_rows(*(a.ctypes.data_as(dp) for a in (pose, D, T, seed)), ctypes.c_long(len(q)),
                    out.ctypes.data_as(dp), status.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
        ok = status == 0
        err = pose_error(kin, out, D, T, x, y, phi)
        print(f"\nC IK rates {name} ({len(q)} targets, {label} seeds): success "
              f"{100 * np.mean(ok & (err <= ROUNDTRIP_TOL)):.4f} %, wrong "
              f"{100 * np.mean(ok & ~(err <= ROUNDTRIP_TOL)):.4f} %, no-solution "
              f"{100 * np.mean(~ok):.4f} %; worst {np.max(err):.2e}")
        assert np.all(ok) and np.max(err) <= ROUNDTRIP_TOL, label


def _meant(phi: float) -> float:
    """The angle in (-pi, pi] a double phi stands for, reduced with pi to 60 digits."""
    import mpmath
    with mpmath.workdps(60):
        two_pi = 2 * mpmath.pi
        r = mpmath.mpf(phi) - two_pi * mpmath.nint(mpmath.mpf(phi) / two_pi)
        return float(r)


@pytest.mark.parametrize("name", ["feng3", "chain4"])
def test_ik_far_wound_angle_inputs_reach_or_are_refused(built, name):
    """Issue 24 item 5: phi (and dth) many turns out are reduced before use: C double, C float
    and numpy reach the pose the angle stands for (exactly reduced) to their precision; beyond
    IK_MAX_ANGLE (1e4 rad) all three say BAD_ARGUMENT instead of a miss marked OK."""
    from flexarm import tolerances as tol
    rng = np.random.default_rng(24)
    kin, _, c = built[name]
    closed = kin.IK_METHOD == "closed-form"
    q, D, T = _cases(kin, rng, m=40, margin=0.1)
    x, y, phi0 = kin.fk(q, D, T)
    reach = float(np.sum(kin.LENGTHS))
    worst = {"double": 0.0, "float": 0.0, "numpy": 0.0}
    for i in range(len(q)):
        for big in (1e3, 3e3, 9.9e3, -7e3):
            phi = float(phi0[i] + 2 * np.pi * round(big / (2 * np.pi)))
            meant = _meant(phi)
            target = (x[i], y[i], meant)
            branch = 1 if closed else 0
            args = (D[i], T[i], branch) if closed else (D[i], T[i], q[i], branch)
            qp = kin.ik(x[i], y[i], phi, *args)
            worst["numpy"] = max(worst["numpy"], float(pose_error(kin, qp, D[i], T[i], *target)))
            st, qc = c.call_ik([x[i], y[i], phi], D[i], T[i], branch, seed=None if closed else q[i])
            assert st == 0
            worst["double"] = max(worst["double"], float(pose_error(kin, qc, D[i], T[i], *target)))
            f32 = [float(np.float32(v)) for v in (x[i], y[i], phi)]
            Df, Tf = D[i].astype(np.float32), T[i].astype(np.float32)
            st, qf = c.call_ik(f32, Df, Tf, branch, np.float32, seed=None if closed else q[i])
            assert st == 0
            err = pose_error(kin, qf.astype(float), Df.astype(float), Tf.astype(float),
                             f32[0], f32[1], _meant(f32[2]))
            worst["float"] = max(worst["float"], float(err) / reach)
    print(f"\n{name}: far-wound phi, pose error: numpy {worst['numpy']:.1e}, C double "
          f"{worst['double']:.1e} (length units), C float {worst['float']:.1e} of the reach")
    assert worst["numpy"] <= 1e-9 and worst["double"] <= 1e-9
    assert worst["float"] <= 1e-6            # before: 2.4e-6 of the reach at 1e3 rad (1.3e-4 in)
    for bad in (tol.IK_MAX_ANGLE * 1.01, 1e9, 1e15, -1e30):
        for where in ("phi", "T1"):
            p, Ti = phi0[0], T[0].copy()
            if where == "phi":
                p = bad
            else:
                Ti[0] = bad
            args = (D[0], Ti, 1) if closed else (D[0], Ti, q[0], 1)
            _, status = kin.ik_batch(x[0], y[0], p, *args)
            assert int(status) == int(S.BAD_ARGUMENT), (where, bad)
            with pytest.raises(ValueError, match="IK_MAX_ANGLE"):
                kin.ik(x[0], y[0], p, *args)
            for dtype in (np.float64, np.float32):
                st, _ = c.call_ik([x[0], y[0], p], D[0].astype(dtype), Ti.astype(dtype), 1, dtype,
                                  seed=None if closed else q[0])
                assert st == int(S.BAD_ARGUMENT), (where, bad, dtype)
