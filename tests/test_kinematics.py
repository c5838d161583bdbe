"""Symbolic FK against conventions.md, and the generated closed-form IK: FK(IK(x)) = x.

The IKFast-style rates (success, wrong, no-solution, missing-solution) are printed; run
`pytest -s tests/test_kinematics.py -k rates` to see them.
"""
from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from flexarm import conventions
from flexarm import tolerances as tol
from flexarm.derive import kinematics as K
from tests.support import (CHAIN_D, CHAIN_T, COMMITTED, N_REDUNDANT, REDUNDANT, ROUNDTRIP_TOL, SPECIAL,
                           chain_targets, committed_kinematics, generate, ik_args, import_file, pose_error,
                           redundant_seeds, rigid_ik, wrap)

N_RANDOM = 100_000
FOUND_TOL = 1e-6        # the sampled q counts as found when a branch returns it this closely


def _random_arm_kinematics(tmp_path_factory, n, seed):
    rng = np.random.default_rng(seed)
    lengths = [float(v) for v in rng.uniform(0.3, 3.0, n)]
    out = generate(tmp_path_factory.mktemp(f"arm{n}_{seed}"), f"rand{n}_{seed}", lengths)
    return import_file(out / "kinematics.py", f"rand{n}_{seed}_kinematics")


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    kins = {name: committed_kinematics(name) for name in COMMITTED}
    for n, seed in ((2, 11), (2, 12), (3, 21), (3, 22)):
        kins[f"rand{n}_{seed}"] = _random_arm_kinematics(tmp_path_factory, n, seed)
    return kins


# ------------------------------------------------------------------------- FK and its pieces

@pytest.mark.parametrize("n", range(1, 7))
def test_symbolic_fk_matches_conventions(n):
    s = K.arm_symbols(n)
    f = sp.lambdify((s.q, s.D, s.T, s.L), K.forward(n), "numpy")
    rng = np.random.default_rng(n)
    for _ in range(20):
        q, D, T = rng.uniform(-3, 3, n), rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n)
        L = rng.uniform(0.5, 3, n)
        np.testing.assert_allclose(f(q, D, T, L), conventions.forward(q, D, T, L), atol=1e-12)


def test_transform_composition_is_the_matrix_product():
    a, b, c, d, e, g = sp.symbols("a b c d e g", real=True)
    A, B = K.Transform(a, b, c), K.Transform(d, e, g)
    diff = (A * B).matrix() - A.matrix() * B.matrix()
    assert all(sp.simplify(sp.expand_trig(v)) == 0 for v in diff)


def test_deviation_matches_conventions_signs():
    """A link along +x that sags (D, dth > 0) moves its tip down and turns it clockwise."""
    H = K.deviation(sp.Symbol("D"), sp.Symbol("t"))
    assert (H.px, H.py, H.angle) == (0, -sp.Symbol("D"), -sp.Symbol("t"))


def test_generated_fk_matches_conventions(arms):
    rng = np.random.default_rng(3)
    for kin in arms.values():
        n = kin.N_LINKS
        q, D, T = rng.uniform(-4, 4, (500, n)), rng.uniform(-1, 1, (500, n)), rng.uniform(-.3, .3, (500, n))
        got, want = np.stack(kin.fk(q, D, T), -1), np.stack(conventions.forward(q, D, T, kin.LENGTHS), -1)
        np.testing.assert_allclose(got[:, :2], want[:, :2], atol=1e-12)
        # phi: the same angle, wrapped to (-pi, pi] by the generated fk
        assert np.all((got[:, 2] > -np.pi) & (got[:, 2] <= np.pi))
        np.testing.assert_allclose(np.remainder(got[:, 2] - want[:, 2] + np.pi, 2 * np.pi) - np.pi, 0, atol=1e-12)


