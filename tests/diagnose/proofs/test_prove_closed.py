"""The closed-loop proof: a recording's diagnosis reaches the compensated pose. One case per kind
of outcome (an effect the improved controller removes, a truth no controller has at run time, a
null), the table's counting on made-up results, and a small `prove --closed-loop` run. The full
run is reported (docs, the issue note), not tested."""
import json
import math

import numpy as np
import pytest

from flexarm import tolerances as tol
from flexarm.diagnose.proofs import generate as G
from flexarm.diagnose.proofs import generate_open as GO
from flexarm.diagnose.proofs import prove_closed as C
from flexarm.runtime.controller import pose_error
from flexarm.runtime.kinematics import load
from flexarm.sim.derived import folder_of
from tests.support import cli

SEED = 1993
T = 5e-5         # a loop tolerance, for made-up results


@pytest.fixture(scope="module")
def offset_case():
    return C.run_case(SEED, 0, "named", ("joint_offset",))


def test_plan_covers_every_family_once_per_round():
    cases = C.plan(1, 2, 3)
    kinds = [k for _, k, _ in cases]
    assert kinds.count("named") == len(G.EFFECTS) and kinds.count("open") == len(GO.ALL_FAMILIES)
    assert kinds.count("pair") == 2 and kinds.count("null") == 2 and kinds.count("open null") == 1
    assert {w[0] for _, k, w in cases if k == "named"} == set(G.EFFECTS)
    assert all(len(w) == 2 and w[0] != w[1] for _, k, w in cases if k == "pair")
    # one generator's indices never repeat: every case is its own recording
    named = [i for i, k, _ in cases if k in ("named", "pair", "null")]
    opened = [i for i, k, _ in cases if k in ("open", "open null")]
    assert len(set(named)) == len(named) and len(set(opened)) == len(opened)


def test_targets_spread_over_the_workspace_with_payloads(offset_case):
    r = offset_case
    assert r["targets"] == C.CLOSED_TARGETS >= 20
    q = np.degrees(np.array(r["nominal"]["q"]))
    lo, hi = np.array(G.RANGES[q.shape[1]]).T
    # a Latin hypercube over the joint ranges: every joint's range covered from end to end
    span = (q.max(axis=0) - q.min(axis=0)) / (hi - lo)
    assert np.all(span > 0.8), span
    assert len(set(r["payloads"])) >= 3


def test_improved_controller_removes_a_concealed_joint_offset(offset_case):
    r = offset_case
    (truth,), (found,) = r["truths"], r["findings"]
    assert (found["effect"], found["joint"]) == (truth["effect"], truth["joint"])
    # Independent of the controllers: what the offset alone moves the tool by at the nominal
    # controller's final commands (rigid kinematics, the same deflections on both sides)
    kin = load(folder_of(G.arms()["feng3"].source_bytes))
    j = truth["joint"] - 1
    moved = []
    for q in r["nominal"]["q"]:
        q = np.array(q)
        z = np.zeros_like(q)
        dq = np.zeros_like(q)
        dq[j] = math.radians(truth["value"])
        moved.append(pose_error(kin.fk(q + dq, z, z), kin.fk(q, z, z), True, sum(kin.lengths)))
    ratio = np.array(r["nominal"]["errors"]) / np.array(moved)
    assert np.all(np.abs(ratio - 1) < 0.1), ratio
    # the improved controller leaves about the part of the offset the fit missed
    missed = abs(found["value"] - truth["value"]) / abs(truth["value"])
    assert r["tolerance"] == pytest.approx(tol.POSE_TOLERANCE_REL * sum(kin.lengths))
    assert r["improved"]["rms"] <= (missed + 0.02) * r["nominal"]["rms"] + r["tolerance"]
    assert r["share_removed"] >= C.ACCEPT_SHARE
    assert r["true"]["within_tolerance"] == r["targets"]
    assert r["true"]["status"] == {"CONVERGED": r["targets"]}
    # the truth's own structure refitted: the same effect at the same place, about the same size
    (refit,) = r["refit_entries"]
    assert (refit["effect"], refit["joint"]) == (truth["effect"], truth["joint"])
    assert refit["value"] == pytest.approx(truth["value"], rel=0.05)
    assert r["share_refit"] >= C.ACCEPT_SHARE


