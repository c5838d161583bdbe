"""The human report of `flexarm diagnose` (without --json)."""
from __future__ import annotations

from flexarm.diagnose.diagnosis import Result, display_rms
from flexarm.vocabulary import Place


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
        lines.append(f"  {d['coordinate']:<12} {display_rms(d):>11.4g}  {d['follows']} ({d['r']:+.2f})")
    lines.append("")
    steps = {(st.cand.effect, tuple(sorted(st.cand.place().items()))): st for st in s.steps}
    pairs = [(f, steps.get((f["effect"], tuple(sorted(Place.of(f).items())))))
             for f in res.findings]
    sure = [(f, st) for f, st in pairs if not f["tentative"]]
    maybe = [(f, st) for f, st in pairs if f["tentative"]]
    if sure:
        lines.append("Findings (most important first):")
        lines += _listed(sure)
    if maybe:
        lines.append("Tentative findings (evidence below strong: the data only lean towards them; "
                     "--improved writes them only with --improved-tentative):")
        lines += _listed(maybe)
    if not res.findings:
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
    for score, c in res.screening:
        lines.append(f"  {c.label:<34} {score:10.1f}")
    return "\n".join(lines) + "\n"


def _grade(f) -> str:
    """The strength beside the number it was read from (spec diagnosis.md): the EBIC change the
    finding is graded on, and the change when it entered the search where that differs."""
    graded = f.get("delta_ebic_graded", f["delta_ebic"])
    entered = "" if abs(graded - f["delta_ebic"]) < 0.05 else f"; {f['delta_ebic']:.1f} when it entered"
    return f"delta EBIC {graded:.1f} ({f['strength']}{entered})"


def _listed(pairs) -> list[str]:
    lines = []
    for f, st in pairs:
        where = Place.of(f).words()
        if "quantity" in f or st is None:       # a term, or a named effect the open search added
            lines.append(f"  {f['effect']}{' (' + where + ')' if where else ''}"
                         + (f": {f['quantity']} + {f['expression']} {f['unit']}, depends on "
                            f"{', '.join(f['depends_on']) or 'nothing'}" if "quantity" in f else
                            f": {f['value']:.5g} +- {f['stderr']:.2g} {f['unit']}")
                         + f"   {_grade(f)}")
            lines.append(f"      {f.get('interpretation', f['evidence'])}")
            continue
        lines.append(f"  {f['effect']}{' (' + where + ')' if where else ''}: {f['value']:.5g} +- {f['stderr']:.2g} {f['unit']}"
                     f"   delta BIC {f['delta_bic']:.1f}, {_grade(f)}, held-out -2logL "
                     f"{st.cv_prev:.1f} -> {st.cv_new:.1f}")
        lines.append(f"      {f['channel']} channel, {f['coordinate']} most; {f['evidence']}; {f['where']}")
        for a, why in st.aliases:
            lines.append(f"      alias: {a.label}: {why}")
    return lines
