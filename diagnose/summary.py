"""The summary prose of a diagnosis: what was left out, the evidence, the residuals, cautions.

Read from the `Diagnosis` alone (flexarm.diagnose.result), before its summary is set."""
from __future__ import annotations

from flexarm.diagnose.result import Diagnosis, NamedFinding, TermFinding


def _fmt(v):
    return f"{v:.4g}"


def _describe(f: NamedFinding | TermFinding) -> str:
    if isinstance(f, TermFinding):      # what was left out, and what it depends on, in one sentence
        dep = ", ".join(f.depends_on) or "nothing recorded"
        return (f"{f.effect.replace('_', ' ')} ({f.quantity.replace('_', ' ')} at {f.place.words()}, "
                f"depending on {dep}: {f.expression} {f.unit}, up to {_fmt(f.value)}; "
                f"{f.strength} evidence): {f.interpretation}")
    s = f"{f.effect.replace('_', ' ')}" + "".join(f" {k} {v}" for k, v in f.place.items())
    s += f" = {_fmt(f.value)} +- {f.stderr:.2g} {f.unit} ({f.strength} evidence)"
    if f.aliases:
        s += (" (the data cannot tell it apart from " + ", ".join(f.aliases) + ")")
    return s


def summary_text(d: Diagnosis, declared=None) -> str:
    """`d.noise`: per channel, the noise estimated from the residual; `declared`: per residual block
    with a declared noise, the residual's RMS in its declared standard deviations (encoders
    included: flexarm.diagnose.structure.declared_check), printed instead of the estimate."""
    declared = declared or {}
    findings, remaining = d.findings, d.remaining
    before, after, held, noise = d.rms_before, d.rms_after, d.held_out, d.noise
    L = d.units.get("length", "")
    parts = []
    if remaining:
        z, coord, var, r = remaining[0]
        still = (f"the {coord} residual still follows {var} (r = {r:.2f})" if var else coord)
        parts.append(f"No effect of the library explains the whole mismatch: after the best fit {still}."
                     + (" The effects below explain only part of it and may stand in for the missing physics."
                        if findings else ""))
    elif not findings:
        parts.append("The model explains this recording within its noise: no left-out effect improves "
                     "the fit by more than the extended BIC asks for.")
    if findings:
        sure = [_describe(f) for f in findings if not f.tentative]
        maybe = [_describe(f) for f in findings if f.tentative]
        if sure:
            parts.append(("Partial fit: " if remaining else "The model leaves out ") + "; and ".join(sure) + ".")
        if maybe:
            parts.append(("Tentatively also" if sure else "The model may leave out") + " (the data only lean "
                         "towards it; check it on another recording): " + "; and ".join(maybe) + ".")
        f0 = findings[0]
        if isinstance(f0, NamedFinding) and f0.entered is not None:
            parts.append(f"Evidence: in the {f0.channel} channel ({f0.entered.coordinate} most), {f0.evidence}; "
                         f"{f0.entered.where}.")
        else:
            parts.append(f"Evidence: in the {f0.channel} channel, {f0.evidence}.")
    pieces = []
    for ch, block, u in (("pose", "xy", L), ("phi", "phi", "deg"), ("strain", "strain", "microstrain")):
        if ch in before:
            level = (f"{declared[block]:.2f} times the declared noise" if block in declared
                     else f"noise {noise.get(ch, float('nan')):.3g}")
            pieces.append(f"{ch} RMS {before[ch]:.3g} -> {after[ch]:.3g} {u} (held out {held.get(ch, float('nan')):.3g}, "
                          f"{level})")
    parts.append("Residuals: " + "; ".join(pieces) + ".")
    if d.rigid_links and not d.strains and findings:
        parts.append(f"Caution: link(s) {', '.join(map(str, d.rigid_links))} have no stiffness in the arm file "
                     f"and the recording has no strains, so their sag is not in the model and these effects "
                     f"absorb it (a sag looks like clockwise joint offsets and shorter links).")
    npar = d.parameters
    if findings and d.poses < 5 * (npar + 1):
        parts.append(f"Only {d.poses} poses for {npar} parameter(s): treat the sizes as indications.")
    if findings and not remaining:
        parts.append("What is left is noise.")
    return " ".join(parts)
