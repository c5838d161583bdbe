"""`flexarm diagnose ARM.yaml RECORDING.csv [--json] [--plot FILE.png] [--improved FILE.yaml]`

Compares a recording with the model of the arm file, finds where they disagree, names the
physics left out, fits it on the full model and shows the fit improve
(../shared/spec/diagnosis.md). The search itself is flexarm.sim.search; this module runs it
(twice when rows with gross errors had to be flagged), and writes the report, the JSON, the plot
and the improved arm file.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from flexarm import jsonout, outpaths
from flexarm import tolerances as tol
from flexarm.sim import evidence as EV
from flexarm.sim import search as SR
from flexarm.sim import selection as S
from flexarm.sim.effects import RecordingModel, unit


@dataclass
class Result:
    search: SR.Search
    findings: list[dict]
    explained: bool
    rms_before: dict
    rms_after: dict
    held_out: dict
    noise: dict
    summary: str
    located: list[dict]
    flagged_lines: list[int] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    evidence: list[dict] = field(default_factory=list)
    remaining: list = field(default_factory=list)

    def as_json(self) -> dict:
        out = {"explained": self.explained, "findings": self.findings,
               "residual_rms_before": self.rms_before, "residual_rms_after": self.rms_after,
               "held_out_rms_after": self.held_out, "noise_estimate": self.noise,
               "summary": self.summary}
        fit = self.search.final
        out["identifiability"] = {"rank": fit.ident["rank"], "condition": _finite(fit.ident["condition"]),
                                  "parameters": fit.ident["columns"]}
        out["where"] = [{"coordinate": d["coordinate"], "rms_before": _display(d), "follows": d["follows"],
                         "r": _finite(d["r"])} for d in self.located]
        out["flagged_rows"] = {"lines": self.flagged_lines, "why": f"residual above {tol.OUTLIER_Z:g} robust sigmas"}
        out["not_identifiable"] = [c.label for c in self.search.unidentifiable]
        out["notes"] = self.notes
        return out


def _display(d) -> float:
    """A located coordinate's RMS in the report's units (length, deg, microstrain)."""
    return {"strain": d["rms"] * 1e6, "phi": math.degrees(d["rms"])}.get(d["block"], d["rms"])


def _finite(v):
    return v if isinstance(v, (int, float)) and math.isfinite(v) else None


def diagnose(arm, rec) -> Result:
    notes = list(rec.notes)
    model = RecordingModel(arm, rec)
    if model.rigid_links:
        notes.append("link(s) " + ", ".join(map(str, model.rigid_links)) + " have no EI in the arm file: "
                     + ("their deflections come from the strains through Z" if rec.has_strain else
                        "without strains their deflections cannot be computed and are taken as zero (rigid)"))
    if not model.payload_known:
        notes.append(f"the recording has no payload column: the arm file's payload ({arm.payload:g}) is assumed"
                     + ("; no strain channel" if rec.has_strain else ""))
    search = SR.run(model)
    flagged = np.zeros(rec.n, dtype=bool)
    for _ in range(2):
        z = EV.row_z(search.final)
        bad = z > tol.OUTLIER_Z
        if not bad.any():
            break
        if bad.sum() > tol.OUTLIER_MAX_SHARE * rec.n:
            notes.append(f"{int(bad.sum())} of {rec.n} rows lie beyond {tol.OUTLIER_Z:g} robust sigmas, more than "
                         f"{tol.OUTLIER_MAX_SHARE:.0%} of the rows: taken as heavy-tailed noise, none was left out")
            break
        keep = np.flatnonzero(~flagged)[~bad]
        flagged[np.flatnonzero(~flagged)[bad]] = True
        model = RecordingModel(arm, rec.subset(keep), plant=model.plant)
        search = SR.run(model)
    if flagged.any():
        notes.append(f"{int(flagged.sum())} row(s) with gross errors left out of the fit (lines "
                     + ", ".join(str(int(x)) for x in rec.lines[flagged]) + ")")
    res = _result(search, notes, [int(x) for x in rec.lines[flagged]])
    if search.model.rec.n <= tol.STABILITY_MAX_ROWS and res.findings:
        _stability(search, res)
    return res


def _stability(search: SR.Search, res: Result) -> None:
    """Few poses: how often each finding survives leaving one pose out (a jackknife of the search)."""
    model = search.model
    N = model.rec.n
    seen = {}
    for i in range(N):
        sub = RecordingModel(model.arm, model.rec.subset(np.delete(np.arange(N), i)), plant=model.plant)
        for c in SR.run(sub).final.cands:
            seen[c] = seen.get(c, 0) + 1
    for f, c in zip(res.findings, search.final.cands):
        f["leave_one_out"] = f"{seen.get(c, 0)}/{N}"
    others = sorted(((k, c) for c, k in seen.items() if c not in search.final.cands), key=lambda t: -t[0])
    text = "; ".join(f"{c.label} {f['leave_one_out']}" for f, c in zip(res.findings, search.final.cands))
    res.summary += f" Leaving one pose out, the search finds {text}"
    if others:
        res.summary += " (also picked: " + ", ".join(f"{c.label} {k}/{N}" for k, c in others[:3]) + ")"
    res.summary += "."


def _rms(blocks) -> dict:
    out = {}
    for b, r in blocks.items():
        v = r[np.isfinite(r)]
        if not v.size:
            continue
        rms = float(np.sqrt(np.mean(v * v)))
        if b == "xy":
            out["pose"] = rms
        elif b == "phi":
            out["phi"] = math.degrees(rms)
        else:
            out["strain"] = rms * 1e6
    return out


def _noise(fit) -> dict:
    out = {}
    for b, r in fit.blocks.items():
        s = S.robust_sigma(r.ravel(), dof=len(fit.cands))
        if not math.isfinite(s):
            continue
        out[{"xy": "pose", "phi": "phi", "strain": "strain"}[b]] = (
            s if b == "xy" else math.degrees(s) if b == "phi" else s * 1e6)
    return out


def _result(search: SR.Search, notes, flagged_lines) -> Result:
    arm = search.model.arm
    findings, evid = [], []
    for step in search.steps:
        c = step.cand
        ev = EV.evidence(search, step)
        evid.append(ev)
        k = step.fit.cands.index(c)
        f = {"effect": c.effect, **c.place(), "value": float(step.fit.values[k]),
             "unit": unit(c.effect, arm.units), "stderr": float(step.fit.stderr[k]),
             "delta_bic": float(step.fit.bic - step.prev.bic), "delta_ebic": float(step.fit.crit - step.prev.crit),
             "channel": ev["channel"], "coordinate": ev["coordinate"], "where": ev["where"],
             "variable": ev["variable"],
             # A rival chosen later as an effect of its own is no longer an alternative.
             "aliases": [a.label for a, _ in step.aliases if a not in search.final.cands],
             "alias_reasons": [why for a, why in step.aliases if a not in search.final.cands],
             "evidence": ev["text"], "strength": strength(step.fit.crit - step.prev.crit)}
        findings.append(f)
    # Values of earlier findings move when later ones join: report the final joint fit.
    fin = search.final
    for f, c in zip(findings, fin.cands):
        k = fin.cands.index(c)
        f["value"], f["stderr"] = float(fin.values[k]), float(fin.stderr[k])
    remaining = EV.remaining_structure(search)
    explained = not remaining
    rms_before, rms_after = _rms(search.nominal.blocks), _rms(fin.blocks)
    held = _rms(search.cv_final["blocks"])
    noise = _noise(fin)
    located = EV.locate(search)
    summary = _summary(search, findings, remaining, rms_before, rms_after, held, noise, located)
    return Result(search, findings, explained, rms_before, rms_after, held, noise, summary, located,
                  flagged_lines, notes, evid, remaining)


def strength(delta: float) -> str:
    """Kass & Raftery's (1995) reading of a BIC difference, applied to the extended BIC."""
    d = -delta
    return ("very strong" if d > 10 else "strong" if d > 6 else "positive" if d > 2 else "weak")