@pytest.mark.parametrize("index, family", [(3, "encoder_scale"), (8, "transmission_error"), (2, "nonlinear_stiffness")])
def test_the_refit_reference_is_the_truths_own_form(index, family):
    """The refit column fits the concealed term's own form (the dictionary group of its variable
    and harmonic) on the recording: evaluated over the recording's angles and torques it is the
    truth's function up to the fit's precision, whatever the search chose."""
    from flexarm.diagnose.model import RecordingModel
    from flexarm.diagnose.recording import parse_recording
    rec = C.case_recording(1993, index, "open", family, 1.0)
    arm = rec["arm"]
    parsed = parse_recording(rec["csv"], arm, path="x.csv")
    (truth,) = rec["truth_entries"]
    (refit,) = C.refit_truth(arm, parsed, rec["truth_entries"])
    assert {k: refit.get(k) for k in ("effect", "joint", "quantity")} == {k: truth.get(k) for k in ("effect", "joint", "quantity")}
    model = RecordingModel(arm, parsed)
    tau = model.state(model.base).tau
    values = {**{f"q{j + 1}": np.degrees(parsed.q[:, j]) for j in range(model.n)},
              **{f"tau{j + 1}": tau[:, j] for j in range(model.n)}}
    # both through the arm file's whitelist parser of terms, as the plant reads them
    f_true, f_refit = (_term_values(t["expression"], values) for t in (truth, refit))
    rel = float(np.sqrt(np.mean((f_refit - f_true) ** 2)) / np.sqrt(np.mean(f_true ** 2)))
    assert rel < 0.35, (truth["expression"], refit["expression"], rel)


def test_a_drift_in_the_recording_order_is_counted_apart():
    r = C.run_case(SEED, 5, "open", "drift")
    assert r["runtime_unusable"] == ["sample"]
    # derive left the fitted drift out of the improved controller, and said why
    assert any("sample" in (t.get("expression") or "") and "sample" in t["reason"] for t in r["improved_left_out"]), \
        r["improved_left_out"]
    # the plant at run time sits anywhere the recording went: no controller knows where
    assert r["true"]["rms"] > 10 * r["tolerance"]
    s = C.summarise([r])
    assert s["total"]["counted"] == 0 and s["total"]["runtime_unusable"] == 1 and s["total"]["usable"] == 0


def test_a_null_without_findings_runs_the_nominal_controller():
    r = C.run_case(SEED, 120, "open null", None)
    assert not r["truths"]
    if not r["findings"]:       # the improved file then is the arm file: the same derivation
        assert r["improved"]["errors"] == r["nominal"]["errors"] == r["true"]["errors"]
    assert r["improved"]["rms"] <= r["nominal"]["rms"] + r["tolerance"]
    assert r["true"]["within_tolerance"] == r["targets"]


def _made_up(kind, nominal, improved, true_ok=True, unusable=()):
    loop = (lambda rms, ok: {"rms": rms, "errors": [rms] * 3, "within_tolerance": 3 if ok else 0})
    fam = {"named": "joint_offset", "open": "drift" if unusable else "thermal_expansion"}.get(kind, kind)
    return {"kind": kind, "family": fam, "nominal": loop(nominal, nominal <= T), "tolerance": T,
            "improved": loop(improved, improved <= T), "true": loop(T / 10, true_ok),
            "refit": loop(improved, improved <= T), "share_refit": C.share_removed(nominal, improved, T),
            "share_removed": C.share_removed(nominal, improved, T), "runtime_unusable": list(unusable),
            "nothing_left": nominal <= C.CLOSED_NOTHING_LEFT * T, "improved_left_out": [],
            "targets": 3, "seconds": 1.0, "seconds_derive": 0.5}


def test_the_table_counts_shares_nulls_and_run_time_truths_apart():
    good = [_made_up("named", 100 * T, 2 * T) for _ in range(9)]           # 99 % of the excess removed
    bad = _made_up("open", 100 * T, 60 * T)                                 # 40 %
    drift = _made_up("open", 100 * T, 100 * T, true_ok=False, unusable=("sample",))
    tiny = _made_up("named", 1.5 * T, 1.4 * T)                              # nothing to remove
    null = _made_up("null", 0.5 * T, 0.9 * T)
    s = C.summarise(good + [bad, drift, tiny, null])
    tot = s["total"]
    assert tot["counted"] == 10 and tot["share_ok"] == 9 and tot["share_ok_rate"] == 0.9
    assert tot["median_share"] == pytest.approx(1 - 1 / 99)
    assert tot["runtime_unusable"] == 1 and tot["nothing_left"] == 1
    assert (tot["quiet"], tot["quiet_no_worse"]) == (2, 2) and (tot["usable"], tot["true_reaches"]) == (12, 12)
    assert tot["accepted"]
    text = C.table(s)
    assert text.splitlines()[-1] == "ACCEPTED" and "thermal_expansion" in text and "drift" in text
    # a null the improved controller makes worse by more than the tolerance fails the proof
    worse = C.summarise(good + [_made_up("null", 0.5 * T, 2.0 * T)])
    assert not worse["total"]["accepted"] and C.table(worse).splitlines()[-1] == "NOT ACCEPTED"
    assert C.share_removed(0.5 * T, 0.1 * T, T) is None and C.share_removed(10 * T, 0.5 * T, T) == 1.0
    assert C.share_removed(10 * T, math.nan, T) == 0.0


