"""The diagnosis of one recording: run the search, flag gross errors, gather the result.

Compares a recording with the model of the arm file, finds where they disagree, names the
physics left out, fits it on the full model and shows the fit improve
(../shared/spec/diagnosis.md). The search itself is flexarm.diagnose.search; this module runs it
(twice when rows with gross errors had to be flagged) and builds the `Diagnosis`
(flexarm.diagnose.result: typed findings, frozen) that the report (flexarm.diagnose.report), the
summary prose (.summary), the plot (.plot) and the improved arm file (.improved) read; the
command is flexarm.diagnose.command.
"""
from __future__ import annotations

import math
from dataclasses import replace
from functools import partial

import numpy as np

from flexarm import tolerances as tol
from flexarm.diagnose import evidence as EV
from flexarm.diagnose import grading as GR
from flexarm.diagnose import open_result as OR
from flexarm.diagnose import open_search as OS
from flexarm.diagnose import search as SR
from flexarm.diagnose import selector as SL
from flexarm.diagnose import selection as S
from flexarm.diagnose.effects import depends_on, unit, with_values
from flexarm.diagnose.model import RecordingModel
from flexarm.diagnose.result import CONFIDENT, Diagnosis, Entered, NamedFinding, strength
from flexarm.diagnose.summary import summary_text
from flexarm.sim import lockstep
from flexarm.vocabulary import BLOCKS


def diagnose(arm, rec) -> Diagnosis:
    """The pipeline: the recording's model, the named search (again without rows with gross
    errors), what it leaves, the search beyond the vocabulary (its rows re-examined with its
    terms), the result."""
    model = RecordingModel(arm, rec)
    base = list(rec.notes) + _model_notes(arm, rec, model)
    notes = list(base)
    search, flagged = _search_without_gross_errors(arm, rec, model, notes)
    _terms_note(arm, notes)
    left = OS.leftover(search.model, search.final, search)
    osr = _beyond_vocabulary(search, left, notes)
    if osr is not None and osr.added:
        search, flagged, left, osr, notes = _gross_errors_with_terms(
            arm, rec, model, base, (search, flagged, left, osr, notes))
    res = result_of(search, notes, [int(x) for x in rec.lines[flagged]], osr, left)
    if search.model.rec.n <= tol.STABILITY_MAX_ROWS and res.findings and not (osr and osr.added):
        res = _stability(search, res)
    return res


def _terms_note(arm, notes) -> None:
    if arm.terms:
        notes.append("the arm file's term(s) are part of the nominal model: "
                     + "; ".join(f"{t.effect} ({t.quantity}, {t.expression})" for t in arm.terms))


def _model_notes(arm, rec, model) -> list[str]:
    notes = []
    if model.rigid_links:
        notes.append("link(s) " + ", ".join(map(str, model.rigid_links)) + " have no EI in the arm file: "
                     + ("their deflections come from the strains through Z" if rec.has_strain else
                        "without strains their deflections cannot be computed and are taken as zero (rigid)"))
    if not model.payload_known:
        notes.append(f"the recording has no payload column: the arm file's payload ({arm.payload:g}) is assumed"
                     + ("; no strain channel" if rec.has_strain else ""))
    return notes


def _search_without_gross_errors(arm, rec, model, notes):
    """The named search; rows beyond tol.OUTLIER_Z robust sigmas are flagged and it runs again
    without them (twice at most, and not when they are too many to be gross errors)."""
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
        notes.append(_flagged_note(rec, flagged))
    return search, flagged


def _flagged_note(rec, flagged) -> str:
    return (f"{int(flagged.sum())} row(s) with gross errors left out of the fit (lines "
            + ", ".join(str(int(x)) for x in rec.lines[flagged]) + ")")