def _fmt(v):
    return f"{v:.4g}"


def _summary(search, findings, remaining, before, after, held, noise, located) -> str:
    arm = search.model.arm
    L = arm.units.get("length", "")
    parts = []
    if remaining:
        z, coord, var, r = remaining[0]
        parts.append(f"No effect of the library explains the whole mismatch: after the best fit the {coord} "
                     f"residual still follows {var} (r = {r:.2f})."
                     + (" The effects below explain only part of it and may stand in for the missing physics."
                        if findings else ""))
    elif not findings:
        parts.append("The model explains this recording within its noise: no left-out effect improves "
                     "the fit by more than the extended BIC asks for.")
    if findings:
        descr = []
        for f in findings:
            s = f"{f['effect'].replace('_', ' ')}" + "".join(f" {k} {f[k]}" for k in ("joint", "link", "gauge") if k in f)
            s += f" = {_fmt(f['value'])} +- {f['stderr']:.2g} {f['unit']} ({f['strength']} evidence)"
            if f["aliases"]:
                s += (" (the data cannot tell it apart from " + ", ".join(f["aliases"]) + ")")
            descr.append(s)
        lead = ("Partial fit: " if remaining else "The model leaves out ") + "; and ".join(descr) + "."
        parts.append(lead)
        f0 = findings[0]
        parts.append(f"Evidence: in the {f0['channel']} channel ({f0['coordinate']} most), {f0['evidence']}; "
                     f"{f0['where']}.")
    pieces = []
    for ch, u in (("pose", L), ("phi", "deg"), ("strain", "microstrain")):
        if ch in before:
            pieces.append(f"{ch} RMS {before[ch]:.3g} -> {after[ch]:.3g} {u} (held out {held.get(ch, float('nan')):.3g}, "
                          f"noise {noise.get(ch, float('nan')):.3g})")
    parts.append("Residuals: " + "; ".join(pieces) + ".")
    model = search.model
    if model.rigid_links and not model.rec.has_strain and findings:
        parts.append(f"Caution: link(s) {', '.join(map(str, model.rigid_links))} have no stiffness in the arm file "
                     f"and the recording has no strains, so their sag is not in the model and these effects "
                     f"absorb it (a sag looks like clockwise joint offsets and shorter links).")
    npar = len(search.final.cands)
    if findings and model.rec.n < 5 * (npar + 1):
        parts.append(f"Only {model.rec.n} poses for {npar} parameter(s): treat the sizes as indications.")
    if findings and not remaining:
        parts.append("What is left is noise.")
    return " ".join(parts)


