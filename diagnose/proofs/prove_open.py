"""`flexarm prove --open-world`: physics outside the vocabulary, detected, localised, checked on
a recording the diagnosis never saw.

Each case (flexarm.diagnose.proofs.generate_open: a term of the arm-file grammar put into the plant,
realistic noise, half with a declared `# noise:` line) is diagnosed blind from its CSV text, as a
user's recording would be:
- detected: the result is not "explained" with nothing found;
- localised: a finding at the truth's place (joint, link, or link and gauge) whose `depends_on`
  holds the truth's variable (for a constant gauge offset, which depends on nothing: a finding at
  that gauge with quantity `gauge`);
- held out: the `--improved` arm file (flexarm.diagnose.improved) diagnoses recording B of the
  same arm and physics; its nominal pose RMS there within 1.5x of the true pose noise counts;
- nulls (nothing concealed): "not explained", or a confident finding, is a false alarm (a
  tentative finding, below strong evidence, is not a repair and is counted apart); separately for
  recordings with and without a noise line;
- beyond the truth: a finding away from the truth's place, by its evidence grade
  (flexarm.diagnose.proofs.prove.beyond_truth; `--verbose` lists them).
The anchor beside it is PySINDy's sequentially thresholded least squares (STLSQ) on the same
weighted residuals and the same dictionary as the search (flexarm.diagnose.open_search
`linear_dictionary`), its terms written into a copy of the arm file and checked on B the same way;
and Operon's symbolic regression without a dictionary (flexarm.diagnose.proofs.anchor_operon),
checked the same way.
"""
from __future__ import annotations

import functools
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from flexarm.diagnose.proofs import generate_open as G

ACCEPT_DETECTED = 0.95
ACCEPT_LOCALISED = 0.85
ACCEPT_HELD_OUT = 0.80
ACCEPT_FALSE_ALARMS = 0.05
HELD_OUT_RATIO = 1.5          # held-out pose RMS / true pose noise that counts as modelled
# STLSQ's threshold on the coefficients of unit-norm dictionary columns, in units of the weighted
# residual's noise: a column that only fits noise gets a coefficient of about N(0, 1) in an
# orthonormal dictionary, and the largest of p such is about sqrt(2 ln p) (the universal threshold
# of Donoho and Johnstone); the factor 2 pays for the correlations of a real dictionary. Chosen on
# seed 7 (not the proof's seed): 1 and 1.5 localise one or two more of 16 cases but put terms into
# 4-6 of 6 nulls, 2 into 2 of 6, 3 misses most.
STLSQ_FACTOR = 2.0
STLSQ_ALPHA = 1e-3            # ridge of STLSQ on unit-norm columns: numerical only

@functools.cache
def arm_set() -> dict:
    """The proof's arms, loaded once per process (workers inherit them; `arm_set.cache_clear()`
    forgets them)."""
    return G.arms()


def plan(per_family: int, n_null: int, families=None):
    """(index, family, declared) of every case; each family's cases and the nulls alternate
    between a declared noise line and none. Issue 22's families (ROUND_TWO) come after the
    nulls, so the cases before them keep their indices (and draws). `families`: only those
    (and the nulls), the same cases as in the whole run."""
    old, later, kinds = tuple(G.FAMILIES), tuple(G.ROUND_TWO), tuple(G.VARIANTS)
    out = [(k * len(old) + i, f, k % 2 == 0) for k in range(per_family) for i, f in enumerate(old)]
    base = per_family * len(old)
    out += [(base + k, None, k % 2 == 0) for k in range(n_null)]
    base += n_null
    out += [(base + k * len(later) + i, f, k % 2 == 0) for k in range(per_family) for i, f in enumerate(later)]
    # the kinds of recording (two terms, sparse, pose-only, encoder noise) after those, likewise
    base += per_family * len(later)
    out += [(base + k * len(kinds) + i, f, k % 2 == 0) for k in range(per_family) for i, f in enumerate(kinds)]
    base += per_family * len(kinds)
    late = tuple(G.LATE_VARIANTS)
    out += [(base + k * len(late) + i, f, k % 2 == 0) for k in range(per_family) for i, f in enumerate(late)]
    if families:
        unknown = sorted(set(families) - set(G.PLANNED))
        if unknown:
            raise ValueError(f"unknown family {unknown[0]!r} (known: {', '.join(G.PLANNED)})")
        out = [c for c in out if c[1] is None or c[1] in families]
    return out