def _gross_errors_with_terms(arm, rec, model, base, run):
    """The rows re-examined under the model with the terms (issue 22 item 4): the named model
    flags a row its missing term throws far (the term's largest values are where it is best
    seen), and a term can hide a gross error. Every row of the recording is measured against the
    open search's final model by the named search's rule (tol.OUTLIER_Z robust sigmas, at most
    tol.OUTLIER_MAX_SHARE of the rows, else heavy-tailed noise and none is left out); when the set
    of flagged rows changes, both searches run again without the new set (twice at most). A rerun
    that finds no term keeps the first result: without a term the named model's flags stand."""
    search, flagged, left, osr, notes = run
    for _ in range(2):
        fin = osr.final
        z = EV.blocks_row_z(model.residuals(with_values(model.base, fin.cands, fin.values)), len(fin.cands))
        bad = z > tol.OUTLIER_Z
        if np.array_equal(bad, flagged):
            break
        if bad.sum() > tol.OUTLIER_MAX_SHARE * rec.n:
            notes.append(f"with the term(s), {int(bad.sum())} of {rec.n} rows lie beyond {tol.OUTLIER_Z:g} robust "
                         f"sigmas, more than {tol.OUTLIER_MAX_SHARE:.0%} of the rows: taken as heavy-tailed noise, "
                         "the rows flagged before stay out")
            break
        again = list(base) + [_reexamined_note(rec, flagged, bad)] + ([_flagged_note(rec, bad)] if bad.any() else [])
        sub = RecordingModel(arm, rec.subset(np.flatnonzero(~bad)), plant=model.plant)
        s2 = SR.run(sub)
        _terms_note(arm, again)
        l2 = OS.leftover(s2.model, s2.final, s2)
        o2 = _beyond_vocabulary(s2, l2, again)
        if o2 is None or not o2.added:
            notes.append(_reexamined_note(rec, flagged, bad) + "; but run again so, the search beyond the "
                         "vocabulary finds no term: the named model's flags stand")
            break
        search, flagged, left, osr, notes = s2, bad, l2, o2, again
    return search, flagged, left, osr, notes


def _reexamined_note(rec, before, after) -> str:
    back, out = np.flatnonzero(before & ~after), np.flatnonzero(after & ~before)
    parts = []
    if back.size:
        parts.append("line(s) " + ", ".join(str(int(x)) for x in rec.lines[back])
                     + f" are within {tol.OUTLIER_Z:g} robust sigmas and return to the fit")
    if out.size:
        parts.append("line(s) " + ", ".join(str(int(x)) for x in rec.lines[out])
                     + f" lie beyond {tol.OUTLIER_Z:g} robust sigmas and are left out")
    return "every row re-examined with the term(s) in the model: " + "; ".join(parts)


def _beyond_vocabulary(search, left, notes):
    """The search beyond the vocabulary, when structure is left or named effects may stand in
    for a term (an offset for a weak periodic error: the dictionary competes with them, and the
    backward pass keeps whichever explains better); None when it does not run."""
    N = search.model.rec.n
    if N < tol.OPEN_MIN_ROWS and not left["left"]:
        notes.append(f"{N} poses: too few to test what the named effects leave for structure "
                     f"or to search terms beyond the vocabulary (that needs {tol.OPEN_MIN_ROWS}); no term is proposed")
    if not left["left"] and search.steps and N >= tol.OPEN_MIN_ROWS:
        return OS.run(search)
    if not left["left"]:
        return None
    if N >= tol.OPEN_MIN_ROWS:
        return OS.run(search)
    osr = OS.skipped(search, f"{N} poses are too few for the search beyond the vocabulary "
                             f"(it needs {tol.OPEN_MIN_ROWS})")
    notes.append(f"structure is left ({left['why'][0]}), but {osr.why}: no term is proposed")
    return osr