# --------------------------------------------------------------------------- outputs

def report_text(res: Result) -> str:
    s = res.search
    lines = [res.summary, ""]
    lines.append(f"recording: {s.model.rec.path} ({s.model.rec.n} poses used), arm: {s.model.arm.path or s.model.arm.name}")
    for n in res.notes:
        lines.append(f"note: {n}")
    lines.append("")
    lines.append("Where the nominal model disagrees (before any fit):")
    lines.append(f"  {'coordinate':<12} {'RMS':>11}  follows (r)")
    for d in res.located:
        lines.append(f"  {d['coordinate']:<12} {_display(d):>11.4g}  {d['follows']} ({d['r']:+.2f})")
    lines.append("")
    if res.findings:
        lines.append("Findings (most important first):")
        for f, st in zip(res.findings, s.steps):
            where = ", ".join(f"{k} {f[k]}" for k in ("joint", "link", "gauge") if k in f)
            lines.append(f"  {f['effect']}{' (' + where + ')' if where else ''}: {f['value']:.5g} +- {f['stderr']:.2g} {f['unit']}"
                         f"   delta BIC {f['delta_bic']:.1f}, delta EBIC {f['delta_ebic']:.1f} ({f['strength']}), held-out -2logL "
                         f"{st.cv_prev:.1f} -> {st.cv_new:.1f}")
            lines.append(f"      {f['channel']} channel, {f['coordinate']} most; {f['evidence']}; {f['where']}")
            for a, why in st.aliases:
                lines.append(f"      alias: {a.label}: {why}")
    else:
        lines.append("Findings: none.")
    for c, why in s.rejected:
        lines.append(f"  considered, not taken: {c.label}: {why}")
    if s.unidentifiable:
        lines.append("  not identifiable from this recording (no signature at all): "
                     + ", ".join(c.label for c in s.unidentifiable))
    ident = s.final.ident
    lines.append(f"Identifiability of the final model: rank {ident['rank']} of {ident['columns']}, "
                 f"condition {ident['condition']:.3g}")
    lines.append("")
    lines.append("Top candidates at the nominal model (linearised chi-square drop):")
    for score, c, _ in s.fitter.screen(s.nominal, s.fitter.cands)[:6]:
        lines.append(f"  {c.label:<34} {score:10.1f}")
    return "\n".join(lines) + "\n"