def localised_by(items, case) -> bool:
    """Whether, for every concealed term (two at once: both), one of `items` (dicts with the place
    keys, `depends_on`, maybe `quantity`) sits at its place and depends on its variable."""
    return all(_localised(items, place, variable) for place, variable, _ in case.truths)


def _localised(items, place, variable) -> bool:
    for f in items:
        if any(f.get(k) != v for k, v in place.items()):
            continue
        if variable is None:
            if f.get("quantity") == "gauge":
                return True
        elif variable in (f.get("depends_on") or ()):
            return True
    return False


def run_case(seed: int, index: int, family, declared: bool, size_scale: float = 1.0, concealed=None) -> dict:
    """One case scored (`concealed`: generate_open.Concealed, physics of no family of the proof)."""
    from flexarm.diagnose.diagnosis import diagnose
    from flexarm.diagnose.recording import parse_recording
    arms = arm_set()
    t0 = time.perf_counter()
    case = G.make_case(index, seed, family, declared=declared, arm_set=arms, size_scale=size_scale,
                       concealed=concealed)
    family, arm = case.family, arms[case.arm_name]
    rec_a = parse_recording(case.a.csv, arm, path=f"open-{index}-A.csv")
    res = diagnose(arm, rec_a)
    spec = [f.as_json() for f in res.findings]       # scored as the spec's JSON says them
    findings = [{k: f[k] for k in ("effect", "joint", "link", "gauge", "quantity", "expression", "depends_on",
                                   "strength", "tentative") if k in f} for f in spec]
    out = {"index": index, "family": family, "declared": declared, "arm": case.arm_name,
           "place": case.place, "variable": case.variable, "truth": case.term, "visible": case.visible,
           "physics": case.physics, "others": [{"place": p, "variable": v, "truth": t} for p, v, t in case.others],
           "strains": case.strains, "columns": list(case.columns), "poses": [case.a.n_poses, case.b.n_poses],
           "explained": bool(res.explained), "findings": findings,
           "kind": "open world" if family else "open null", "extras": beyond(spec, case),
           "detected": (not res.explained) or bool(res.findings),
           "gross_lines": list(case.a.gross_lines), "flagged_lines": list(res.flagged_lines)}
    with tempfile.TemporaryDirectory(prefix="flexarm-open-") as tmp:
        ratio, explained_b = held_out_with_improved(arm, res, case, Path(tmp) / "improved.yaml")
        out["held_out_ratio"], out["held_out_explained"] = ratio, bool(explained_b)
        out["nominal_ratio"] = pose_rms_on_b(arm, case) / G.NOISE_POSE
        if not case.null:
            truth = G.with_terms(arm, case.terms)
            out["truth_ratio"] = pose_rms_on_b(truth, case) / G.NOISE_POSE
            out["localised"] = localised_by(spec, case)
            out["terms_found"] = sum("expression" in f for f in spec)
        out["sindy"] = sindy_anchor(arm, res, case, Path(tmp) / "sindy.yaml")
        out["operon"] = operon_anchor(arm, res, case, Path(tmp) / "operon.yaml")
    # A false alarm says something must be repaired: "not explained", or a confident finding. A
    # tentative finding (issue 16: evidence below strong, not written by --improved) is counted
    # apart, as what it is: a lean of the data to check on another recording.
    out["confident_alarm"] = case.null and any(not f.get("tentative") for f in spec)
    out["false_alarm"] = case.null and (not res.explained or out["confident_alarm"])
    out["tentative_alarm"] = case.null and not out["false_alarm"] and bool(res.findings)
    out["seconds"] = time.perf_counter() - t0
    return out


def beyond(findings, case) -> list[dict]:
    """Findings away from the truth's place (on a null: every finding), as prove's extras."""
    from flexarm.diagnose.proofs.prove import finding_label
    return [{"finding": finding_label(f), "value": f.get("value"), "unit": f.get("unit", ""),
             "expression": f.get("expression"), "strength": f["strength"], "tentative": bool(f.get("tentative")),
             "delta_ebic": f["delta_ebic"]}
            for f in findings if case.null
            or all(any(f.get(k) != v for k, v in place.items()) for place, _, _ in case.truths)]