def _stability(search: SL.Selection, res: Diagnosis) -> Diagnosis:
    """Few poses: how often each finding survives leaving one pose out (a jackknife of the search)."""
    model = search.model
    N = model.rec.n
    # The N searches are independent: they take turns, their plant solves solved together
    # (flexarm.sim.lockstep; each gets the numbers it would get alone).
    subs = [model.subset(np.delete(np.arange(N), i)) for i in range(N)]
    seen = {}
    for final in lockstep.run([partial(_final_effects, sub) for sub in subs]):
        for c in final:
            seen[c] = seen.get(c, 0) + 1
    findings = [replace(f, leave_one_out=f"{seen.get(c, 0)}/{N}") for f, c in zip(res.findings, search.final.cands)]
    others = sorted(((k, c) for c, k in seen.items() if c not in search.final.cands), key=lambda t: -t[0])
    text = "; ".join(f"{c.label} {f.leave_one_out}" for f, c in zip(findings, search.final.cands))
    summary = res.summary + f" Leaving one pose out, the search finds {text}"
    if others:
        summary += " (also picked: " + ", ".join(f"{c.label} {k}/{N}" for k, c in others[:3]) + ")"
    return replace(res, findings=tuple(findings) + res.findings[len(findings):], summary=summary + ".")


def _final_effects(model: RecordingModel):
    return SR.run(model).final.cands


def _rms(blocks) -> dict:
    out = {}
    for b, r in blocks.items():
        v = r[np.isfinite(r)]
        if not v.size:
            continue
        rms = float(np.sqrt(np.mean(v * v)))
        out[BLOCKS[b].report] = BLOCKS[b].display(rms)
    return out


def _noise(fit) -> dict:
    out = {}
    for b, r in fit.blocks.items():
        s = S.robust_sigma(r.ravel(), dof=len(fit.cands))
        if not math.isfinite(s):
            continue
        out[BLOCKS[b].report] = BLOCKS[b].display(s)
    return out


def result_of(search: SL.Selection, notes, flagged_lines, osr=None, left=None) -> Diagnosis:
    """The result of a finished named search and, when it ran, the search beyond the vocabulary."""
    findings, evid = _named_findings(search)
    fin = search.final
    remaining = EV.remaining_structure(search)
    held_blocks = search.cv_final["blocks"]
    if osr is not None and osr.added:
        findings, evid = _with_terms(search, osr, findings, evid, notes)
        fin = osr.final
        left = OR.still_left(search, osr)
        remaining = [(0.0, w, "", 0.0) for w in left["why"]]
        held_blocks = osr.cv_final["blocks"]
    elif left is not None and left["left"] and not remaining:
        remaining = [(0.0, w, "", 0.0) for w in left["why"]]
    findings = GR.regrade(findings, search, osr)
    if left is not None:
        if left.get("weak"):
            notes.append(left["weak"])
        for d in left["declared"]:
            if d["suspicious"]:
                notes.append(f"the {d['block']} residual is only {d['ratio']:.2f} times the declared noise: "
                             "the declaration looks too large")
    model, named = search.model, search.final
    res = Diagnosis(
        findings=tuple(findings), explained=not remaining, rms_before=_rms(search.start.blocks),
        rms_after=_rms(fin.blocks), held_out=_rms(held_blocks), noise=_noise(fin), summary="",
        located=tuple(EV.locate(search)), flagged_lines=tuple(flagged_lines), notes=tuple(notes),
        evidence=tuple(evid), remaining=tuple(remaining),
        screening=tuple((score, c.label) for score, c, _ in search.fitter.screen(search.start, search.fitter.cands)[:6]),
        identifiability=dict(named.ident), not_identifiable=tuple(c.label for c in search.unidentifiable),
        rejected=tuple((m.label, why) for m, why in search.rejected), recording=model.rec.path,
        poses=model.rec.n, arm=str(model.arm.path or model.arm.name), units=dict(model.arm.units),
        rigid_links=tuple(model.rigid_links), strains=bool(model.rec.has_strain), parameters=len(named.cands),
        search=search)
    declared = {d["block"]: d["ratio"] for d in (left or {}).get("declared", ())}
    return replace(res, summary=summary_text(res, declared))