def test_trig_linear_solution_lemma():
    rng = np.random.default_rng(5)
    a, b, k, br = sp.symbols("a b k br", real=True)
    disc, sol = K._trig_linear_solution(a, b, k, br)
    re, im = sol(sp.sqrt(disc))
    f = sp.lambdify((a, b, k, br), [disc, sp.atan2(im, re), re, im], "numpy")
    A, B = rng.normal(size=1000), rng.normal(size=1000)
    Kk = np.hypot(A, B) * rng.uniform(-1, 1, 1000)
    for branch in (1, -1):
        d, t, c, s = f(A, B, Kk, branch)
        np.testing.assert_allclose(A * np.cos(t) + B * np.sin(t), Kk, atol=1e-12)
        # the IK's unit phasor: (re, im) over (a^2+b^2+k^2+disc)/2 is (cos t, sin t)
        norm = (A**2 + B**2 + Kk**2 + d) / 2
        np.testing.assert_allclose(np.stack([c, s]) / norm, np.stack([np.cos(t), np.sin(t)]), atol=1e-12)


def test_unit_phasor_in_the_accepted_sliver():
    """Just outside reach (disc < 0, accepted up to IK_REACH_REL*(a^2+b^2), root clamped to 0)
    the mean (a^2+b^2+k^2)/2 still normalises (re, im) to a unit vector to rounding."""
    rng = np.random.default_rng(6)
    a, b, k, br = sp.symbols("a b k br", real=True)
    _, sol = K._trig_linear_solution(a, b, k, br)
    f = sp.lambdify((a, b, k, br), sol(0), "numpy")
    A, B = rng.normal(size=1000), rng.normal(size=1000)
    r2 = A**2 + B**2
    Kk = np.sqrt(r2 * (1 + tol.IK_REACH_REL * rng.uniform(0, 1, 1000))) * rng.choice([-1, 1], 1000)
    c, s = f(A, B, Kk, 1)
    np.testing.assert_allclose(np.hypot(c, s) / ((r2 + Kk**2) / 2), 1, atol=1e-14)


def test_ik_method_per_link_count():
    assert [K.ik_method(n) for n in range(1, 7)] == ["closed-form"] * 3 + ["redundant"] * 3
    with pytest.raises(ValueError):
        K.arm_symbols(7)


# ------------------------------------------------------------------------------- IK round trip

def _samples(n, lengths, rng):
    """Random joints and deflections plus every combination of the special angles."""
    L = np.asarray(lengths)
    q = rng.uniform(-np.pi, np.pi, (N_RANDOM, n))
    D = rng.uniform(-0.1, 0.1, (N_RANDOM, n)) * L
    T = rng.uniform(-0.2, 0.2, (N_RANDOM, n))
    sq = np.array(list(itertools.product(SPECIAL, repeat=n)))
    m = len(sq)
    q = np.concatenate([q, sq, sq])
    D = np.concatenate([D, np.zeros((m, n)), rng.uniform(-0.1, 0.1, (m, n)) * L])
    T = np.concatenate([T, np.zeros((m, n)), rng.uniform(-0.2, 0.2, (m, n))])
    return q, D, T


def ik_rates(kin, rng):
    q, D, T = _samples(kin.N_LINKS, kin.LENGTHS, rng)
    x, y, phi = kin.fk(q, D, T)
    found = np.zeros(len(q), bool)
    counts = {"success": 0, "wrong": 0, "no-solution": 0}
    worst = 0.0
    for branch in (1, -1):
        qs, status = kin.ik_batch(*ik_args(kin, x, y, phi), D, T, branch)
        solved = status == kin.STATUS_OK
        err = pose_error(kin, qs, D, T, x, y, phi)
        good = solved & (err <= ROUNDTRIP_TOL)
        worst = max(worst, float(np.max(err[solved])) if solved.any() else 0.0)
        counts["success"] += int(good.sum())
        counts["wrong"] += int((solved & ~good).sum())
        counts["no-solution"] += int((~solved).sum())
        found |= good & (np.max(np.abs(wrap(qs - q)), axis=-1) <= FOUND_TOL)
    total = 2 * len(q)
    rates = {k: v / total for k, v in counts.items()}
    rates["missing-solution"] = float(np.mean(~found))
    return rates, worst, len(q)