def test_small_closed_prove_from_the_command_line(tmp_path):
    out = tmp_path / "closed.json"
    run = cli(["prove", "--closed-loop", "--per-family", "0", "--pairs", "0", "--nulls", "1", "--jobs", "1",
               "--quiet", "--json", out], timeout=600)
    assert run.returncode in (0, 1), run.stderr
    lines = run.stdout.splitlines()
    assert lines[-2] == "NOT ACCEPTED"        # nothing concealed: nothing shows the loop closes
    assert lines[-1].startswith("wall time") and "seed 1993, 1 job(s)" in lines[-1]
    data = json.loads(out.read_text())
    (case,) = data["cases"]
    assert case["kind"] == "null" and set(data["summary"]["per_family"]) == {"null"}
    assert {"nominal", "improved", "true"} <= set(case) and len(case["nominal"]["errors"]) == C.CLOSED_TARGETS
    # calibration recordings: the factor and the length are in the table and the case
    assert case["poses_scale"] == C.CLOSED_POSES_SCALE == 4
    assert any(line.startswith(f"recordings: 4 x the poses the other proofs draw (median {case['poses']} poses")
               for line in lines), lines


@pytest.mark.parametrize("generator, index, what", [("named", 0, ("joint_offset",)), ("named", 216, ()),
                                                     ("open", 3, "encoder_scale"), ("open", 120, None)])
def test_calibration_recordings_are_the_same_case_with_four_times_the_poses(generator, index, what):
    """The closed loop's recordings (ADR 0018): the same arm, strains and columns as the other
    proofs' case, four times the drawn number of poses (less those the plant does not solve)."""
    if generator == "named":
        one, four = (G.make_case(index, SEED, what, poses_scale=k) for k in (1, 4))
        (n1, n4), same = (one.n_poses, four.n_poses), (one.arm_name, one.strains) == (four.arm_name, four.strains)
        lo, hi = G.POSES
    else:
        one, four = (GO.make_case(index, SEED, what, poses_scale=k) for k in (1, 4))
        (n1, n4) = (one.a.n_poses, four.a.n_poses)
        same = (one.arm_name, one.strains, one.columns) == (four.arm_name, four.strains, four.columns)
        lo, hi = 40, 120
    assert same and lo <= n1 <= hi and 4 * lo * 0.95 <= n4 <= 4 * hi
    assert abs(n4 - 4 * n1) <= 0.05 * 4 * n1, (n1, n4)


def test_closed_prove_bad_arguments_exit_2():
    for args in (["--closed-loop", "--open-world"], ["--closed-loop", "--per-family", "-1"],
                 ["--closed-loop", "--poses-scale", "0"], ["--poses-scale", "2"]):
        out = cli(["prove", *args])
        assert out.returncode == 2 and out.stdout == "" and "Traceback" not in out.stderr, out.stderr


def test_a_gauge_term_centred_on_a_column_reaches_the_controller_once():
    """The constant of a centred temperature term is folded into its expression; it is not also a
    finding of its own (which --improved wrote and the controller applied twice: 37 % removed)."""
    r = C.run_case(SEED, 6, "open", "gauge_thermal_drift")
    at = [f for f in r["findings"] if f.get("quantity") == "gauge"]
    assert len(at) == 1 and "temperature" in at[0]["expression"], r["findings"]
    assert r["share_removed"] >= C.ACCEPT_SHARE


def _term_values(text, values):
    import sympy as sp
    from flexarm.derive.expr import parse_term, term_symbol
    expr = parse_term(text, sorted(values))
    used = sorted(str(v) for v in expr.free_symbols)
    return sp.lambdify([term_symbol(v) for v in used], expr, "numpy")(*(values[v] for v in used))
