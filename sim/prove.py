"""`flexarm prove`: the concealed-effect demonstration of the diagnosis.

Each case is a synthetic recording (flexarm.sim.generate: the effect as physics in the plant,
realistic noise, encoder quantisation) diagnosed blind, through the same CSV reader and the same
`diagnose` as a user's recording. The table gives, per effect, how often the right effect at
the right place came first, how often the truth was named as an alias of the first finding
instead, how close the size was, and the RMS before and after; on null recordings (nothing
concealed) the false-discovery rate; and on recordings with a few corrupted rows whether any
confident wrong finding came out. Fixed seeds: the same table every run.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from flexarm.sim import generate as G

ACCEPT_RECOVERY = 0.90
ACCEPT_SIZE = 0.30
ACCEPT_FDR = 0.05

_ARMS = None


def _arm_set():
    global _ARMS
    if _ARMS is None:
        _ARMS = G.arms()
    return _ARMS


def plan(n_cases: int, n_null: int, n_corrupt: int):
    """(index, effect or None, corrupted rows) of every case; effects take turns."""
    out = [(i, G.EFFECTS[i % len(G.EFFECTS)], 0) for i in range(n_cases)]
    out += [(n_cases + i, None, 0) for i in range(n_null)]
    base = n_cases + n_null
    out += [(base + i, None if i % 2 == 0 else G.EFFECTS[(i // 2) % len(G.EFFECTS)], 3) for i in range(n_corrupt)]
    return out


def run_case(seed: int, index: int, effect, corrupt: int) -> dict:
    from flexarm.sim.diagnose import diagnose
    from flexarm.sim.recording import parse_recording
    arms = _arm_set()
    t0 = time.perf_counter()
    case = G.make_case(index, seed, effect, corrupt=corrupt, arm_set=arms)
    arm = arms[case.arm_name]
    rec = parse_recording(case.csv, arm, path=f"case-{index}.csv")
    res = diagnose(arm, rec)
    t = time.perf_counter() - t0
    truth = case.truth
    out = {"index": index, "arm": case.arm_name, "poses": case.n_poses, "strains": case.strains,
           "corrupted": corrupt, "effect": truth.effect if truth else None,
           "place": _place(truth) if truth else None, "true_value": truth.value if truth else None,
           "findings": [(f["effect"], _place_of(f), f["value"]) for f in res.findings],
           "aliases_first": res.findings[0]["aliases"] if res.findings else [],
           "rms_before": res.rms_before, "rms_after": res.rms_after, "flagged": len(res.flagged_lines),
           "seconds": t}
    if truth and res.findings:
        f = res.findings[0]
        out["right_first"] = f["effect"] == truth.effect and _place_of(f) == _place(truth)
        out["as_alias"] = (not out["right_first"]) and _label(truth) in f["aliases"]
        if out["right_first"]:
            out["size_error"] = abs(f["value"] - truth.value) / abs(truth.value)
    elif truth:
        out["right_first"] = False
        out["as_alias"] = False
    return out


def _place(e):
    return tuple((k, getattr(e, k)) for k in ("joint", "link", "gauge") if getattr(e, k))


def _place_of(f):
    return tuple((k, f[k]) for k in ("joint", "link", "gauge") if k in f)


def _label(e):
    from flexarm.sim.effects import Candidate
    return Candidate(e.effect, e.joint, e.link, e.gauge).label


def _run_all(seed, cases, jobs, progress):
    results = []
    bar = None
    if progress:
        try:
            from tqdm import tqdm
            bar = tqdm(total=len(cases), desc="prove", unit="case", file=sys.stderr)
        except ImportError:
            bar = None
    if jobs <= 1:
        for idx, eff, cor in cases:
            results.append(run_case(seed, idx, eff, cor))
            if bar:
                bar.update(1)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            futs = [ex.submit(run_case, seed, idx, eff, cor) for idx, eff, cor in cases]
            for fu in futs:
                results.append(fu.result())
                if bar:
                    bar.update(1)
    if bar:
        bar.close()
    return results


def summarise(results) -> dict:
    concealed = [r for r in results if r["effect"] and not r["corrupted"]]
    null = [r for r in results if not r["effect"] and not r["corrupted"]]
    corrupted = [r for r in results if r["corrupted"]]
    per = {}
    for e in G.EFFECTS:
        rs = [r for r in concealed if r["effect"] == e]
        if not rs:
            continue
        right = [r for r in rs if r["right_first"]]
        sizes = [r["size_error"] for r in right]
        per[e] = {"cases": len(rs), "right_first": len(right), "as_alias": sum(r["as_alias"] for r in rs),
                  "size_within": sum(s <= ACCEPT_SIZE for s in sizes),
                  "median_size_error": float(np.median(sizes)) if sizes else None,
                  "pose_rms_before": _mean(rs, "rms_before", "pose"), "pose_rms_after": _mean(rs, "rms_after", "pose"),
                  "strain_rms_before": _mean(rs, "rms_before", "strain"), "strain_rms_after": _mean(rs, "rms_after", "strain")}
    n = len(concealed)
    right = sum(r["right_first"] for r in concealed)
    within = sum(p["size_within"] for p in per.values())
    fd = sum(bool(r["findings"]) for r in null)
    wrong_corrupt = sum(1 for r in corrupted if r["findings"] and
                        (not r["effect"] or (r["findings"][0][0], r["findings"][0][1]) != (r["effect"], r["place"])))
    tot = {"concealed": n, "right_first": right, "recovery": right / n if n else None,
           "size_within": within, "size_rate": within / right if right else None,
           "null": len(null), "false_discoveries": fd, "fdr": fd / len(null) if null else None,
           "corrupted": len(corrupted), "corrupted_wrong": wrong_corrupt,
           "corrupted_flagged_rows": sum(r["flagged"] for r in corrupted),
           "seconds_per_case": float(np.mean([r["seconds"] for r in results])) if results else None}
    tot["accepted"] = bool(n and tot["recovery"] >= ACCEPT_RECOVERY and (tot["size_rate"] or 0) >= ACCEPT_RECOVERY
                           and (not null or tot["fdr"] <= ACCEPT_FDR))
    return {"per_effect": per, "total": tot}


def _mean(rs, key, ch):
    v = [r[key][ch] for r in rs if ch in r[key]]
    return float(np.mean(v)) if v else None


def table(summary) -> str:
    per, tot = summary["per_effect"], summary["total"]
    f = (lambda v, spec=".3g": "-" if v is None else format(v, spec))
    lines = [f"{'effect':<18}{'cases':>6}{'right 1st':>10}{'alias':>6}{'size<=30%':>10}{'med err':>8}"
             f"{'pose RMS before -> after':>27}{'strain RMS before -> after (ue)':>33}"]
    for e, p in per.items():
        lines.append(f"{e:<18}{p['cases']:>6}{p['right_first']:>10}{p['as_alias']:>6}{p['size_within']:>10}"
                     f"{f(p['median_size_error'], '.1%'):>8}"
                     f"{f(p['pose_rms_before']):>15} -> {f(p['pose_rms_after']):<8}"
                     f"{f(p['strain_rms_before']):>21} -> {f(p['strain_rms_after']):<8}")
    lines.append("")
    lines.append(f"recovery (right effect at the right place first): {tot['right_first']}/{tot['concealed']}"
                 f" = {f(tot['recovery'], '.1%')}   (acceptance >= {ACCEPT_RECOVERY:.0%})")
    lines.append(f"size within {ACCEPT_SIZE:.0%} of the truth, of those recovered: {tot['size_within']}/{tot['right_first']}"
                 f" = {f(tot['size_rate'], '.1%')}")
    lines.append(f"false discoveries on null recordings: {tot['false_discoveries']}/{tot['null']}"
                 f" = {f(tot['fdr'], '.1%')}   (acceptance <= {ACCEPT_FDR:.0%})")
    lines.append(f"recordings with 3 corrupted rows: {tot['corrupted']}, confident wrong findings: "
                 f"{tot['corrupted_wrong']}, rows flagged: {tot['corrupted_flagged_rows']}")
    lines.append(f"mean diagnosis time per case: {f(tot['seconds_per_case'])} s")
    lines.append("ACCEPTED" if tot["accepted"] else "NOT ACCEPTED")
    return "\n".join(lines)


def add_arguments(p):
    p.add_argument("--cases", type=int, default=216, help="recordings with one effect concealed (default 216)")
    p.add_argument("--nulls", type=int, default=60, help="recordings with nothing concealed (default 60)")
    p.add_argument("--corrupted", type=int, default=20, help="recordings with 3 corrupted rows (default 20)")
    p.add_argument("--seed", type=int, default=1993, help="seed of the whole run (default 1993)")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    p.add_argument("--json", metavar="FILE", help="also write every case and the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    from flexarm.errors import InputError
    for name in ("cases", "nulls", "corrupted"):
        if getattr(args, name) < 0:
            raise InputError(f"--{name}: must not be negative")
    if args.jobs < 1:
        raise InputError("--jobs: must be at least 1")
    cases = plan(args.cases, args.nulls, args.corrupted)
    t0 = time.perf_counter()
    results = _run_all(args.seed, cases, args.jobs, not args.quiet)
    summary = summarise(results)
    print(table(summary))
    print(f"wall time {time.perf_counter() - t0:.0f} s, seed {args.seed}, {args.jobs} job(s)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"summary": summary, "cases": results}, fh, indent=1, default=_jsonable)
    return 0 if summary["total"]["accepted"] else 1


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    raise TypeError(type(v))
