"""A small `flexarm prove`: concealed effects come back, null recordings stay empty. The full
run (>= 200 cases, `make prove`) is reported, not tested; this one keeps the suite quick."""

import numpy as np
import pytest

from tests.support import REPO, cli, imported_names
from flexarm.diagnose.proofs import generate as G
from flexarm.diagnose.proofs import prove as P

ROOT = REPO


def test_generator_does_not_use_the_diagnosis():
    """Non-circular: effects go in as the plant's physics, never through the effect library."""
    imported = imported_names(ROOT / "diagnose" / "proofs" / "generate.py")
    ours = {m for m in imported if m.startswith("flexarm")}
    assert ours, imported
    # The plant, the arm-file reader and the declared vocabulary only: nothing of the diagnosis.
    assert not any(m.startswith("flexarm.diagnose") for m in ours), ours
    assert all(m.startswith(("flexarm.sim.plant", "flexarm.derive.armfile", "flexarm.vocabulary")) for m in ours), ours


def test_cases_are_reproducible_and_realistic():
    a = G.make_case(3, 7, "joint_backlash")
    b = G.make_case(3, 7, "joint_backlash")
    assert a.csv == b.csv and a.truth == b.truth
    assert 40 <= a.n_poses <= 120
    rows = [l.split(",") for l in a.csv.splitlines() if l and not l.startswith("#")]
    header, data = rows[0], np.array(rows[1:], dtype=float)
    # Encoder resolution 0.01 deg, several payloads.
    q = data[:, [header.index(f"q{i}") for i in range(1, 4 if a.arm_name == "feng3" else 3)]]
    assert np.allclose(q * 100, np.round(q * 100))
    assert len(set(data[:, header.index("payload")])) >= 3


def test_backlash_cases_have_both_torque_signs():
    from flexarm.sim.plant import Plant
    arms = G.arms()
    for k in range(4):
        case = G.make_case(k, 11, "joint_backlash", arm_set=arms)
        arm = arms[case.arm_name]
        rows = [l.split(",") for l in case.csv.splitlines() if l and not l.startswith("#")]
        header, data = rows[0], np.array(rows[1:], dtype=float)
        q = np.radians(data[:, [header.index(f"q{i + 1}") for i in range(len(arm.links))]])
        tau = Plant(arm).solve(q, data[:, header.index("payload")]).tau[:, case.truth.joint - 1]
        assert min(np.mean(tau > 0), np.mean(tau < 0)) > 0.25


def test_small_prove_meets_the_acceptance_rates():
    cases = P.plan(16, 8, 2, 2, 2)
    results = P.run_all(2024, cases, jobs=1, progress=False)
    summary = P.summarise(results)
    tot = summary["total"]
    assert tot["concealed"] == 16 and tot["null"] == 8
    assert tot["recovery"] >= P.ACCEPT_RECOVERY
    assert tot["size_rate"] >= P.ACCEPT_RECOVERY
    assert tot["false_discoveries"] == 0
    assert tot["corrupted_wrong"] == 0
    assert tot["pairs_both_found"] == 2
    assert tot["aliased_named"] == 2
    # Nothing confident beyond the concealed effects (issue 16: at most 2 % of 16 is none).
    beyond = summary["beyond_truth"]
    assert all(b["confident"] == 0 for b in beyond.values()), beyond


def test_prove_bad_arguments_exit_2():
    out = cli(["prove", "--cases", "-1"])
    assert out.returncode == 2 and "--cases" in out.stderr and out.stdout == ""
