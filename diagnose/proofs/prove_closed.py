"""`flexarm prove --closed-loop`: what the diagnosis finds, measured where it matters, at the
end-effector after compensation.

Each case is a recording with physics concealed (flexarm.diagnose.proofs.generate for the named effects,
one or two at once, flexarm.diagnose.proofs.generate_open for physics outside the vocabulary; nulls from
both), run through the whole route a user takes:

    recording (CSV text) -> diagnose -> --improved arm file -> flexarm derive (a temporary folder)
    -> Controller.from_generated(folder) -> the compensation loop (Fig. 13) on the TRUE plant

over CLOSED_TARGETS targets spread over the workspace (a Latin hypercube over the joint ranges
of the recordings, each target with a payload of the recordings and, where the arm has recording
columns such as `temperature`, values of them: the controller gets them as inputs, the plant
uses them). The same targets are run by four controllers, each derived the same way:

    nominal    the arm file the recording was diagnosed with (what the user had)
    improved   the --improved arm file the diagnosis wrote
    true       the arm file with the concealed physics (what the plant is)
    refit      the concealed physics' own structure fitted on the same recording (refit_truth):
               what the recording resolves when the structure is known, so that a miss of the
               improved controller reads as the search's (refit removes more) or as the
               recording's (refit removes no more)

and the number that counts is the pose error (eq. 5.1, the orientation as the arc it sweeps at the
reach) of the pose the plant reaches, RMS over the targets, in the arm's length unit. The share removed is 1 - improved / nominal of that error beyond the loop's tolerance
(POSE_TOLERANCE_REL of the reach; the loop stops there: below it nothing is left to remove). Counted apart:
- a truth that no controller can use at run time (a drift in the recording order, `sample`):
  the plant at run time sits anywhere the recording went, derive leaves such a term out;
- cases whose nominal error is already within CLOSED_NOTHING_LEFT tolerances: nothing to remove;
  they are checked as nulls are (the improved controller no worse than the nominal one).

Run-time sensing is exact (no encoder quantisation or gauge noise): the loop's tolerance is what
the controllers are measured against, and noise would hide it. Fixed seeds: the same table every
run. The recordings are calibration recordings: the cases of `flexarm prove` and `flexarm prove
--open-world` for the same seed and index, drawn with CLOSED_POSES_SCALE times as many poses (the
later draws, sizes and places, then differ). With the other proofs' lengths (`--poses-scale 1`)
31-32 of 36 cases reach 90 % (seeds 1993, 7, 2027): sizes known to 7 % (seed 1993: the refit of
the truth's own structure misses as often) and named effects standing in for a term that a short
recording cannot tell apart (seeds 7 and 2027: the refit reaches 36 and 35 of 36) (ADR 0018).
"""
from __future__ import annotations

import functools
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from flexarm import tolerances as tol
from flexarm.diagnose.proofs import generate as G
from flexarm.diagnose.proofs import generate_open as GO
from flexarm.sim.derived import folder_of

CLOSED_TARGETS = 24              # targets per case (the issue asks for 20 or more)
CLOSED_POSES_SCALE = 4           # recordings this many times as long as the other proofs' draws (ADR 0018)
ACCEPT_MEDIAN_SHARE = 0.95       # median share of the nominal error removed, concealed cases
ACCEPT_SHARE = 0.90              # ... and at least this share removed ...
ACCEPT_SHARE_CASES = 0.90        # ... in at least this share of the concealed cases
CLOSED_NOTHING_LEFT = 2.0        # nominal error RMS within this many tolerances: nothing to remove
RUNTIME_ONLY_RECORDING = ("sample",)   # term variables no controller has at run time
KINDS = ("named", "pair", "open", "null", "open null")
COLUMN_RANGES = {"temperature": GO.TEMPERATURES, "humidity": (25.0, 75.0)}

@functools.cache
def arm_set() -> dict:
    """The proof's arms, loaded once per process (workers inherit them; `arm_set.cache_clear()`
    forgets them)."""
    return {"named": G.arms(), "open": GO.arms()}


