"""The generated C (double and float) against the generated numpy and CasADi, through ctypes.

Compiled here with the house flags plus -Wdouble-promotion (what the Cortex-M4F build needs).
"""
from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from flexarm.derive.armfile import load_arm
from flexarm.derive.codegen import arm_params
from tests._kinematics_helpers import (COMMITTED, REPO, generate, ik_args, import_file,
                                       pose_error, wrap)

GCC = shutil.which("gcc")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion", "-O2"]
AGREE = 1e-12           # double C vs numpy vs CasADi: |a - b| <= AGREE * max(1, |b|)
AGREE_FLOAT = 1e-4      # float C, relative in the same sense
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
    rng = np.random.default_rng(77)
    for n in (2, 3, 4):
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
        ik_ca = cas.load("ik") if closed else None
        q, D, T = _cases(kin, rng, m=400 if not closed else N, margin=0.05 if closed else 0.0)
        x, y, phi = kin.fk(q, D, T)
        worst = {"fk C": 0.0, "fk casadi": 0.0, "ik C": 0.0, "ik casadi": 0.0}
        for i in range(len(q)):
            st, pose = c.call_fk(q[i], D[i], T[i])
            assert st == 0
            ref = [x[i], y[i], phi[i]]
            worst["fk C"] = max(worst["fk C"], _close(pose, ref, AGREE))
            worst["fk casadi"] = max(worst["fk casadi"],
                                     _close(np.array(fk_ca(q[i], D[i], T[i])).ravel(), ref, AGREE))
        for branch in (1, -1):
            if closed:
                qp = kin.ik(*ik_args(kin, x, y, phi), D, T, branch)
            else:
                seed = q + rng.normal(0, 0.05, q.shape)
                qp, status = kin.ik_batch(x, y, phi, D, T, seed)
            for i in range(len(q)):
                pose = [x[i], y[i], phi[i]]
                if closed:
                    st, qc = c.call_ik(pose, D[i], T[i], branch)
                    res = ik_ca(pose[:kin.N_LINKS if kin.N_LINKS < 3 else 3], D[i], T[i], branch)
                    assert int(res[1]) == 0
                    worst["ik casadi"] = max(worst["ik casadi"],
                                             _close(np.array(res[0]).ravel(), qp[i], AGREE))
                else:
                    if status[i] != 0:
                        continue
                    st, qc = c.call_ik(pose, D[i], T[i], branch, seed=seed[i])
                assert st == 0
                worst["ik C"] = max(worst["ik C"], _close(wrap(qc - qp[i]) + qp[i], qp[i], AGREE))
        print(f"\n{name}: max relative difference to numpy: "
              + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
        assert max(worst.values()) <= AGREE, (name, worst)


def test_float_c_agrees_relative(built):
    """Float C within 1e-4 (relative to max(1, |value|)); IK away from the elbow's straight and
    folded poses, where the square root makes float IK ill-conditioned."""
    rng = np.random.default_rng(2)
    for name, (kin, cas, c) in built.items():
        if kin.IK_METHOD != "closed-form":
            continue
        q, D, T = _cases(kin, rng, margin=0.2)
        x, y, phi = kin.fk(q, D, T)
        wf, wi = 0.0, 0.0
        for branch in (1, -1):
            qp = kin.ik(*ik_args(kin, x, y, phi), D, T, branch)
            for i in range(len(q)):
                st, pose = c.call_fk(q[i], D[i], T[i], np.float32)
                assert st == 0
                wf = max(wf, _close(pose, [x[i], y[i], phi[i]], 0))
                st, qc = c.call_ik([x[i], y[i], phi[i]], D[i], T[i], branch, np.float32)
                assert st == 0
                wi = max(wi, _close(wrap(qc - qp[i]) + qp[i], qp[i], 0))
        print(f"\n{name} float: fk {wf:.1e}, ik {wi:.1e}")
        assert wf <= AGREE_FLOAT and wi <= AGREE_FLOAT, (name, wf, wi)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_statuses(built, dtype):
    for name, (kin, cas, c) in built.items():
        n = kin.N_LINKS
        z = np.zeros(n)
        far = [10 * sum(kin.LENGTHS), 0.0, 0.0]
        seed = np.full(n, 0.3)
        expect_far = 1 if kin.IK_METHOD == "closed-form" else 4
        st, q = c.call_ik(far, z, z, 1, dtype, seed=seed)
        assert st == expect_far and np.all(q == seed.astype(dtype))    # outputs untouched
        assert c.call_ik([np.nan, 0, 0], z, z, 1, dtype, seed=seed)[0] == 2
        assert c.call_ik([1.0, 0, 0], z, z, 0, dtype, seed=seed)[0] == 3
        assert c.call_fk(np.full(n, np.inf), z, z, dtype)[0] == 2
        # finite but overflowing: never OK with inf/NaN outputs
        huge = np.finfo(dtype).max
        assert c.call_fk(z, np.full(n, huge), z, dtype)[0] == 2     # y = -sum D_i overflows
        st, q = c.call_ik([huge, huge, 0.0], np.full(n, huge), z, 1, dtype, seed=seed)
        assert st != 0 and np.all(q == seed.astype(dtype))


def test_c_roundtrip_double(built):
    rng = np.random.default_rng(5)
    for name, (kin, cas, c) in built.items():
        if kin.IK_METHOD != "closed-form":
            continue
        q, D, T = _cases(kin, rng, m=500)
        for i in range(len(q)):
            st, pose = c.call_fk(q[i], D[i], T[i])
            for branch in (1, -1):
                st, qc = c.call_ik(pose, D[i], T[i], branch)
                assert st == 0
                assert pose_error(kin, qc, D[i], T[i], *pose) <= 1e-9