def listing(results) -> str:
    """`--verbose`: every recording with a finding beyond the truth, with what was concealed."""
    lines = []
    for r in results:
        if not r["extras"]:
            continue
        truth = f"{r['truth']['quantity']} + {r['truth']['expression']} at {r['place']}" if r["truth"] else "nothing"
        lines.append(f"case {r['index']} ({r['family'] or 'null'}, {r['arm']}, {r['poses'][0]} poses): concealed {truth}")
        for e in r["extras"]:
            what = e["expression"] or (f"{e['value']:.4g} {e['unit']}" if e["value"] is not None else "")
            lines.append(f"    beyond the truth: {e['finding']} {what} ({e['strength']}, delta EBIC "
                         f"{e['delta_ebic']:.1f}{', tentative' if e['tentative'] else ''})")
    return "\n".join(lines) if lines else "no recording came back with a finding beyond the concealed term"


def held_out_with_improved(arm, res, case, path):
    """Write the improved arm file, load it, diagnose B with it: (nominal pose RMS / noise, explained)."""
    from flexarm.derive.armfile import load_arm
    from flexarm.diagnose.diagnosis import diagnose
    from flexarm.diagnose.improved import write_improved
    from flexarm.diagnose.recording import parse_recording
    write_improved(arm, res, path)
    improved = load_arm(path)
    res_b = diagnose(improved, parse_recording(case.b.csv, improved, path=f"open-{case.index}-B.csv"))
    return res_b.rms_before["pose"] / G.NOISE_POSE, res_b.explained


def pose_rms_on_b(arm, case) -> float:
    """The pose RMS that `arm` (its effects and terms, nothing fitted) leaves on recording B."""
    from flexarm.diagnose.model import RecordingModel
    from flexarm.diagnose.recording import parse_recording
    m = RecordingModel(arm, parse_recording(case.b.csv, arm, path=f"open-{case.index}-B.csv"))
    r = m.residuals(m.base)["xy"]
    r = r[np.isfinite(r)]
    return float(np.sqrt(np.mean(r * r)))


# ----------------------------------------------------------------------------- PySINDy anchor

def dictionary_of(search):
    """(Theta, r, bases) of the open search (flexarm.diagnose.open_search), None before it exists."""
    try:
        from flexarm.diagnose.open_search import linear_dictionary
    except ImportError:
        return None
    return linear_dictionary(search)


def stlsq(theta, r):
    """PySINDy's STLSQ of the weighted residual on the dictionary: the coefficients c of the
    bases that remove it (r + Theta c ~ 0, Theta being the residual's Jacobian), zeros where
    thresholded away. The threshold is STLSQ_FACTOR * sqrt(2 ln p) on unit-norm columns."""
    import warnings

    import pysindy as ps
    theta = np.asarray(theta, dtype=float)
    r = np.asarray(r, dtype=float).ravel()
    ok = np.isfinite(r) & np.all(np.isfinite(theta), axis=1)
    theta, r = theta[ok], r[ok]
    p = theta.shape[1]
    keep = np.linalg.norm(theta, axis=0) > 0
    coef = np.zeros(p)
    if not keep.any() or not len(r):
        return coef
    threshold = STLSQ_FACTOR * math.sqrt(2.0 * math.log(max(p, 2)))
    opt = ps.STLSQ(threshold=threshold, alpha=STLSQ_ALPHA, normalize_columns=True, max_iter=50)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # "sparsity parameter is too big": all thresholded away
        opt.fit(-theta[:, keep], r)
    coef[keep] = np.asarray(opt.coef_, dtype=float).ravel()
    return coef


def named_fit(res) -> list[dict]:
    """The named-effect fit the anchors' residuals are linearised at, as arm-file entries (the
    same model as the residuals, beside which an anchor's terms are written)."""
    fit = res.search.final
    return [{"effect": c.effect, **c.place(), "value": float(v)} for c, v in zip(fit.cands, fit.values)]