def test_roundtrip_rates(arms):
    rng = np.random.default_rng(2026)
    for name, kin in arms.items():
        rates, worst, m = ik_rates(kin, rng)
        print(f"\nIK rates {name} ({kin.N_LINKS} links, {m} targets x 2 branches): "
              + ", ".join(f"{k} {100 * v:.4f} %" for k, v in rates.items())
              + f"; worst |FK(IK(x)) - x| = {worst:.2e}")
        assert rates["success"] == 1.0, (name, rates)
        assert rates["wrong"] == 0.0
        assert rates["missing-solution"] == 0.0
        assert worst <= ROUNDTRIP_TOL


def test_branch_convention_and_rigid_ik(arms):
    """Zero deflections: the IK equals an independent law-of-cosines IK; +1 has q2 >= 0."""
    rng = np.random.default_rng(8)
    for kin in arms.values():
        n = kin.N_LINKS
        q = rng.uniform(-np.pi, np.pi, (20_000, n))
        q[:, 1] = rng.uniform(0.05, np.pi - 0.05, 20_000) * rng.choice([-1, 1], 20_000)
        zero = np.zeros_like(q)
        x, y, phi = kin.fk(q, zero, zero)
        pose = np.stack([x, y, phi], -1)
        for branch in (1, -1):
            got = kin.ik(*ik_args(kin, x, y, phi), zero, zero, branch)
            want = rigid_ik(pose, kin.LENGTHS, branch)
            np.testing.assert_allclose(wrap(got - want), 0, atol=1e-9)
            assert np.all(branch * got[:, 1] >= 0)
            # the sampled q is the branch matching the sign of its elbow
            mine = np.sign(q[:, 1]) == branch
            np.testing.assert_allclose(wrap(got[mine] - q[mine]), 0, atol=1e-9)


def test_unreachable_raises_and_batch_masks(arms):
    for kin in arms.values():
        n = kin.N_LINKS
        reach = sum(kin.LENGTHS)
        D = T = np.zeros(n)
        x = np.array([0.5 * kin.LENGTHS[0], 3 * reach])
        y = np.zeros(2)
        phi = np.zeros(2)
        q, status = kin.ik_batch(*ik_args(kin, x, y, phi), D, T, 1)
        assert status[1] == kin.STATUS_UNREACHABLE and np.all(np.isnan(q[1]))
        with pytest.raises(kin.UnreachableError, match="unreachable"):
            kin.ik(*ik_args(kin, x, y, phi), D, T, 1)
        with pytest.raises(kin.NonFiniteInputError):
            kin.ik(*ik_args(kin, np.nan, 0.0, 0.0), D, T, 1)
        q, status = kin.ik_batch(*ik_args(kin, 1e300, 1e300, 0.0), np.full(n, 1e300), T, 1)
        assert status != kin.STATUS_OK and np.all(np.isnan(q))
        with pytest.raises(ValueError, match="branch"):
            kin.ik(*ik_args(kin, 1.0, 0.0, 0.0), D, T, 0)


def test_vectorised_over_leading_dimensions(arms):
    kin = arms["feng3"]
    rng = np.random.default_rng(4)
    q = rng.uniform(-1, 1, (4, 5, 3))
    D = rng.uniform(-.1, .1, (5, 3))        # broadcasts against q's leading (4, 5)
    T = np.zeros(3)
    x, y, phi = kin.fk(q, D, T)
    assert x.shape == (4, 5)
    qs = kin.ik(x, y, phi, D, T, np.where(q[..., 1] >= 0, 1, -1))
    assert qs.shape == (4, 5, 3)
    np.testing.assert_allclose(wrap(qs - q), 0, atol=1e-9)


