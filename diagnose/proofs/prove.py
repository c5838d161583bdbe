"""`flexarm prove`: the concealed-effect demonstration of the diagnosis.

Each case is a synthetic recording (flexarm.diagnose.proofs.generate: the effect as physics in the plant,
realistic noise, encoder quantisation) diagnosed blind, through the same CSV reader and the same
`diagnose` as a user's recording. The table gives, per effect, how often the right effect at
the right place came first, how often the truth was named as an alias of the first finding
instead, how close the size was, and the RMS before and after; on null recordings (nothing
concealed) the false-discovery rate; and on recordings with a few corrupted rows whether any
confident wrong finding came out; per kind of case, how many recordings came back with a finding
beyond the concealed effects, by its evidence grade (`--verbose` lists them). Fixed seeds: the
same table every run.
"""
from __future__ import annotations

import functools
import math
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from flexarm.diagnose.proofs import generate as G
from flexarm.diagnose.result import CONFIDENT, GRADES
from flexarm.vocabulary import Place

ACCEPT_RECOVERY = 0.90
ACCEPT_SIZE = 0.30
ACCEPT_FDR = 0.05
# Recordings with a confident finding beyond the truth, at most this share per kind of case.
ACCEPT_EXTRA = {"single": 0.02, "pair": 0.05, "sparse": 0.05}
KINDS = ("single", "pair", "sparse", "aliased", "corrupted", "null", "open world", "open null")

@functools.cache
def arm_set() -> dict:
    """The proof's arms, loaded once per process (workers inherit them; `arm_set.cache_clear()`
    forgets them)."""
    return G.arms()