def sindy_anchor(arm, res, case, path) -> dict | None:
    """STLSQ's terms with the named effects of the diagnosis, written into a copy of the arm file;
    localised as the diagnosis is, checked on B like `--improved`."""
    got = dictionary_of(res.search)
    if got is None:
        return None
    theta, r, bases = got
    coef = stlsq(theta, r)
    chosen = [(b, c) for b, c in zip(bases, coef) if c != 0.0]
    items = [{**b.place, "quantity": b.quantity, "depends_on": list(b.variables)} for b, _ in chosen]
    entries = named_fit(res) + [b.term_for(float(c)) for b, c in chosen]
    copy = G.with_terms(arm, entries, str(path))
    return {"terms": [{**b.place, "form": b.form, "coef": float(c)} for b, c in chosen],
            "localised": localised_by(items, case) if not case.null else None,
            "held_out_ratio": pose_rms_on_b(copy, case) / G.NOISE_POSE}


# ----------------------------------------------------------------------------- Operon anchor

def operon_anchor(arm, res, case, path) -> dict | None:
    """Operon's term (flexarm.diagnose.proofs.anchor_operon) with the named effects of the
    diagnosis, written into a copy of the arm file; localised and checked on B as SINDy's."""
    from flexarm.diagnose.proofs import anchor_operon as A
    if not A.available():
        return None
    terms, scored, names = A.anchor(res.search)
    items = [{k: t[k] for k in ("joint", "link", "gauge", "quantity") if k in t}
             | {"depends_on": A.variables_of(t, names)} for t in terms]
    from flexarm.errors import InputError
    try:
        ratio = pose_rms_on_b(G.with_terms(arm, named_fit(res) + terms, str(path)), case) / G.NOISE_POSE
    except InputError:          # the expression has no value somewhere on B: it predicts nothing
        ratio = math.inf
    return {"terms": terms, "places": scored,
            "localised": localised_by(items, case) if not case.null else None,
            "held_out_ratio": ratio}


# ----------------------------------------------------------------------------- the table

def _share(rs, key):
    v = [r[key] for r in rs if r.get(key) is not None]
    return sum(bool(x) for x in v), len(v)


def _within(ratios):
    v = [x for x in ratios if x is not None and math.isfinite(x)]
    return sum(x <= HELD_OUT_RATIO for x in v), len(v)


def _median(v):
    v = [x for x in v if x is not None and math.isfinite(x)]
    return float(np.median(v)) if v else None


def summarise(results) -> dict:
    concealed = [r for r in results if r["family"]]
    nulls = [r for r in results if not r["family"]]
    per = {}
    for fam in G.PLANNED:
        rs = [r for r in concealed if r["family"] == fam]
        if rs:
            per[fam] = _row(rs)
    tot = _row(concealed) if concealed else {"cases": 0}
    for label, rs in (("declared", [r for r in nulls if r["declared"]]), ("undeclared", [r for r in nulls if not r["declared"]])):
        tot[f"nulls_{label}"] = len(rs)
        tot[f"false_alarms_{label}"] = sum(r["false_alarm"] for r in rs)
        tot[f"confident_alarms_{label}"] = sum(r["confident_alarm"] for r in rs)
        tot[f"tentative_alarms_{label}"] = sum(r.get("tentative_alarm", False) for r in rs)
        tot[f"sindy_false_alarms_{label}"] = sum(bool(r["sindy"] and r["sindy"]["terms"]) for r in rs)
        tot[f"operon_false_alarms_{label}"] = sum(bool(r.get("operon") and r["operon"]["terms"]) for r in rs)
    tot["null_held_out_within"] = _within([r["held_out_ratio"] for r in nulls])
    gross = [r for r in concealed if r.get("gross_lines")]
    tot["gross_rows"] = (sum(len(set(r["gross_lines"]) & set(r["flagged_lines"])) for r in gross),
                         sum(len(r["gross_lines"]) for r in gross),
                         sum(len(set(r["flagged_lines"]) - set(r["gross_lines"])) for r in gross), len(gross))
    tot["seconds_per_case"] = float(np.mean([r["seconds"] for r in results])) if results else None
    rate = (lambda k: tot[k][0] / tot[k][1] if tot.get(k) and tot[k][1] else None)
    tot["rates"] = {"detected": rate("detected"), "localised": rate("localised"), "held_out": rate("held_out"),
                    "sindy_localised": rate("sindy_localised"), "sindy_held_out": rate("sindy_held_out"),
                    "operon_localised": rate("operon_localised"), "operon_held_out": rate("operon_held_out")}
    for label in ("declared", "undeclared"):
        n = tot[f"nulls_{label}"]
        tot["rates"][f"false_alarms_{label}"] = tot[f"false_alarms_{label}"] / n if n else None
    R = tot["rates"]
    tot["accepted"] = bool(concealed and nulls
                           and R["detected"] >= ACCEPT_DETECTED and R["localised"] >= ACCEPT_LOCALISED
                           and R["held_out"] >= ACCEPT_HELD_OUT
                           and all(R[f"false_alarms_{k}"] is None or R[f"false_alarms_{k}"] <= ACCEPT_FALSE_ALARMS
                                   for k in ("declared", "undeclared")))
    from flexarm.diagnose.proofs.prove import beyond_truth
    return {"per_family": per, "total": tot, "beyond_truth": beyond_truth(results)}