def test_one_link_ik(tmp_path):
    kin = import_file(generate(tmp_path, "one", [2.5]) / "kinematics.py", "one_kinematics")
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, (1000, 1))
    D, T = rng.uniform(-.2, .2, (1000, 1)), rng.uniform(-.2, .2, (1000, 1))
    x, y, _ = kin.fk(q, D, T)
    np.testing.assert_allclose(wrap(kin.ik(x, y, D, T, 1) - q), 0, atol=1e-12)
    with pytest.raises(kin.UnreachableError):
        kin.ik(1.0, 0.0, D[0], T[0], 1)


def test_folded_arm_at_its_base(tmp_path):
    """L1 = L2 folded back onto the base: q1 is arbitrary (atan2(0, 0)), the pose still holds."""
    kin = import_file(generate(tmp_path, "fold", [1.0, 1.0]) / "kinematics.py", "fold_kinematics")
    z = np.zeros(2)
    for branch in (1, -1):
        q = kin.ik(0.0, 0.0, z, z, branch)
        assert np.isfinite(q).all() and abs(abs(q[1]) - np.pi) < 1e-7
        assert pose_error(kin, q, z, z, 0.0, 0.0, 0.0) <= 1e-9


def test_agrees_with_the_thesis_half_angle_form(arms):
    """Thesis eqs. (4.15)-(4.16), re-signed to conventions.md (dth clockwise): with
    K5 = 2(L1 L2 + D1 D2), K6 = 2(L1 D2 - L2 D1), K7 = |wrist|^2 - L1^2 - L2^2 - D1^2 - D2^2,
    q2 = 2 atan2(K6 +- sqrt(K5^2 + K6^2 - K7^2), K5 + K7) + dth1. Both branches, as a set."""
    rng = np.random.default_rng(12)
    for kin in arms.values():
        n = kin.N_LINKS
        L = np.asarray(kin.LENGTHS)
        q = rng.uniform(-np.pi, np.pi, (5000, n))
        D, T = rng.uniform(-.1, .1, (5000, n)) * L, rng.uniform(-.2, .2, (5000, n))
        x, y, phi = kin.fk(q, D, T)
        wx, wy = x, y
        if n == 3:
            a3 = phi + T[:, 2]                      # root angle of link 3
            wx = x - L[2] * np.cos(a3) - D[:, 2] * np.sin(a3)
            wy = y - L[2] * np.sin(a3) + D[:, 2] * np.cos(a3)
        K5 = 2 * (L[0] * L[1] + D[:, 0] * D[:, 1])
        K6 = 2 * (L[0] * D[:, 1] - L[1] * D[:, 0])
        K7 = wx**2 + wy**2 - L[0]**2 - L[1]**2 - D[:, 0]**2 - D[:, 1]**2
        root = np.sqrt(np.maximum(K5**2 + K6**2 - K7**2, 0))
        thesis = np.sort(np.stack(
            [wrap(2 * np.arctan2(K6 + s * root, K5 + K7) + T[:, 0]) for s in (1, -1)], -1), -1)
        ours = np.sort(np.stack([kin.ik(*ik_args(kin, x, y, phi), D, T, b)[:, 1] for b in (1, -1)],
                                -1), -1)
        ok = np.abs(K5 + K7) > 1e-3 * K5               # the half-angle form's own singularity
        np.testing.assert_allclose(wrap(ours - thesis)[ok], 0, atol=1e-7)
        assert ok.mean() > 0.95


# ------------------------------------------------------------------ redundant arms (4-6 links)



@pytest.fixture(scope="module")
def chains(tmp_path_factory):
    """The committed 4- and 6-link arms and a generated 5-link chain (20 down to 10 in)."""
    kins = {name: committed_kinematics(name) for name in REDUNDANT}
    lengths = [20.0, 17.5, 15.0, 12.5, 10.0]
    kins["chain5"] = import_file(generate(tmp_path_factory.mktemp("chain5"), "chain5", lengths)
                                 / "kinematics.py", "chain5_kinematics")
    return kins


