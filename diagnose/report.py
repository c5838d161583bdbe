"""The human report of `flexarm diagnose` (without --json), read from the `Diagnosis` alone."""
from __future__ import annotations

from flexarm.diagnose.result import Diagnosis, NamedFinding, TermFinding, display_rms


def report_text(res: Diagnosis) -> str:
    lines = [res.summary, ""]
    lines.append(f"recording: {res.recording} ({res.poses} poses used), arm: {res.arm}")
    for n in res.notes:
        lines.append(f"note: {n}")
    lines.append("")
    lines.append("Where the nominal model disagrees (before any fit):")
    lines.append(f"  {'coordinate':<12} {'RMS':>11}  follows (r)")
    for d in res.located:
        lines.append(f"  {d['coordinate']:<12} {display_rms(d):>11.4g}  {d['follows']} ({d['r']:+.2f})")
    lines.append("")
    sure = [f for f in res.findings if not f.tentative]
    maybe = [f for f in res.findings if f.tentative]
    if sure:
        lines.append("Findings (most important first):")
        lines += _listed(sure)
    if maybe:
        lines.append("Tentative findings (evidence below strong: the data only lean towards them; "
                     "--improved writes them only with --improved-tentative):")
        lines += _listed(maybe)
    if not res.findings:
        lines.append("Findings: none.")
    for label, why in res.rejected:
        lines.append(f"  considered, not taken: {label}: {why}")
    if res.not_identifiable:
        lines.append("  not identifiable from this recording (no signature at all): "
                     + ", ".join(res.not_identifiable))
    ident = res.identifiability
    lines.append(f"Identifiability of the final model: rank {ident['rank']} of {ident['columns']}, "
                 f"condition {ident['condition']:.3g}")
    lines.append("")
    lines.append("Top candidates at the nominal model (linearised chi-square drop):")
    for score, label in res.screening:
        lines.append(f"  {label:<34} {score:10.1f}")
    return "\n".join(lines) + "\n"


def grade_text(f: NamedFinding | TermFinding) -> str:
    """The strength beside the number it was read from (spec diagnosis.md): the EBIC change the
    finding is graded on, and the change when it entered the search where that differs."""
    graded = f.delta_ebic_graded
    when = "" if abs(graded - f.delta_ebic) < 0.05 else f"; {f.delta_ebic:.1f} when it entered"
    why = f"; {f.unresolved}" if f.unresolved else ""
    return f"delta EBIC {graded:.1f} ({f.strength}{when}{why})"


def _listed(findings) -> list[str]:
    lines = []
    for f in findings:
        where = f.place.words()
        at = f" ({where})" if where else ""
        if isinstance(f, TermFinding):
            lines.append(f"  {f.effect}{at}: {f.quantity} + {f.expression} {f.unit}, depends on "
                         f"{', '.join(f.depends_on) or 'nothing'}   {grade_text(f)}")
            lines.append(f"      {f.interpretation}")
            for move, d in f.competing:
                lines.append(f"      competes with: {move} (extended BIC {d:+.1f}: not told apart)")
            continue
        e = f.entered
        if e is None:       # a named effect the search beyond the vocabulary added with its terms
            lines.append(f"  {f.effect}{at}: {f.value:.5g} +- {f.stderr:.2g} {f.unit}   {grade_text(f)}")
            lines.append(f"      {f.evidence}")
            continue
        lines.append(f"  {f.effect}{at}: {f.value:.5g} +- {f.stderr:.2g} {f.unit}"
                     f"   delta BIC {f.delta_bic:.1f}, {grade_text(f)}, held-out -2logL "
                     f"{e.held_out[0]:.1f} -> {e.held_out[1]:.1f}")
        lines.append(f"      {f.channel} channel, {e.coordinate} most; {f.evidence}; {e.where}")
        for label, why in e.rivals:
            lines.append(f"      alias: {label}: {why}")
    return lines