def _row(rs) -> dict:
    sindy = [r["sindy"] for r in rs if r.get("sindy")]
    return {"cases": len(rs), "detected": _share(rs, "detected"), "localised": _share(rs, "localised"),
            "held_out": _within([r["held_out_ratio"] for r in rs]),
            "median_held_out": _median([r["held_out_ratio"] for r in rs]),
            "median_nominal": _median([r["nominal_ratio"] for r in rs]),
            "median_truth": _median([r.get("truth_ratio") for r in rs]),
            "sindy_localised": _share(sindy, "localised") if sindy else None,
            "sindy_held_out": _within([s["held_out_ratio"] for s in sindy]) if sindy else None,
            "sindy_median_held_out": _median([s["held_out_ratio"] for s in sindy]),
            **_anchor_row("operon", [r["operon"] for r in rs if r.get("operon")])}


def _anchor_row(name, got) -> dict:
    """An anchor's columns; a term with no value somewhere on B (ratio inf) predicts nothing: a miss."""
    ratios = [a["held_out_ratio"] for a in got if not math.isnan(a["held_out_ratio"])]
    return {f"{name}_localised": _share(got, "localised") if got else None,
            f"{name}_held_out": (sum(x <= HELD_OUT_RATIO for x in ratios), len(ratios)) if got else None,
            f"{name}_median_held_out": float(np.median(ratios)) if ratios else None}