def redundant_rates(kin, rng, m=N_REDUNDANT):
    """IKFast-style rates per seed kind: success, wrong (status OK but FK misses), no-solution
    (on a reachable target), missing-solution (from its own joint angles as the seed, the
    sampled solution is not the one returned)."""
    q, D, T, (x, y, phi), edge = chain_targets(kin, rng, m)
    out, worst = {}, 0.0
    for label, seed in redundant_seeds(q, rng).items():
        qs, status = kin.ik_batch(x, y, phi, D, T, seed)
        ok = status == kin.STATUS_OK
        err = pose_error(kin, qs, D, T, x, y, phi)
        good = ok & (err <= ROUNDTRIP_TOL)
        worst = max(worst, float(np.max(err[ok])) if ok.any() else 0.0)
        r = {"success": good.mean(), "wrong": (ok & ~good).mean(), "no-solution": (~ok).mean()}
        if label == "own":
            inner = np.ones(len(q), bool)
            inner[edge] = False
            same = np.max(np.abs(wrap(qs - q)), axis=-1) <= FOUND_TOL
            r["missing-solution"] = float(np.mean(~same[inner]))
        out[label] = r
    return out, worst, len(q)


@pytest.mark.parametrize("name", ["chain4", "chain5", "chain6"])
def test_redundant_rates(chains, name):
    """>= 10^4 reachable targets per arm, every seed kind: 100 % success, 0 wrong, worst
    |FK(IK(x)) - x| <= 1e-9 (run with -k rates -s for the table)."""
    kin = chains[name]
    rates, worst, m = redundant_rates(kin, np.random.default_rng(kin.N_LINKS))
    for label, r in rates.items():
        print(f"\nIK rates {name} ({kin.N_LINKS} links, {m} targets, {label} seeds): "
              + ", ".join(f"{k} {100 * v:.4f} %" for k, v in r.items()))
        assert r["success"] == 1.0 and r["wrong"] == 0.0, (label, r)
    print(f"worst |FK(IK(x)) - x| = {worst:.2e}")
    assert worst <= ROUNDTRIP_TOL
    # from its own joints the IK gives them back, except where a free link sits in the margin
    # kept off a singular arc end (then another, equally exact, solution)
    assert rates["own"]["missing-solution"] < 0.02


def test_redundant_unreachable_is_the_wrist_annulus(chains):
    """UNREACHABLE exactly outside the annulus of the wrist (root of the last link): decided
    here independently, from the link vectors, for targets just inside and just outside both
    of its circles (an arm with one long link has a hole)."""
    rng = np.random.default_rng(31)
    for kin in list(chains.values()):
        n = kin.N_LINKS
        L = np.asarray(kin.LENGTHS)
        D = np.full(n, CHAIN_D)
        T = np.full(n, CHAIN_T)
        rho = np.hypot(L[:-1], D[:-1])
        outer, inner = rho.sum(), max(0.0, 2 * rho.max() - rho.sum())
        a = rng.uniform(-np.pi, np.pi, 400)          # wrist direction
        phi = rng.uniform(-np.pi, np.pi, 400)
        tool = phi + T[-1]
        for radius, reachable in ((outer * (1 - 1e-7), True), (outer * (1 + 1e-6), False),
                                  (0.5 * outer, True)):
            wx, wy = radius * np.cos(a), radius * np.sin(a)
            x = wx + L[-1] * np.cos(tool) + D[-1] * np.sin(tool)
            y = wy + L[-1] * np.sin(tool) - D[-1] * np.cos(tool)
            qs, status = kin.ik_batch(x, y, phi, D, T)
            assert np.all((status == kin.STATUS_OK) == reachable), (radius, np.unique(status))
            if reachable:
                assert np.max(pose_error(kin, qs, D, T, x, y, phi)) <= ROUNDTRIP_TOL
        with pytest.raises(kin.UnreachableError, match="unreachable"):
            kin.ik(3 * outer, 0.0, 0.0, D, T)
        assert inner == 0.0
    # a hole: first link longer than the others together
    lengths = [40.0, 10.0, 8.0, 6.0]
    hole = import_file(generate(Path(tempfile.mkdtemp()), "hole4", lengths) / "kinematics.py", "hole4_k")
    z = np.zeros(4)
    r_in = 40.0 - 18.0
    for radius, reachable in ((r_in * (1 - 1e-6), False), (r_in * (1 + 1e-7), True), (0.0, False)):
        x = radius + lengths[-1]
        q, status = hole.ik_batch(x, 0.0, 0.0, z, z)
        assert (status == hole.STATUS_OK) == reachable, (radius, status)
        if reachable:
            assert pose_error(hole, q, z, z, x, 0.0, 0.0) <= ROUNDTRIP_TOL