def _named_findings(search: SL.Selection):
    """A finding and its evidence per step of the named search, valued by the final joint fit
    (values of earlier findings move when later ones join)."""
    arm, fin = search.model.arm, search.final
    findings, evid = [], []
    for i, step in enumerate(search.steps):
        c = step.cand
        ev = EV.evidence(search, step)
        evid.append(ev)
        # the final fit lists the steps' effects in their order
        at, k = (fin, i) if i < len(fin.cands) else (step.fit, step.fit.cands.index(c))
        graded = _graded(step)
        grade = strength(graded)
        entered = Entered(coordinate=ev["coordinate"], where=ev["where"], variable=ev["variable"],
                          delta_ebic_final=float(-step.earned) if step.earned is not None else None,
                          delta_ebic_graded=float(graded), held_out=(step.cv_prev, step.cv_new),
                          rivals=tuple((a.move.label, a.why) for a in step.aliases))
        # A rival chosen later as an effect of its own is no longer an alternative.
        rivals = [a for a in step.aliases if a.move.cand not in fin.cands]
        findings.append(NamedFinding(
            effect=c.effect, place=c.where, value=float(at.values[k]), unit=unit(c.effect, arm.units),
            stderr=float(at.stderr[k]), depends_on=tuple(depends_on(c, search.model.n)),
            delta_bic=float(step.fit.bic - step.prev.bic), delta_ebic=float(step.fit.crit - step.prev.crit),
            channel=ev["channel"], evidence=ev["text"], strength=grade,
            # Below "strong" the data only lean towards the effect: a repair to check, not to make.
            tentative=grade not in CONFIDENT,
            aliases=tuple(a.move.label for a in rivals), alias_reasons=tuple(a.why for a in rivals),
            entered=entered))
    return findings, evid


# A named effect the search beyond the vocabulary added beside its terms has no step of its own
# to be graded on: it is reported as positive evidence (tentative), "chosen with the terms".
WITH_TERMS = "positive"


def _with_terms(search: SL.Selection, osr, findings, evid, notes):
    """The named findings the search beyond the vocabulary kept (valued by its final fit), the
    named effects it added, and its terms."""
    arm = search.model.arm
    terms, tevid, folded = OR.term_findings(search, osr, arm.units)
    fin = osr.final
    kept = []
    for f, c, ev in zip(findings, search.final.cands, evid):
        if c in fin.cands and c not in folded:
            k = fin.cands.index(c)
            kept.append((replace(f, value=float(fin.values[k]), stderr=float(fin.stderr[k])), ev))
        elif c in folded:
            notes.append(f"{c.label} is folded into the term at its place (a centred variable's constant)")
        else:
            notes.append(f"{c.label}, found first, is no longer needed once the term(s) are in the model")
    for c in fin.cands:       # named effects the open search added
        if c.term is None and c not in search.final.cands and c not in folded:
            k = fin.cands.index(c)
            kept.append((NamedFinding(
                effect=c.effect, place=c.where, value=float(fin.values[k]), unit=unit(c.effect, arm.units),
                stderr=float(fin.stderr[k]), depends_on=tuple(depends_on(c, search.model.n)), delta_bic=0.0,
                delta_ebic=0.0, channel="pose", evidence="chosen with the terms", strength=WITH_TERMS,
                tentative=WITH_TERMS not in CONFIDENT), None))
    return [f for f, _ in kept] + terms, [e for _, e in kept] + tevid


def _graded(step) -> float:
    """The smaller of what a finding gained when the search took it and what it earns against the
    whole final model (flexarm.diagnose.selector: `earned`), as an EBIC change."""
    fwd = step.fit.crit - step.prev.crit
    return fwd if step.earned is None else max(fwd, -step.earned)