def improved_text(arm, res: Result) -> str:
    """The arm file plus the fitted effects, readable by `simulate` and `diagnose`."""
    try:
        data = yaml.safe_load(arm.source_bytes.decode("utf-8")) if arm.source_bytes else {}
    except yaml.YAMLError:
        data = {}
    effects = list(data.get("effects") or [])
    for f in res.findings:
        e = {"effect": f["effect"], **{k: f[k] for k in ("joint", "link", "gauge") if k in f},
             "value": float(f"{f['value']:.6g}"), "unit": f["unit"], "stderr": float(f"{f['stderr']:.3g}"),
             "note": f"fitted by flexarm diagnose on {Path(res.search.model.rec.path).name}"}
        effects.append(e)
    data["effects"] = effects
    head = (f"# {arm.name} with the effects diagnosed from {Path(res.search.model.rec.path).name}\n"
            f"# (written by flexarm diagnose; the effects' physics is in flexarm.sim.plant)\n")
    return head + yaml.safe_dump(data, sort_keys=False)


def write_improved(arm, res: Result, path) -> None:
    outpaths.write_file("--improved", path, lambda p: Path(p).write_text(improved_text(arm, res)))


def plot(res: Result, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    evid = res.evidence
    n = max(1, len(evid))
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4.2), squeeze=False)
    if not evid:
        ax = axes[0, 0]
        d = max(res.located, key=lambda d: abs(d["z"]))
        var = res.search.model.variables()[d["follows"]] if d["follows"] else np.arange(res.search.model.rec.n)
        r = res.search.nominal.blocks[d["block"]]
        k = [x["coordinate"] for x in res.located if x["block"] == d["block"]].index(d["coordinate"])
        ax.plot(var, r[:, k], ".", color="0.4")
        ax.set_xlabel(d["follows"])
        ax.set_ylabel(f"{d['coordinate']} residual")
        ax.set_title("no finding: largest residual coordinate")
    for ax, ev, f in zip(axes[0], evid, res.findings):
        ok = ev["ok"]
        ax.plot(ev["x"][ok], ev["before"][ok], "o", ms=4, color="tab:red", alpha=0.7, label="before")
        ax.plot(ev["x"][ok], ev["after"][ok], "o", ms=4, color="tab:blue", alpha=0.7, label="after")
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_xlabel(ev["variable"])
        ax.set_ylabel(f"{ev['shown_as']} [{ev['unit']}]")
        where = ", ".join(f"{k} {f[k]}" for k in ("joint", "link", "gauge") if k in f)
        ax.set_title(f"{f['effect']} {where}: {f['value']:.3g} {f['unit']}", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- CLI

def add_arguments(p):
    p.add_argument("arm", help="arm file (YAML)")
    p.add_argument("recording", help="recording (CSV)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument("--plot", metavar="FILE.png", help="draw residuals before and after against the explaining variable")
    p.add_argument("--improved", metavar="FILE.yaml", help="write the arm file with the fitted effects")


def run(args) -> int:
    from flexarm.derive.armfile import load_arm
    from flexarm.sim.recording import load_recording
    inputs = (args.arm, args.recording)
    if args.improved:       # checked before the search: a bad path must not cost a diagnosis
        outpaths.check_file("--improved", args.improved, inputs=inputs)
    if args.plot:
        outpaths.check_file("--plot", args.plot, suffixes=outpaths.PLOT_SUFFIXES, inputs=inputs)
    arm = load_arm(args.arm)
    rec = load_recording(args.recording, arm)
    res = diagnose(arm, rec)
    report = res.as_json()
    jsonout.check_finite(report, args.recording)
    if args.improved:
        write_improved(arm, res, args.improved)
    if args.plot:
        outpaths.write_file("--plot", args.plot, lambda p: plot(res, p))
    if args.json:
        jsonout.emit(report, args.recording)
    else:
        sys.stdout.write(report_text(res))
        if args.improved:
            sys.stdout.write(f"improved model written to {args.improved}\n")
        elif res.findings:
            sys.stdout.write("(--improved FILE.yaml writes the arm file with these effects, for simulate and diagnose)\n")
    return 0