def table(summary) -> str:
    per, tot = summary["per_family"], summary["total"]
    f = (lambda v, spec=".2f": "-" if v is None else format(v, spec))
    frac = (lambda t: "-" if not t else f"{t[0]}/{t[1]}")
    head = (f"{'family':<21}{'cases':>6}{'detected':>9}{'localised':>10}{'held-out':>9}"
            f"{'B/noise: nominal':>17}{'improved':>9}{'truth':>7}{'| SINDy loc':>11}{'held-out':>9}{'B/noise':>8}"
            f"{'| Operon loc':>12}{'held-out':>9}{'B/noise':>8}")
    lines = [head]
    for name, p in [*per.items(), ("all", tot)]:
        if name == "all":
            lines.append("-" * len(head))
        if not p.get("cases"):
            continue
        lines.append(f"{name:<21}{p['cases']:>6}{frac(p['detected']):>9}{frac(p['localised']):>10}"
                     f"{frac(p['held_out']):>9}{f(p['median_nominal']):>17}{f(p['median_held_out']):>9}"
                     f"{f(p['median_truth']):>7}{frac(p['sindy_localised']):>11}{frac(p['sindy_held_out']):>9}"
                     f"{f(p['sindy_median_held_out']):>8}{frac(p['operon_localised']):>12}"
                     f"{frac(p['operon_held_out']):>9}{f(p['operon_median_held_out']):>8}")
    R = tot["rates"]
    pct = (lambda v: "-" if v is None else f"{v:.1%}")
    lines += ["",
              f"B/noise: median pose RMS on the held-out recording B over the true pose noise "
              f"({G.NOISE_POSE:g}); held-out counts B/noise <= {HELD_OUT_RATIO:g} with the improved arm file",
              f"detected (not called explained with nothing found): {pct(R['detected'])}   (acceptance >= {ACCEPT_DETECTED:.0%})",
              f"localised (right place, depends_on holds the true variable): {pct(R['localised'])}"
              f"   (acceptance >= {ACCEPT_LOCALISED:.0%})",
              f"held-out pose RMS within {HELD_OUT_RATIO:g}x of the noise: {pct(R['held_out'])}"
              f"   (acceptance >= {ACCEPT_HELD_OUT:.0%})"]
    for label, words in (("declared", "with a noise line"), ("undeclared", "without a noise line")):
        lines.append(f"false alarms on nulls {words}: {tot[f'false_alarms_{label}']}/{tot[f'nulls_{label}']}"
                     f" = {pct(R[f'false_alarms_{label}'])}   (acceptance <= {ACCEPT_FALSE_ALARMS:.0%}); "
                     f"{tot[f'confident_alarms_{label}']} of them with a confident finding, "
                     f"{tot[f'tentative_alarms_{label}']} more with tentative findings only"
                     + ("" if R["sindy_localised"] is None else
                        f"; SINDy put terms into {tot[f'sindy_false_alarms_{label}']}/{tot[f'nulls_{label}']}")
                     + ("" if R["operon_localised"] is None else
                        f", Operon into {tot[f'operon_false_alarms_{label}']}/{tot[f'nulls_{label}']}"))
    lines.append(f"nulls: improved arm file's held-out pose RMS within {HELD_OUT_RATIO:g}x: {frac(tot['null_held_out_within'])}")
    found, planted, other, n_gross = tot.get("gross_rows", (0, 0, 0, 0))
    if n_gross:
        lines.append(f"gross errors ({n_gross} recordings, {G.GROSS_ROWS} rows each, {G.GROSS_SIZE[0]:g}-"
                     f"{G.GROSS_SIZE[1]:g}x the noise): {found}/{planted} flagged, {other} other row(s) flagged")
    if R["sindy_localised"] is None:
        lines.append("SINDy anchor: not run (flexarm.diagnose.open_search.linear_dictionary is not there)")
    else:
        lines.append(f"SINDy anchor (pysindy STLSQ, threshold {STLSQ_FACTOR:g} sqrt(2 ln p) on unit-norm columns, same "
                     f"residuals and dictionary): localised {pct(R['sindy_localised'])}, held-out {pct(R['sindy_held_out'])}")
    lines += _operon_lines(tot, pct)
    from flexarm.diagnose.proofs.prove import beyond_table
    lines += beyond_table(summary["beyond_truth"])
    lines.append(f"mean time per case (two diagnoses and the anchor): {f(tot['seconds_per_case'], '.3g')} s")
    lines.append("ACCEPTED" if tot["accepted"] else "NOT ACCEPTED")
    return "\n".join(lines)


def _operon_lines(tot, pct) -> list[str]:
    """The Operon anchor's line, and the diagnosis against both anchors in total."""
    R = tot["rates"]
    if R["operon_localised"] is None:
        return ["Operon anchor: not run (pyoperon is not installed: pip install pyoperon)"]
    from flexarm.diagnose.proofs import anchor_operon as A
    ahead = {k: (tot[k][0] > max(tot[f"sindy_{k}"][0], tot[f"operon_{k}"][0])) for k in ("localised", "held_out")}
    return [f"Operon anchor (pyoperon, one thread, seed {A.OPERON_SEED}, Pareto front cut by BIC; one place "
            f"of {A.OPERON_PLACES} regressed, kept when the weighted residual's BIC gains > {A.OPERON_MIN_GAIN:g}): "
            f"localised {pct(R['operon_localised'])}, held-out {pct(R['operon_held_out'])}",
            "the diagnosis ahead of both anchors in total: "
            + ", ".join(f"{k.replace('_', '-')} {'yes' if v else 'no'} ({tot[k][0]} against SINDy "
                        f"{tot[f'sindy_{k}'][0]}, Operon {tot[f'operon_{k}'][0]})" for k, v in ahead.items())]
