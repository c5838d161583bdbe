"""Code generation: reproducible bytes, provenance headers, the runtime boundary, CasADi."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from flexarm.errors import InputError
from flexarm.derive import codegen, ir
from flexarm.derive import kinematics as K
from tests.support import COMMITTED, REPO, cli, generate, import_file, pose_error

COMMENT = {".py": "#", ".c": "/*", ".h": "/*", ".txt": "#"}
# CasADi's own file format (read by casadi.Function.load) and the manifest carry no comment
UNSTAMPED = (".casadi", ".json")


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
        if suffix in UNSTAMPED:
            continue
        assert text.startswith(COMMENT[suffix]), name
        head = text[:600]
        assert f"arm file sha256: {arm_hash}" in head, name
        assert f"derivation sha256: {codegen.derivation_hash()}" in head, name
        for forbidden in (str(REPO), str(tmp_path), "/home/", "/tmp/"):
            assert forbidden not in text, (name, forbidden)


def test_manifest_lists_every_file_with_its_hash(tmp_path):
    arm = REPO / "arms" / "feng3.yaml"
    out, files = codegen.derive(arm, tmp_path)
    man = json.loads(files[codegen.MANIFEST])
    assert man["arm_file_sha256"] == hashlib.sha256(arm.read_bytes()).hexdigest()
    assert man["derivation_sha256"] == codegen.derivation_hash()
    assert set(man["files"]) == set(files) - {codegen.MANIFEST}
    for name, digest in man["files"].items():
        assert hashlib.sha256(files[name]).hexdigest() == digest, name
    for name in ("fk.casadi", "ik.casadi", "CMakeLists.txt"):
        assert name in man["files"]


@pytest.mark.parametrize("name", COMMITTED + ("feng2_sim",))
def test_casadi_own_loader_reads_every_committed_function(name):
    """`casadi.Function.load`, in a plain interpreter (no flexarm import), as a CasADi user would."""
    code = ("import casadi, json, sys\n"
            f"folder = 'generated/{name}'\n"
            "names = [f for f in json.load(open(folder + '/manifest.json'))['files'] if f.endswith('.casadi')]\n"
            "print(' '.join(casadi.Function.load(folder + '/' + f).name() for f in names))\n")
    res = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["fk", "ik"]


def test_fk_composes_in_an_opti_problem_and_its_jacobian_is_right():
    """fk as a building block of a user's optimisation: IPOPT finds the joint angles of a pose
    for given deflections (checked by numpy FK), and CasADi's Jacobian of fk matches finite
    differences of the numpy FK (flexarm.conventions, independent of the derivation)."""
    import casadi as ca
    from flexarm import conventions as cv
    cas = import_file(REPO / "generated" / "feng3" / "casadi_functions.py", "feng3_cas_opti")
    fk = cas.load("fk")
    lengths = (30.0, 20.0, 5.0)
    D, T = np.array([0.2, 0.1, 0.01]), np.array([0.01, 0.008, 0.002])
    target = np.array(cv.forward([0.4, -0.9, 0.3], D, T, lengths))
    opti = ca.Opti()
    q = opti.variable(3)
    guess = np.array([0.0, -0.5, 0.0])
    opti.minimize(ca.sumsqr(q - guess))                         # least change, as the numeric IK
    opti.subject_to(fk(q, D, T) == target)
    opti.subject_to(opti.bounded(-np.pi, q, np.pi))
    opti.subject_to(q[1] <= 0)                                  # the elbow-down branch
    opti.set_initial(q, guess)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-12})
    qs = np.array(opti.solve().value(q)).ravel()
    np.testing.assert_allclose(cv.forward(qs, D, T, lengths), target, rtol=0, atol=1e-7)
    np.testing.assert_allclose(qs, [0.4, -0.9, 0.3], rtol=0, atol=1e-6)

    qsym = ca.SX.sym("q", 3)
    jac = ca.Function("J", [qsym], [ca.jacobian(fk(qsym, D, T), qsym)])
    q0 = np.array([0.3, -0.5, 0.2])
    J = np.array(jac(q0))
    h = 1e-6
    fd = np.column_stack([(np.array(cv.forward(q0 + h * e, D, T, lengths))
                           - np.array(cv.forward(q0 - h * e, D, T, lengths))) / (2 * h)
                          for e in np.eye(3)])
    np.testing.assert_allclose(J, fd, rtol=0, atol=1e-6)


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


def test_casadi_redundant_ik_matches_numpy_and_is_near_the_least_change(tmp_path):
    """4 links: CasADi's IK (the same IR) agrees with numpy; and an independent solver, IPOPT on
    min |q - seed|^2 s.t. fk(q) = pose started from the sampled q, finds no solution much
    nearer the seed than the bounded Gauss-Newton choice."""
    import casadi as ca
    out = generate(tmp_path, "ca4", [1.0, 0.8, 0.6, 0.4])
    kin = import_file(out / "kinematics.py", "ca4_kin")
    cas = import_file(out / "casadi_functions.py", "ca4_cas")
    ik, fk = cas.load("ik"), cas.load("fk")
    q_, s_, p_ = ca.SX.sym("q", 4), ca.SX.sym("s", 4), ca.SX.sym("p", 11)
    f = fk(q_, p_[3:7], p_[7:11])
    d = f[2] - p_[2]
    nlp = {"x": q_, "p": ca.vertcat(s_, p_), "f": ca.sumsqr(q_ - s_),
           "g": ca.vertcat(f[0] - p_[0], f[1] - p_[1], ca.atan2(ca.sin(d), ca.cos(d)))}
    ipopt = ca.nlpsol("least_change", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False,
                                                      "ipopt.sb": "yes", "ipopt.tol": 1e-12})
    rng = np.random.default_rng(3)
    worst, ratio = 0.0, []
    for _ in range(40):
        q = rng.uniform(-1.5, 1.5, 4)
        D, T = rng.uniform(-.02, .02, 4), rng.uniform(-.05, .05, 4)
        x, y, phi = kin.fk(q, D, T)
        seed = q + rng.normal(0, 0.1, 4)
        qn = kin.ik(x, y, phi, D, T, seed)
        qc, status = ik([x, y, phi], D, T, seed, 0)
        qc = np.array(qc).ravel()
        assert int(status) == 0 and pose_error(kin, qc, D, T, x, y, phi) <= 1e-9
        worst = max(worst, float(np.max(np.abs(qc - qn))))
        sol = ipopt(x0=q, p=np.concatenate([seed, [x, y, phi], D, T]), lbg=0, ubg=0)
        qi = np.array(sol["x"]).ravel()
        if pose_error(kin, qi, D, T, x, y, phi) <= 1e-9:
            ratio.append(np.linalg.norm(qn - seed) / np.linalg.norm(qi - seed))
    print(f"\nredundant IK, CasADi vs numpy: max |dq| = {worst:.1e}; |q - seed| over IPOPT's "
          f"least change: median {np.median(ratio):.4f}, max {np.max(ratio):.4f} ({len(ratio)} cases)")
    assert worst <= 1e-9
    assert len(ratio) >= 30 and np.median(ratio) <= 1.01 and np.max(ratio) <= 2.0


def test_check_reports_drift_and_extra_files(tmp_path):
    arm = REPO / "arms" / "feng2.yaml"
    out, files = codegen.derive(arm, tmp_path)
    codegen.write(out, files)
    assert codegen.drift(out, files) == []
    (out / "kinematics.py").write_bytes(b"# edited\n")
    (out / "stale.c").write_text("/* Generated by `flexarm derive` from an older feng2.yaml */\n")
    assert codegen.drift(out, files) == ["differs: kinematics.py", "extra: stale.c"]
    assert codegen.stale_reasons(out, files) == [
        "kinematics.py was edited after the derivation (its sha256 is not the manifest's)"]
    # the manifest does not list stale.c: its mark alone is no proof derive wrote it (issue 24)
    with pytest.raises(InputError, match="stale.c was not written by flexarm"):
        codegen.write(out, files)
    (out / "stale.c").unlink()
    codegen.write(out, files)
    assert codegen.drift(out, files) == []
    assert codegen.stale_reasons(out, files) == []
    # a file derive did not write (no mark) is never deleted: the writing is refused (issue 12)
    (out / "notes.txt").write_text("mine\n")
    with pytest.raises(InputError, match="notes.txt was not written by flexarm"):
        codegen.write(out, files)
    assert (out / "notes.txt").read_text() == "mine\n"


def test_too_many_links_is_an_input_error(tmp_path):
    arm = tmp_path / "seven.yaml"
    arm.write_text("name: seven\nlinks:\n" + "  - {length: 1.0, Z: [1, 1, 0, 1, 1, 0]}\n" * 7)
    res = cli(["derive", arm, "--out", tmp_path / "gen"], REPO)
    assert res.returncode == 2 and "6 links" in res.stderr and "Traceback" not in res.stderr