def plan(per_family: int, n_pairs: int, n_null: int):
    """(index, kind, what) of every case: `per_family` cases of every named effect and of every
    open-world family, `n_pairs` with two named effects, `n_null` nulls (half from each generator).
    Indices are those of `flexarm prove`'s and `--open-world`'s plans (at their default counts)
    for the same kind: with `poses_scale` 1 a case diagnoses a recording those proofs diagnose too."""
    E, F = G.EFFECTS, tuple(GO.FAMILIES)
    from flexarm.diagnose.proofs import prove as P
    from flexarm.diagnose.proofs import prove_open as PO
    # the other proofs' default counts place their pairs and nulls after their singles
    singles, nulls, corrupted, open_per_family = 216, 60, 20, 15
    out = [(i, "named", (E[i % len(E)],)) for i in range(per_family * len(E))]
    out += [(i, "pair", effects) for i, kind, effects, _ in P.plan(singles, nulls, corrupted, n_pairs)
            if kind == "pair"]
    out += [(i, "open", fam) for i, fam, _ in PO.plan(per_family, 0, F)]
    # issue 22's families (history, absolute orientation): their first cases of --open-world
    open_nulls, R = 40, tuple(GO.ROUND_TWO)
    out += [(open_per_family * len(F) + open_nulls + k * len(R) + i, "open", fam)
            for k in range(per_family) for i, fam in enumerate(R)]
    out += [(singles + k, "null", ()) for k in range((n_null + 1) // 2)]
    base = max(per_family, open_per_family) * len(F)
    out += [(base + k, "open null", None) for k in range(n_null // 2)]
    return out


# ----------------------------------------------------------------------------- one case

def run_case(seed: int, index: int, kind: str, what, size_scale: float = 1.0, poses_scale: int | None = None) -> dict:
    from flexarm.diagnose.diagnosis import diagnose
    from flexarm.diagnose.improved import write_improved
    from flexarm.diagnose.recording import parse_recording
    from flexarm.derive.armfile import load_arm
    t0 = time.perf_counter()
    poses_scale = CLOSED_POSES_SCALE if poses_scale is None else int(poses_scale)
    rec = case_recording(seed, index, kind, what, size_scale, poses_scale)
    arm = rec["arm"]
    parsed = parse_recording(rec["csv"], arm, path=f"closed-{index}.csv")
    res = diagnose(arm, parsed)
    t_diag = time.perf_counter() - t0
    refit = refit_truth(arm, parsed, rec["truth_entries"]) if rec["truth_entries"] else []
    with tempfile.TemporaryDirectory(prefix="flexarm-closed-") as tmp:
        tmp = Path(tmp)
        write_improved(arm, res, tmp / "improved.yaml")
        true_path = tmp / "true.yaml"
        true_path.write_text(_with_effects_yaml(arm, rec["truth_entries"]))
        truth = load_arm(true_path)
        t1 = time.perf_counter()
        folders = {"nominal": folder_of(arm.source_bytes),
                   "improved": folder_of((tmp / "improved.yaml").read_bytes()),
                   "true": folder_of(true_path.read_bytes()),
                   "refit": folder_of(_with_effects_yaml(arm, refit).encode())}
        t_derive = time.perf_counter() - t1
        from flexarm.sim.plant import Plant
        plant = Plant(truth)
        targets, payloads, inputs = _targets(np.random.default_rng([seed, index, 20]), arm, rec)
        reach = float(sum(arm.lengths))
        tolerance = tol.POSE_TOLERANCE_REL * reach        # the loop's, as the nominal controller's
        loops = {name: _loop(folder, plant, targets, payloads, inputs, tolerance, reach)
                 for name, folder in folders.items()}
    unusable = [v for v in rec["variables"] if v in RUNTIME_ONLY_RECORDING]
    from flexarm.runtime.params import load as load_params
    left_out = list((load_params(folders["improved"]).effects or {}).get("left_out", ()))
    out = {"index": index, "kind": kind, "family": _family(kind, what), "arm": rec["arm_name"],
           "target_poses": targets.tolist(), "payloads": payloads.tolist(), "inputs": inputs,
           "truths": rec["truth_entries"], "columns": list(rec["columns"]), "poses": rec["poses"],
           "poses_scale": poses_scale,
           "findings": [_finding(f.as_json()) for f in res.findings], "explained": bool(res.explained),
           "runtime_unusable": unusable, "improved_left_out": left_out,
           "targets": len(targets), **{name: loop for name, loop in loops.items()},
           "seconds": time.perf_counter() - t0, "seconds_diagnose": t_diag, "seconds_derive": t_derive}
    out["tolerance"] = tolerance
    out["refit_entries"] = refit
    for key, name in (("share_removed", "improved"), ("share_refit", "refit")):
        out[key] = share_removed(loops["nominal"]["rms"], loops[name]["rms"], tolerance)
        if out[key] is not None and loops[name]["lost"] > loops["nominal"]["lost"]:
            out[key] = 0.0      # targets the controller loses: it failed there
    # nothing to remove: within a few tolerances (or, not finite, nothing the nominal controller reached)
    out["nothing_left"] = not bool(loops["nominal"]["rms"] > CLOSED_NOTHING_LEFT * tolerance)
    return out


def _family(kind, what) -> str:
    if kind == "named":
        return what[0]
    if kind == "pair":
        return "pair"
    if kind == "open":
        return what
    return kind


def case_recording(seed, index, kind, what, size_scale, poses_scale=1) -> dict:
    """The recording of the case and what the plant hides, as arm-file `effects:` entries."""
    arms = arm_set()
    if kind in ("named", "pair", "null"):
        case = G.make_case(index, seed, what or (), arm_set=arms["named"], size_scale=size_scale,
                           poses_scale=poses_scale)
        arm = arms["named"][case.arm_name]
        entries = [{"effect": e.effect, **{k: getattr(e, k) for k in ("joint", "link", "gauge") if getattr(e, k)},
                    "value": float(e.value)} for e in case.truths]
        variables = sorted({v for e in case.truths for v in _named_depends(e, len(arm.links))})
        return {"arm": arm, "arm_name": case.arm_name, "csv": case.csv, "poses": case.n_poses,
                "columns": (), "truth_entries": entries, "variables": variables,
                "recorded_payloads": sorted(set(_column(case.csv, "payload")))}
    case = GO.make_case(index, seed, what, arm_set=arms["open"], size_scale=size_scale,
                        poses_scale=poses_scale)
    arm = arms["open"][case.arm_name]
    cols = {c: _column(case.a.csv, c) for c in case.columns}
    return {"arm": arm, "arm_name": case.arm_name, "csv": case.a.csv, "poses": case.a.n_poses,
            "columns": case.columns, "truth_entries": [case.term] if case.term else [],
            "variables": [case.variable] if case.variable else [],
            "column_ranges": {c: (float(np.min(v)), float(np.max(v))) for c, v in cols.items()},
            "recorded_payloads": sorted(set(_column(case.a.csv, "payload")))}


# ----------------------------------------------------------------------------- the refit reference

def refit_truth(arm, parsed, truths) -> list[dict]:
    """The concealed physics' own structure fitted on the recording: the arm-file entries of the
    best a diagnosis could write from this recording if it knew what was concealed and where
    (the truth's named effects, or the dictionary group of the truth's term, with the named
    constant at its place when the term's variable is centred). It tells a miss of the search
    (a wrong structure) from what the recording cannot resolve (the truth's own fit is off)."""
    from flexarm.diagnose import dictionary as DI
    from flexarm.diagnose.effects import Candidate
    from flexarm.diagnose.fitting import Fitter
    from flexarm.diagnose.model import RecordingModel
    from flexarm.diagnose.dictionary import signed_sum
    from flexarm.vocabulary import Place
    model = RecordingModel(arm, parsed)
    named, groups = [], []
    for t in truths:
        place = Place.of(t).as_dict()
        if "expression" not in t:
            named.append(Candidate(t["effect"], **place))
            continue
        group, const = _truth_group(t)
        groups.append((t, group))
        if const:
            named.append(Candidate(const, **place))
        elif t["quantity"] == "gauge" and group != "1":
            groups.append((t, "1"))
    fitter = Fitter(model, named)
    tau = model.state(model.base).tau
    index = {(bs[0].quantity, tuple(i + 1 for i in bs[0].index), bs[0].group): bs for _, bs in DI.build(model, tau)}
    parts = []
    for t, group in groups:
        where = tuple(Place.of(t).as_dict().values())
        bases = index.get((t["quantity"], where, group), [])
        DI.linear_columns(fitter, bases, tau)
        parts.append((t, bases))
    cands = [c for c in named if c in fitter.cands] + [b.candidate() for _, bs in parts for b in bs]
    fit = fitter.fit(cands, 1)
    out = [{"effect": c.effect, **c.place(), "value": fit.value_of(c)} for c in named if c in fitter.cands]
    for t, bases in parts:
        if bases:
            expr = signed_sum([b.expression(fit.value_of(b.candidate())) for b in bases])
            out.append({"effect": t["effect"], **Place.of(t).as_dict(),
                        "quantity": t["quantity"], "expression": expr})
    return out


def _truth_group(t) -> tuple[str, str | None]:
    """(dictionary group, named constant it needs) of an open-world truth (generate_open's forms)."""
    import re
    e = t["expression"]
    m = re.search(r"sin\((?:(\d+)\*)?(q\d+|phi\d+)\*pi/180", e)
    if m:
        return f"h{m.group(1) or 1}{m.group(2)}", None
    m = re.search(r"(dir\d+)", e)
    if m:                       # the step, centred in the dictionary: its constant is an offset
        return m.group(1), "joint_offset"
    m = re.search(r"(tau\d+)\*\*3", e)
    if m:
        return f"{m.group(1)}^3", None
    for v, const in (("temperature", "link_length" if t["quantity"] == "link_length" else None),
                     ("sample", "joint_offset")):
        if v in e:
            return v, const
    m = re.search(r"(q\d+)", e)
    return (m.group(1), None) if m else ("1", None)


def _named_depends(e, n):
    from flexarm.vocabulary import REGISTRY
    dep = REGISTRY[e.effect].depends_on
    place = {k: getattr(e, k) for k in ("joint", "link", "gauge") if getattr(e, k)}
    return dep(place, n) if callable(dep) else list(dep or ())


def _column(csv_text: str, name: str) -> np.ndarray:
    rows = [ln for ln in csv_text.splitlines() if ln and not ln.startswith("#")]
    head = rows[0].split(",")
    k = head.index(name)
    return np.array([float(r.split(",")[k]) for r in rows[1:]])


def _finding(f) -> dict:
    return {k: f[k] for k in ("effect", "joint", "link", "gauge", "value", "unit", "quantity", "expression",
                              "strength", "tentative") if k in f}


def share_removed(nominal: float, improved: float, tolerance: float) -> float | None:
    """Share of the nominal controller's error beyond the loop's tolerance that the improved one
    removes (1: down to the tolerance; below 0: worse); None when there was nothing to remove."""
    excess = nominal - tolerance
    if not math.isfinite(nominal) or excess <= 0:
        return None
    if not math.isfinite(improved):
        return 0.0
    return 1.0 - max(improved - tolerance, 0.0) / excess


# ----------------------------------------------------------------------------- arm files, derive

def _with_effects_yaml(arm, entries) -> str:
    data = yaml.safe_load(arm.source_bytes.decode("utf-8")) if arm.source_bytes else {}
    data["effects"] = list(data.get("effects") or []) + [dict(e) for e in entries]
    return "# the true arm of a closed-loop case (flexarm.diagnose.proofs.prove_closed)\n" + yaml.safe_dump(data, sort_keys=False)


# ----------------------------------------------------------------------------- the loop

def _targets(rng, arm, rec):
    """Targets spread over the recordings' joint ranges (a Latin hypercube: every joint's range
    cut into as many strata as targets, one in each), reached by the rigid arm; a payload of the
    recording per target (taking turns) and values of its columns (uniform over their range)."""
    from flexarm.runtime.kinematics import load
    n, m = len(arm.links), CLOSED_TARGETS
    lo, hi = np.array(G.RANGES[n], dtype=float).T
    u = (np.argsort(rng.random((n, m)), axis=1).T + rng.random((m, n))) / m
    q = np.radians(lo + u * (hi - lo))
    kin = load(folder_of(arm.source_bytes))
    z = np.zeros(n)
    targets = np.array([kin.fk(qk, z, z) for qk in q])
    pays = np.array(rec["recorded_payloads"], dtype=float)
    payloads = pays[rng.permutation(m) % len(pays)]
    inputs = [{} for _ in range(m)]
    for c, (a, b) in rec.get("column_ranges", {}).items():
        for d, v in zip(inputs, rng.uniform(a, b, m)):
            d[c] = float(v)
    if "sample" in rec["variables"]:        # the arm anywhere the recording went
        for d, v in zip(inputs, rng.integers(1, rec["poses"] + 1, m)):
            d["sample"] = float(v)
    return targets, payloads, inputs


def _loop(folder, plant, targets, payloads, inputs, tolerance, reach) -> dict:
    """The compensation loop of the controller derived into `folder` on the true plant, from the
    rigid command, per target: the pose error the plant reaches, commands, status. The controller
    gets the run-time inputs its generated code asks for (`Controller.inputs`): the payload of the
    target (what the user commanding the arm knows it carries) and the columns' values; never
    `sample`, which only the plant has.

    The arm goes from target to target, and its history (dir{j}, docs/adr/0016) is that of the
    commands: the plant solves every pose with it; a controller whose terms use it is told the
    side of the rigid command it starts from (what it commanded) and keeps it from its own moves."""
    from flexarm.conventions import history_directions
    from flexarm.runtime.controller import Controller, pose_error
    from flexarm.runtime.kinematics import NoConvergence, NonFinite, Unreachable
    from flexarm.vocabulary import history_joint
    ctrl = Controller.from_generated(str(folder), tolerance=tolerance)
    wanted = tuple(getattr(ctrl, "inputs", ()))
    errs, its, status, qs = [], [], {}, []
    n = len(plant.arm.links)
    arm_state = {"q": np.zeros(n), "dir": np.zeros(n)}         # the arm starts at zero, no history

    def history():
        return {f"dir{j + 1}": float(arm_state["dir"][j]) for j in range(n)}

    def move(q):
        q = np.asarray(q, dtype=float)
        arm_state["dir"] = history_directions(np.stack([arm_state["q"], q]), initial=arm_state["dir"])[1]
        arm_state["q"] = q.copy()
    for target, P, var in zip(targets, payloads, inputs):
        given = {k: float(P) for k in wanted if k == "payload"}
        given.update({k: var[k] for k in wanted if k != "payload" and not history_joint(k)})

        def sense(q, P=P, var=var):
            move(q)
            return np.asarray(q, dtype=float), plant.solve(q, P, {**var, **history()}).strains
        try:
            if given:
                ctrl.set_inputs(**given)
            start = ctrl.rigid_command(target)
            side = history_directions(np.stack([arm_state["q"], start]), initial=arm_state["dir"])[1]
            given.update({k: float(side[history_joint(k) - 1]) for k in wanted if history_joint(k)})
            res = ctrl.run(target, sense, start, **given)
        except (Unreachable, NonFinite, NoConvergence) as exc:     # no rigid command
            name = {Unreachable: "UNREACHABLE", NonFinite: "NONFINITE"}.get(type(exc), "NO_CONVERGENCE")
            status[name] = status.get(name, 0) + 1
            errs.append(math.nan)
            its.append(0)
            qs.append(None)
            continue
        final = plant.solve(res.q, P, {**var, **history()})
        errs.append(pose_error(final.pose, target, ctrl.kin.orientation, reach))
        its.append(res.iterations)
        qs.append([float(v) for v in res.q])
        status[res.status.name] = status.get(res.status.name, 0) + 1
    e = np.array(errs)
    ok = e[np.isfinite(e)]
    return {"rms": float(np.sqrt(np.mean(ok ** 2))) if ok.size else math.nan,
            "max": float(np.max(ok)) if ok.size else math.nan,
            "within_tolerance": int(np.sum(ok <= tolerance * (1 + 1e-9))),
            "lost": int(np.sum(~np.isfinite(e))),        # no rigid command (its IK failed)
            "errors": e.tolist(), "iterations": its, "status": status, "q": qs}


# ----------------------------------------------------------------------------- the table

def _median(v):
    v = [x for x in v if x is not None and math.isfinite(x)]
    return float(np.median(v)) if v else None


def _reaches(loop) -> bool:
    """Every target within the loop's tolerance (and none lost)."""
    return loop["within_tolerance"] == len(loop["errors"])


def _counted(r) -> bool:
    """A case the shares are taken over: something concealed that a controller can use at run
    time, and a nominal error beyond what the loop leaves anyway."""
    return (r["kind"] in ("named", "pair", "open") and not r["runtime_unusable"] and not r["nothing_left"]
            and r["share_removed"] is not None)


def _no_worse(r) -> bool:
    return r["improved"]["rms"] <= r["nominal"]["rms"] + r["tolerance"]


def _row(rs) -> dict:
    counted = [r for r in rs if _counted(r)]
    shares = [r["share_removed"] for r in counted]
    usable = [r for r in rs if not r["runtime_unusable"]]
    return {"cases": len(rs),
            "nominal": _median([r["nominal"]["rms"] for r in rs]),
            "improved": _median([r["improved"]["rms"] for r in rs]),
            "true": _median([r["true"]["rms"] for r in rs]),
            "refit": _median([r["refit"]["rms"] for r in rs]),
            "counted": len(counted), "median_share": _median(shares),
            "share_ok": sum(s is not None and s >= ACCEPT_SHARE for s in shares),
            "refit_ok": sum(r["share_refit"] is not None and r["share_refit"] >= ACCEPT_SHARE for r in counted),
            "nothing_left": sum(r["nothing_left"] for r in rs if r["kind"] in ("named", "pair", "open")),
            "runtime_unusable": sum(bool(r["runtime_unusable"]) for r in rs),
            "no_worse": sum(_no_worse(r) for r in rs),
            "true_reaches": sum(_reaches(r["true"]) for r in usable), "usable": len(usable),
            "left_out": sum(bool(r["improved_left_out"]) for r in rs)}


def summarise(results) -> dict:
    fams = list(dict.fromkeys([*G.EFFECTS, "pair", *GO.ALL_FAMILIES, "null", "open null"]))
    per = {f: _row([r for r in results if r["family"] == f]) for f in fams
           if any(r["family"] == f for r in results)}
    concealed = [r for r in results if r["kind"] in ("named", "pair", "open")]
    nulls = [r for r in results if r["kind"] in ("null", "open null")]
    counted = [r for r in concealed if _counted(r)]
    shares = [r["share_removed"] for r in counted]
    usable = [r for r in results if not r["runtime_unusable"]]
    quiet = nulls + [r for r in concealed if r["nothing_left"] and not r["runtime_unusable"]]
    tot = {"cases": len(results), "concealed": len(concealed), "counted": len(counted),
           "median_share": _median(shares),
           "share_ok": sum(s >= ACCEPT_SHARE for s in shares),
           "share_ok_rate": sum(s >= ACCEPT_SHARE for s in shares) / len(shares) if shares else None,
           "refit_ok": sum(r["share_refit"] is not None and r["share_refit"] >= ACCEPT_SHARE for r in counted),
           "refit_median_share": _median([r["share_refit"] for r in counted]),
           "lost_targets": {k: sum(r[k].get("lost", 0) for r in results) for k in ("nominal", "improved", "true", "refit")},
           "nothing_left": sum(r["nothing_left"] for r in concealed if not r["runtime_unusable"]),
           "runtime_unusable": sum(bool(r["runtime_unusable"]) for r in results),
           "nulls": len(nulls), "quiet": len(quiet), "quiet_no_worse": sum(_no_worse(r) for r in quiet),
           "true_reaches": sum(_reaches(r["true"]) for r in usable), "usable": len(usable),
           "targets": sorted({r["targets"] for r in results}),
           "poses_scale": sorted({r.get("poses_scale", 1) for r in results}),
           "median_poses": _median([r["poses"] for r in results if isinstance(r.get("poses"), int)]),
           "tolerances": sorted({r["tolerance"] for r in results}),
           "seconds_per_case": _median([r["seconds"] for r in results]),
           "seconds_derive": _median([r["seconds_derive"] for r in results])}
    tot["accepted"] = bool(counted and tot["median_share"] >= ACCEPT_MEDIAN_SHARE
                           and tot["share_ok_rate"] >= ACCEPT_SHARE_CASES
                           and tot["quiet_no_worse"] == tot["quiet"]
                           and tot["true_reaches"] == tot["usable"])
    return {"per_family": per, "total": tot}


def table(summary) -> str:
    per, tot = summary["per_family"], summary["total"]
    e = (lambda v: "-" if v is None else f"{v:.2e}")
    pc = (lambda v: "-" if v is None else f"{v:.1%}")
    poses = "-" if tot["median_poses"] is None else f"{tot['median_poses']:.0f}"
    head = (f"{'family':<21}{'cases':>6}{'nominal':>10}{'improved':>10}{'true':>10}{'refit':>10}{'| counted':>9}"
            f"{'med share':>10}{'>=90%':>6}{'refit':>6}{'| nothing':>10}{'run-time':>9}{'null ok':>8}{'true ok':>8}")
    lines = ["closed loop: pose error (eq. 5.1, RMS over the targets, median over the cases) of the pose the "
             "true plant reaches", head]
    for name, p in [*per.items(), ("all", None)]:
        if name == "all":
            lines.append("-" * len(head))
            p = {**_row_of_total(tot)}
        lines.append(f"{name:<21}{p['cases']:>6}{e(p.get('nominal')):>10}{e(p.get('improved')):>10}"
                     f"{e(p.get('true')):>10}{e(p.get('refit')):>10}{p['counted']:>9}{pc(p['median_share']):>10}"
                     f"{p['share_ok']:>6}{p['refit_ok']:>6}"
                     f"{p['nothing_left']:>10}{p['runtime_unusable']:>9}{p['no_worse']:>8}"
                     f"{p['true_reaches']:>5}/{p['usable']:<2}")
    lines += [
        "",
        f"nominal / improved / true: the controller derived from the arm file the recording was diagnosed with / "
        f"from its --improved file / from the arm file with the concealed physics; {', '.join(map(str, tot['targets']))} "
        f"targets per case over the workspace, with the recordings' payloads and columns; refit: from the "
        f"concealed physics' own structure fitted on the recording (what the recording resolves, with the structure known)",
        (f"recordings: the other proofs' (median {poses} poses; --poses-scale K: K x as many)"
         if tot["poses_scale"] == [1] else
         f"recordings: {', '.join(map(str, tot['poses_scale']))} x the poses the other proofs draw (median "
         f"{poses} poses: calibration recordings; --poses-scale 1: the other proofs' lengths)"),
        f"med share: 1 - improved/nominal of the error beyond the loop's tolerance ({tol.POSE_TOLERANCE_REL:g} of the "
        f"reach: {', '.join(f'{t:.3g}' for t in tot['tolerances'])}), over the "
        f"counted cases; nothing: nominal already within {CLOSED_NOTHING_LEFT:g} tolerances; run-time: the truth depends "
        f"on {', '.join(RUNTIME_ONLY_RECORDING)} (no controller has it at run time: counted apart); null ok: improved no "
        f"worse than nominal + tolerance; true ok: every target within the tolerance",
        f"median share removed, concealed cases: {pc(tot['median_share'])} of {tot['counted']}"
        f"   (acceptance >= {ACCEPT_MEDIAN_SHARE:.0%})",
        f">= {ACCEPT_SHARE:.0%} removed: {tot['share_ok']}/{tot['counted']} = {pc(tot['share_ok_rate'])}"
        f"   (acceptance >= {ACCEPT_SHARE_CASES:.0%}); with the truth's structure refitted on the same recording: "
        f"{tot['refit_ok']}/{tot['counted']} (median {pc(tot['refit_median_share'])})",
        f"nulls and nothing-to-remove cases: improved no worse than nominal in {tot['quiet_no_worse']}/{tot['quiet']}"
        f"   (acceptance: all)",
        f"true-arm controller within the tolerance on every target: {tot['true_reaches']}/{tot['usable']}"
        f"   (acceptance: all; {tot['runtime_unusable']} case(s) with a run-time-unusable truth apart)",
        f"targets without a rigid command (IK failed), nominal / improved / true / refit: "
        f"{' / '.join(str(v) for v in tot['lost_targets'].values())}",
        f"median time per case (diagnose, 4 derives, 4 x {', '.join(map(str, tot['targets']))} loops): "
        f"{tot['seconds_per_case']:.3g} s, of it derive {tot['seconds_derive']:.3g} s",
        "ACCEPTED" if tot["accepted"] else "NOT ACCEPTED"]
    return "\n".join(lines)


def _row_of_total(tot) -> dict:
    return {"cases": tot["cases"], "counted": tot["counted"], "median_share": tot["median_share"],
            "share_ok": tot["share_ok"], "refit_ok": tot["refit_ok"], "nothing_left": tot["nothing_left"],
            "runtime_unusable": tot["runtime_unusable"], "no_worse": tot["quiet_no_worse"],
            "true_reaches": tot["true_reaches"], "usable": tot["usable"]}


def listing(results) -> str:
    """`--verbose`: every concealed case the improved controller leaves more than 10 % of the
    nominal error in, with what was concealed and what was found."""
    lines = []
    for r in results:
        s = r["share_removed"]
        if s is None or s >= ACCEPT_SHARE or not _counted(r):
            continue
        truth = "; ".join(_entry_text(t) for t in r["truths"]) or "nothing"
        found = "; ".join(_entry_text(f) for f in r["findings"]) or "nothing"
        lost = {k: r[k].get("lost", 0) for k in ("nominal", "improved", "true", "refit")}
        lines.append(f"case {r['index']} ({r['family']}, {r['arm']}): share removed {s:.1%} (nominal "
                     f"{r['nominal']['rms']:.2e}, improved {r['improved']['rms']:.2e}, true {r['true']['rms']:.2e}, "
                     f"refit {r['refit']['rms']:.2e}: {_pct(r['share_refit'])} removed"
                     + (f"; targets without a rigid command {'/'.join(str(v) for v in lost.values())}"
                        if any(lost.values()) else "") + ")")
        lines.append(f"    concealed {truth}")
        lines.append(f"    found {found}")
        lines.append(f"    refit {'; '.join(_entry_text(f) for f in r['refit_entries']) or 'nothing'}")
    return "\n".join(lines) if lines else "every concealed case: at least 90 % of the nominal error removed"


def _pct(v) -> str:
    return "-" if v is None else f"{v:.1%}"


def _entry_text(d) -> str:
    where = ", ".join(f"{k} {d[k]}" for k in ("joint", "link", "gauge") if d.get(k))
    what = (f"{d['quantity']} + {d['expression']}" if d.get("expression")
            else f"{d['value']:.4g}" if d.get("value") is not None else "")
    return f"{d['effect']}{' at ' + where if where else ''} {what}".strip()