def plan(n_cases: int, n_null: int, n_corrupt: int, n_pairs: int = 0, n_aliased: int = 0, n_sparse: int = 0):
    """(index, kind, effects, corrupted rows) of every case; effects take turns.

    Kinds added later get the indices after the earlier ones: the earlier cases keep their draws."""
    E = G.EFFECTS
    out = [(i, "single", (E[i % len(E)],), 0) for i in range(n_cases)]
    k = n_cases
    out += [(k + i, "null", (), 0) for i in range(n_null)]
    k += n_null
    out += [(k + i, "corrupted", () if i % 2 == 0 else (E[(i // 2) % len(E)],), 3) for i in range(n_corrupt)]
    k += n_corrupt
    out += [(k + i, "pair", (E[i % len(E)], E[(i + 1 + (i // len(E)) % (len(E) - 1)) % len(E)]), 0)
            for i in range(n_pairs)]
    k += n_pairs
    out += [(k + i, "aliased", ("joint_backlash",), 0) for i in range(n_aliased)]
    k += n_aliased
    out += [(k + i, "sparse", (E[i % len(E)],), 0) for i in range(n_sparse)]
    return out


def run_case(seed: int, index: int, kind: str, effects, corrupt: int, size_scale: float = 1.0) -> dict:
    from flexarm.diagnose.diagnosis import diagnose
    from flexarm.diagnose.recording import parse_recording
    arms = arm_set()
    t0 = time.perf_counter()
    case = G.make_case(index, seed, effects, corrupt=corrupt, one_sided=kind == "aliased", arm_set=arms,
                       size_scale=size_scale, sparse=kind == "sparse")
    arm = arms[case.arm_name]
    rec = parse_recording(case.csv, arm, path=f"case-{index}.csv")
    res = diagnose(arm, rec)
    t = time.perf_counter() - t0
    findings = [f.as_json() for f in res.findings]      # scored as the spec's JSON says them
    found = [(f["effect"], _place_of(f)) for f in findings]
    truths = [(e.effect, _place(e)) for e in case.truths]
    out = {"index": index, "kind": kind, "arm": case.arm_name, "poses": case.n_poses, "strains": case.strains,
           "corrupted": corrupt, "truths": [(e.effect, _place(e), e.value) for e in case.truths],
           "effect": case.truth.effect if case.truth else None,
           "place": _place(case.truth) if case.truth else None,
           "findings": [(f["effect"], _place_of(f), f["value"]) for f in findings],
           "extras": extras(findings, case.truths),
           "aliases_first": findings[0]["aliases"] if findings else [],
           "rms_before": res.rms_before, "rms_after": res.rms_after, "flagged": len(res.flagged_lines),
           "explained": res.explained, "seconds": t}
    first = found[0] if found else None
    if kind in ("single", "corrupted", "sparse") and case.truth:
        truth = case.truth
        out["right_first"] = first == truths[0]
        out["as_alias"] = bool(found) and not out["right_first"] and _label(truth) in findings[0]["aliases"]
        if out["right_first"]:
            f0 = findings[0]
            out["size_error"] = abs(f0["value"] - truth.value) / abs(truth.value)
            out["z"] = (f0["value"] - truth.value) / f0["stderr"] if f0["stderr"] > 0 else None
    elif kind == "pair":
        errs = []
        for e, key in zip(case.truths, truths):
            if key in found:
                errs.append(abs(findings[found.index(key)]["value"] - e.value) / abs(e.value))
        out["both_found"] = len(errs) == 2
        out["size_errors"] = errs
    elif kind == "aliased":
        j = case.truth.joint
        pair = {("joint_backlash", (("joint", j),)), ("joint_offset", (("joint", j),))}
        other = {"joint_backlash": f"joint_offset at joint {j}", "joint_offset": f"joint_backlash at joint {j}"}
        out["alias_named"] = bool(first in pair and other[first[0]] in findings[0]["aliases"])
    return out


def _worker_case(run, *args):
    """`run` in a worker process. Bad input there comes back as the plain one-line InputError
    one process gives: its subclasses (ArmFileError, ...) take other arguments than their message,
    so the pool could not unpickle them and would break with a traceback instead."""
    from flexarm.errors import InputError
    try:
        return run(*args)
    except InputError as exc:
        raise InputError(str(exc)) from None


def extras(findings, truths) -> list[dict]:
    """Findings beyond the concealed effects: neither a truth nor a stand-in that names one as alias."""
    names = {_label(e) for e in truths}
    return [{"finding": finding_label(f), "value": f["value"], "unit": f["unit"], "strength": f["strength"],
             "tentative": bool(f.get("tentative")), "delta_ebic": f["delta_ebic"]}
            for f in findings if finding_label(f) not in names and not names & set(f["aliases"])]


def finding_label(f) -> str:
    """A finding's name as Candidate.label spells it (an open-world term has no Candidate)."""
    return Place.of(f).label(f["effect"])


def _place(e):
    return Place(e.joint, e.link, e.gauge).items()


def _place_of(f):
    return Place.of(f).items()


def _label(e):
    from flexarm.diagnose.effects import Candidate
    return Candidate(e.effect, e.joint, e.link, e.gauge).label


def run_all(seed, cases, jobs, progress, size_scale=1.0, run=None):
    """`run(seed, *case, size_scale)` for every case (default: this module's `run_case`)."""
    run = run or run_case
    results = []
    from flexarm.progress import bar as progress_bar
    bar = progress_bar(len(cases), "prove", unit="case", quiet=not progress)
    if jobs <= 1:
        for c in cases:
            results.append(run(seed, *c, size_scale))
            if bar:
                bar.update(1)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            futs = [ex.submit(_worker_case, run, seed, *c, size_scale) for c in cases]
            for fu in futs:
                results.append(fu.result())
                if bar:
                    bar.update(1)
    if bar:
        bar.close()
    return results


def summarise(results) -> dict:
    concealed = [r for r in results if r["kind"] == "single"]
    null = [r for r in results if r["kind"] == "null"]
    corrupted = [r for r in results if r["kind"] == "corrupted"]
    pairs = [r for r in results if r["kind"] == "pair"]
    aliased = [r for r in results if r["kind"] == "aliased"]
    sparse = [r for r in results if r["kind"] == "sparse"]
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
                  # |value - truth| / stderr: about 0.67 at the median if the stderr is honest
                  "median_abs_z": _median_abs([r.get("z") for r in right]),
                  "pose_rms_before": _mean(rs, "rms_before", "pose"), "pose_rms_after": _mean(rs, "rms_after", "pose"),
                  "strain_rms_before": _mean(rs, "rms_before", "strain"), "strain_rms_after": _mean(rs, "rms_after", "strain")}
    n = len(concealed)
    right = sum(r["right_first"] for r in concealed)
    within = sum(p["size_within"] for p in per.values())
    fd = sum(bool(r["findings"]) for r in null)
    wrong_corrupt = sum(1 for r in corrupted if r["findings"] and
                        (not r["effect"] or (r["findings"][0][0], r["findings"][0][1]) != (r["effect"], r["place"])))
    wrong = sum(1 for r in concealed if r["findings"] and not r["right_first"] and not r["as_alias"])
    missed = sum(1 for r in concealed if not r["findings"])
    tot = {"concealed": n, "right_first": right, "recovery": right / n if n else None,
           "wrong_first": wrong, "nothing_found": missed,
           "size_within": within, "size_rate": within / right if right else None,
           "null": len(null), "false_discoveries": fd, "null_unexplained": sum(not r["explained"] for r in null),
           "concealed_unexplained": sum(not r["explained"] for r in concealed), "fdr": fd / len(null) if null else None,
           "corrupted": len(corrupted), "corrupted_wrong": wrong_corrupt,
           "corrupted_flagged_rows": sum(r["flagged"] for r in corrupted),
           "pairs": len(pairs), "pairs_both_found": sum(r["both_found"] for r in pairs),
           "pairs_sizes_within": sum(r["both_found"] and max(r["size_errors"]) <= ACCEPT_SIZE for r in pairs),
           "aliased": len(aliased), "aliased_named": sum(r["alias_named"] for r in aliased),
           "sparse": len(sparse), "sparse_right_first": sum(r["right_first"] for r in sparse),
           "seconds_per_case": float(np.mean([r["seconds"] for r in results])) if results else None}
    beyond = beyond_truth(results)
    tot["accepted"] = bool(n and tot["recovery"] >= ACCEPT_RECOVERY and (tot["size_rate"] or 0) >= ACCEPT_RECOVERY
                           and (not null or tot["fdr"] <= ACCEPT_FDR)
                           and all(b["confident_share"] <= ACCEPT_EXTRA[k] for k, b in beyond.items() if k in ACCEPT_EXTRA))
    return {"per_effect": per, "total": tot, "beyond_truth": beyond}


def beyond_truth(results) -> dict:
    """Per kind of case: recordings with a finding beyond the concealed effects, by the grade of
    the strongest such finding (a recording counts once, at its worst extra)."""
    out = {}
    for kind in KINDS:
        rs = [r for r in results if r["kind"] == kind]
        if not rs:
            continue
        grades = dict.fromkeys(GRADES, 0)
        for r in rs:
            if r["extras"]:
                grades[min((e["strength"] for e in r["extras"]), key=GRADES.index)] += 1
        confident = sum(grades[g] for g in CONFIDENT)
        out[kind] = {"cases": len(rs), "with_extra": sum(grades.values()), "by_grade": grades,
                     "confident": confident, "confident_share": confident / len(rs)}
    return out


def _median_abs(zs):
    zs = [abs(z) for z in zs if z is not None and math.isfinite(z)]
    return float(np.median(zs)) if zs else None


def _mean(rs, key, ch):
    v = [r[key][ch] for r in rs if ch in r[key]]
    return float(np.mean(v)) if v else None


def table(summary) -> str:
    per, tot = summary["per_effect"], summary["total"]
    f = (lambda v, spec=".3g": "-" if v is None else format(v, spec))
    lines = [f"{'effect':<18}{'cases':>6}{'right 1st':>10}{'alias':>6}{'size<=30%':>10}{'med err':>8}{'med|z|':>7}"
             f"{'pose RMS before -> after':>27}{'strain RMS before -> after (ue)':>33}"]
    for e, p in per.items():
        lines.append(f"{e:<18}{p['cases']:>6}{p['right_first']:>10}{p['as_alias']:>6}{p['size_within']:>10}"
                     f"{f(p['median_size_error'], '.1%'):>8}{f(p['median_abs_z'], '.2f'):>7}"
                     f"{f(p['pose_rms_before']):>15} -> {f(p['pose_rms_after']):<8}"
                     f"{f(p['strain_rms_before']):>21} -> {f(p['strain_rms_after']):<8}")
    lines.append("")
    lines.append(f"recovery (right effect at the right place first): {tot['right_first']}/{tot['concealed']}"
                 f" = {f(tot['recovery'], '.1%')}   (acceptance >= {ACCEPT_RECOVERY:.0%})")
    lines.append(f"  of the others: nothing found in {tot['nothing_found']}, another effect first in {tot['wrong_first']}")
    lines.append(f"size within {ACCEPT_SIZE:.0%} of the truth, of those recovered: {tot['size_within']}/{tot['right_first']}"
                 f" = {f(tot['size_rate'], '.1%')}")
    lines.append(f"false discoveries on null recordings: {tot['false_discoveries']}/{tot['null']}"
                 f" = {f(tot['fdr'], '.1%')}   (acceptance <= {ACCEPT_FDR:.0%})")
    lines.append(f"called 'not explained' (structure left after the fit): {tot['null_unexplained']}/{tot['null']} null, "
                 f"{tot['concealed_unexplained']}/{tot['concealed']} concealed")
    lines.append(f"recordings with 3 corrupted rows: {tot['corrupted']}, confident wrong findings: "
                 f"{tot['corrupted_wrong']}, rows flagged: {tot['corrupted_flagged_rows']}")
    if tot["pairs"]:
        lines.append(f"two effects concealed: both found in {tot['pairs_both_found']}/{tot['pairs']}, "
                     f"both sizes within {ACCEPT_SIZE:.0%} in {tot['pairs_sizes_within']}/{tot['pairs']}")
    if tot["aliased"]:
        lines.append(f"backlash with the torque of one sign only (looks like an offset): the pair named as "
                     f"aliases in {tot['aliased_named']}/{tot['aliased']}")
    if tot["sparse"]:
        lines.append(f"sparse recordings ({G.SPARSE_POSES[0]}-{G.SPARSE_POSES[1]} poses, {G.SPARSE_NOISE:g} x the noise): "
                     f"right effect first in {tot['sparse_right_first']}/{tot['sparse']}")
    lines += beyond_table(summary["beyond_truth"])
    lines.append("med|z|: median of |value - truth| / stderr (0.67 if the standard errors are honest)")
    lines.append(f"mean diagnosis time per case: {f(tot['seconds_per_case'])} s")
    lines.append("ACCEPTED" if tot["accepted"] else "NOT ACCEPTED")
    return "\n".join(lines)


def beyond_table(beyond) -> list[str]:
    head = "".join(f"{g:>12}" for g in GRADES)
    lines = ["", "recordings with a finding beyond the concealed effects, by the grade of the strongest one",
             f"  {'kind':<12}{'cases':>6}{'any':>5}{head}   confident (strong or more)"]
    for kind, b in beyond.items():
        acc = f"  (acceptance <= {ACCEPT_EXTRA[kind]:.0%})" if kind in ACCEPT_EXTRA else ""
        lines.append(f"  {kind:<12}{b['cases']:>6}{b['with_extra']:>5}" + "".join(f"{b['by_grade'][g]:>12}" for g in GRADES)
                     + f"   {b['confident']}/{b['cases']} = {b['confident_share']:.1%}{acc}")
    lines.append("")
    return lines


def listing(results) -> str:
    """`--verbose`: every recording with a finding beyond the truth, with what was concealed."""
    lines = []
    for r in results:
        if not r["extras"]:
            continue
        truth = "; ".join(f"{_label_of(e, p)} = {v:.4g}" for e, p, v in r["truths"]) or "nothing"
        lines.append(f"case {r['index']} ({r['kind']}, {r['arm']}, {r['poses']} poses"
                     f"{', strains' if r['strains'] else ''}): concealed {truth}")
        found = "; ".join(f"{_label_of(e, p)} = {v:.4g}" for e, p, v in r["findings"])
        lines.append(f"    found {found}")
        for e in r["extras"]:
            lines.append(f"    beyond the truth: {e['finding']} = {e['value']:.4g} {e['unit']} ({e['strength']}, "
                         f"delta EBIC {e['delta_ebic']:.1f}{', tentative' if e['tentative'] else ''})")
    return "\n".join(lines) if lines else "no recording came back with a finding beyond the concealed effects"


def _label_of(effect, place) -> str:
    return finding_label({"effect": effect, **dict(place)})


def jsonable(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    raise TypeError(type(v))