def test_redundant_seed_branch_and_criterion(chains):
    """The default seed is zeros; branch fixes the tail's elbow; the nearest solution is nearer
    the seed than the sampled one on average (least change), and 'manipulable' has a det(J J^T)
    no smaller than the nearest solution's."""
    rng = np.random.default_rng(32)
    for kin in chains.values():
        n = kin.N_LINKS
        q = rng.uniform(-2, 2, (500, n))
        D, T = np.full(n, CHAIN_D), np.full(n, CHAIN_T)
        x, y, phi = kin.fk(q, D, T)
        np.testing.assert_array_equal(kin.ik(x, y, phi, D, T), kin.ik(x, y, phi, D, T, np.zeros(n)))
        seed = q + rng.normal(0, 0.1, q.shape)
        near = kin.ik(x, y, phi, D, T, seed)
        change = np.linalg.norm(wrap(near - seed), axis=-1).mean()
        assert change <= np.linalg.norm(wrap(q - seed), axis=-1).mean()
        for branch in (1, -1):
            qb = kin.ik(x, y, phi, D, T, seed, branch)
            assert np.max(pose_error(kin, qb, D, T, x, y, phi)) <= ROUNDTRIP_TOL
            # zero deflections: branch +1 is q_{n-1} >= 0
            z = np.zeros(n)
            x0, y0, p0 = kin.fk(q, z, z)
            q0 = kin.ik(x0, y0, p0, z, z, seed, branch)
            assert np.all(branch * q0[:, -2] >= -1e-12)
        man = kin.ik(x, y, phi, D, T, seed, criterion="manipulable")
        assert np.max(pose_error(kin, man, D, T, x, y, phi)) <= ROUNDTRIP_TOL
        assert np.all(kin.manipulability(man, D, T) >= kin.manipulability(near, D, T) * (1 - 1e-9))
        with pytest.raises(ValueError, match="branch"):
            kin.ik(x[0], y[0], phi[0], D, T, None, 2)
        with pytest.raises(ValueError, match="criterion"):
            kin.ik(x[0], y[0], phi[0], D, T, None, 0, "fastest")
        with pytest.raises(kin.NonFiniteInputError):
            kin.ik(x[0], y[0], phi[0], D, T, np.full(n, np.nan))


def test_redundant_ik_is_the_three_link_closed_form_on_the_tail(chains):
    """With the free joints held where the seed has them (its own solution), the last three
    joints are what the committed 3-link closed form (feng3's derivation) gives for the tail."""
    kin = chains["chain4"]
    rng = np.random.default_rng(33)
    q = rng.uniform(-2, 2, (300, 4))
    q[:, 2] = rng.uniform(0.3, 2.5, 300) * rng.choice([-1, 1], 300)     # tail elbow off straight
    D, T = np.full(4, CHAIN_D), np.full(4, CHAIN_T)
    x, y, phi = kin.fk(q, D, T)
    out = kin.ik(x, y, phi, D, T, q)
    kept = np.max(np.abs(wrap(out[:, :1] - q[:, :1])), axis=-1) < 1e-12
    assert kept.mean() > 0.9
    np.testing.assert_allclose(wrap(out[kept] - q[kept]), 0, atol=1e-9)
