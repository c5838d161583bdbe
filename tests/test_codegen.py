"""Code generation: reproducible bytes, provenance headers, the runtime boundary, CasADi."""
from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from flexarm.errors import InputError
from flexarm.derive import codegen, ir
from flexarm.derive import kinematics as K
from tests._kinematics_helpers import COMMITTED, REPO, generate, import_file, pose_error

COMMENT = {".py": "#", ".casadi": "#", ".c": "/*", ".h": "/*"}


def test_derive_twice_gives_identical_bytes(tmp_path):
    for name in COMMITTED:
        arm = REPO / "arms" / f"{name}.yaml"
        _, first = codegen.derive(arm, tmp_path / "a")
        codegen._lowered.cache_clear()          # a fresh derivation, not the cached IR
        _, second = codegen.derive(arm, tmp_path / "b")
        assert first == second
        assert list(first) == sorted(first)


def test_every_file_starts_with_the_hashes_and_names_no_absolute_path(tmp_path):
    out, files = codegen.derive(REPO / "arms" / "feng3.yaml", tmp_path)
    arm_hash = hashlib.sha256((REPO / "arms" / "feng3.yaml").read_bytes()).hexdigest()
    for name, data in files.items():
        text = data.decode()
        suffix = "." + name.rsplit(".", 1)[1]
        assert text.startswith(COMMENT[suffix]), name
        head = text[:600]
        assert f"arm file sha256: {arm_hash}" in head, name
        assert f"derivation sha256: {codegen.derivation_hash()}" in head, name
        for forbidden in (str(REPO), str(tmp_path), "/home/", "/tmp/"):
            assert forbidden not in text, (name, forbidden)


def test_guards_precede_the_square_root():
    """Reachability is decided before any sqrt is evaluated (IR order, after cse)."""
    def has_sqrt(e):
        return any(a.is_Pow and a.exp == sp.S.Half for a in sp.preorder_traversal(e))

    for n in (1, 2, 3):
        body = ir.lower(K.closed_form_ik_plan(n)).body
        first_guard = next(i for i, s in enumerate(body) if isinstance(s, ir.Guard))
        assert not any(has_sqrt(s.expr) for s in body[:first_guard] if isinstance(s, ir.Assign))
        assert n == 1 or any(has_sqrt(s.expr) for s in body[first_guard:] if isinstance(s, ir.Assign))


def test_generated_kinematics_import_no_sympy_or_casadi():
    code = ("import sys\n"
            "import flexarm.generated.feng3.kinematics as k3, flexarm.generated.feng2.kinematics as k2\n"
            "import flexarm.generated.feng3.casadi_functions\n"
            "k3.ik(*k3.fk([0.1, 0.2, 0.3], [0.01] * 3, [0.001] * 3), [0.01] * 3, [0.001] * 3, 1)\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('sympy', 'casadi', 'jinja2')"
            " or m.startswith('flexarm.derive'))\n"
            "print(','.join(bad))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=REPO)
    assert res.stdout.strip() == "", res.stdout


def test_casadi_loader_and_status(tmp_path):
    cas = import_file(REPO / "generated" / "feng3" / "casadi_functions.py", "feng3_cas_t")
    fk, ik = cas.load("fk"), cas.load("ik")
    pose = np.array(fk([0.3, -0.5, 0.2], [0.1] * 3, [0.01] * 3)).ravel()
    q, status = ik(pose, [0.1] * 3, [0.01] * 3, -1)
    assert int(status) == ir.STATUS["OK"]
    np.testing.assert_allclose(np.array(q).ravel(), [0.3, -0.5, 0.2], atol=1e-12)
    assert int(ik([500.0, 0, 0], [0] * 3, [0] * 3, 1)[1]) == ir.STATUS["UNREACHABLE"]
    assert int(ik(pose, [0] * 3, [0] * 3, 2)[1]) == ir.STATUS["BAD_ARGUMENT"]
    assert int(ik([np.nan, 0, 0], [0] * 3, [0] * 3, 1)[1]) == ir.STATUS["NONFINITE"]
    assert int(ik(pose, [np.inf, 0, 0], [0] * 3, 1)[1]) == ir.STATUS["NONFINITE"]
    with pytest.raises(KeyError):
        cas.load("nope")


def test_casadi_numeric_ik_matches_numpy(tmp_path):
    """4 links: IPOPT (min |q - seed|^2 s.t. fk = pose) and the numpy Gauss-Newton agree."""
    out = generate(tmp_path, "ca4", [1.0, 0.8, 0.6, 0.4])
    kin = import_file(out / "kinematics.py", "ca4_kin")
    cas = import_file(out / "casadi_functions.py", "ca4_cas")
    ik = cas.load("ik")
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 4)
        D, T = rng.uniform(-.02, .02, 4), rng.uniform(-.05, .05, 4)
        x, y, phi = kin.fk(q, D, T)
        seed = q + rng.normal(0, 0.1, 4)
        qn = kin.ik(x, y, phi, D, T, seed)
        qc = np.array(ik([x, y, phi], D, T, seed)).ravel()
        assert pose_error(kin, qc, D, T, x, y, phi) <= 1e-9
        worst = max(worst, float(np.max(np.abs(qc - qn))))
    print(f"\nnumeric IK, CasADi/IPOPT vs numpy Gauss-Newton: max |dq| = {worst:.1e}")
    assert worst <= 1e-8


def test_check_reports_drift_and_extra_files(tmp_path):
    arm = REPO / "arms" / "feng2.yaml"
    out, files = codegen.derive(arm, tmp_path)
    codegen.write(out, files)
    assert codegen.drift(out, files) == []
    (out / "kinematics.py").write_bytes(b"# edited\n")
    (out / "stale.c").write_text("/* Generated by `flexarm derive` from an older feng2.yaml */\n")
    assert codegen.drift(out, files) == ["differs: kinematics.py", "extra: stale.c"]
    codegen.write(out, files)
    assert codegen.drift(out, files) == []
    # a file derive did not write (no mark) is never deleted: the writing is refused (issue 12)
    (out / "notes.txt").write_text("mine\n")
    with pytest.raises(InputError, match="notes.txt was not written by flexarm"):
        codegen.write(out, files)
    assert (out / "notes.txt").read_text() == "mine\n"


def test_too_many_links_is_an_input_error(tmp_path):
    arm = tmp_path / "seven.yaml"
    arm.write_text("name: seven\nlinks:\n" + "  - {length: 1.0, Z: [1, 1, 0, 1, 1, 0]}\n" * 7)
    res = subprocess.run([sys.executable, "-m", "flexarm.cli", "derive", str(arm), "--out",
                          str(tmp_path / "gen")], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 2 and "6 links" in res.stderr and "Traceback" not in res.stderr
