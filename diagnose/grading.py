"""The last word on a finding's grade: what it earns in the final model, and what the recording resolves.

A finding's strength (Kass & Raftery's reading of an extended-BIC change, flexarm.diagnose.result)
is first read from how the search took it. Two things can only be known at the end:

- what it earns next to everything finally chosen: the final model without the finding's move
  (a named effect, or a term group) refitted, its extended BIC against the final one. The grade
  is the weaker of the two readings, for every finding: the named search's own (the selector already
  grades by the smaller of the forward gain and what a finding earns in the named model), the
  effects the search beyond the vocabulary added (a step of their own there) and the terms. A
  forward gain of -33.5 that earns nothing once the rest is in is weak, not very strong.
- what the recording resolves: a finding whose largest effect on the residuals is below the
  noise of the channel it shows in (the declared noise where the recording declares it, else
  the fit's estimate), or, for a joint angle, below the encoders' resolution (the finer of the
  recorded angles' decimal step and the declared encoder noise), cannot be told from the noise
  by its size, whatever its evidence: it is tentative, graded positive at most.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from flexarm.diagnose.result import CONFIDENT, GRADES, NamedFinding, TermFinding, strength
from flexarm.diagnose.effects import Candidate
from flexarm.diagnose.selector import moves

# the grade a finding the recording does not resolve keeps at most
UNRESOLVED_GRADE = "positive"
# largest change of the residuals over the channel's noise below which a size is not resolved
RESOLVED_NOISE_RATIO = 1.0
# named effects whose size is a joint angle: value -> the angle it moves a joint by (deg)
_ANGLE_SIZE = {"joint_offset": lambda v: abs(v), "joint_backlash": lambda v: abs(v) / 2.0}
_BLOCK_NOISE = {"xy": ("x", "y"), "phi": ("phi",), "strain": ("eps",)}


def regrade(findings, search, osr) -> tuple:
    """`findings` (NamedFinding, TermFinding) with strength and tentative read again as above."""
    final, _, fitter = _final(search, osr)
    earned = osr.earned if osr is not None and osr.added else {}
    step = {c: st for st in (osr.steps if osr is not None else ()) for c in st.cands}
    step_enc = encoder_step(search.model.rec)
    out = []
    for f in findings:
        cs = _move_of(f, final)
        num = f.delta_ebic_graded
        if cs is not None and cs in earned:
            st = step.get(cs[0])
            if isinstance(f, NamedFinding) and f.entered is None and st is not None:
                # an effect the search beyond the vocabulary added: its own step there is its entry
                num = float(st.fit.crit - st.prev.crit)
            num = max(num, -earned[cs])
        grade = strength(num)
        why = unresolved_why(f, cs, fitter, final, search.model.rec, step_enc) if cs is not None else ""
        if why:
            grade = _weaker(grade, UNRESOLVED_GRADE)
        tentative = f.tentative or grade not in CONFIDENT or bool(why)
        graded_on = None if abs(num - f.delta_ebic_graded) < 1e-12 else num
        if (grade, tentative, graded_on, why) != (f.strength, f.tentative, None, ""):
            f = replace(f, strength=grade, tentative=tentative, unresolved=why,
                        graded_on=graded_on if graded_on is not None else f.graded_on)
        out.append(f)
    return tuple(out)


def _final(search, osr):
    if osr is not None and osr.added:
        return osr.final, osr.K, search.fitter
    return search.final, search.K, search.fitter


def _weaker(a: str, b: str) -> str:
    return GRADES[max(GRADES.index(a), GRADES.index(b))]


def _move_of(f, fit):
    """The candidates of `fit` a finding stands for (its move), or None."""
    for key, cs in moves(fit.cands):
        c = cs[0]
        if isinstance(f, NamedFinding) and c.term is None:
            if c == Candidate(f.effect, **f.place.as_dict()):
                return cs
        elif isinstance(f, TermFinding) and c.term is not None:
            if (c.term.quantity, c.term.group, c.term.place) == (f.quantity, f.term_group, f.place.as_dict()):
                return cs
    return None


def resolved(f, cs, fitter, fit, rec, step_deg) -> bool:
    """Whether the recording resolves finding `f` (candidates `cs` of `fit`) by its size."""
    return not unresolved_why(f, cs, fitter, fit, rec, step_deg)


def unresolved_why(f, cs, fitter, fit, rec, step_deg) -> str:
    """Why the recording does not resolve finding `f` by its size ("" when it does)."""
    size = _angle_size(f)
    if size is not None and step_deg > 0 and size < step_deg:
        return f"its {size:.3g} deg is below the encoders' resolution ({step_deg:.3g} deg)"
    largest, where = 0.0, ""
    for b, sigma in block_noise(fit, rec).items():
        d = 0.0
        for c in cs:
            col = fitter.raw_column(c).get(b)
            if col is not None:
                d = d + np.nan_to_num(col) * (fit.value_of(c) / fitter.scales[c])
        ratio = float(np.max(np.abs(d))) / sigma if sigma > 0 else 0.0
        if ratio > largest:
            largest, where = ratio, b
    if largest < RESOLVED_NOISE_RATIO:
        return (f"its largest effect is {largest:.2f} times the noise of the {where or 'pose'} residual: "
                "below what the recording resolves")
    return ""


def _angle_size(f) -> float | None:
    """The joint angle (deg) a finding moves a joint by, where its size is one."""
    if isinstance(f, NamedFinding) and f.effect in _ANGLE_SIZE:
        return _ANGLE_SIZE[f.effect](f.value)
    if isinstance(f, TermFinding) and f.quantity == "joint_angle":
        return abs(f.value)
    return None


def block_noise(fit, rec) -> dict:
    """The noise of each residual block: declared where the recording declares it, else the fit's."""
    declared = rec.noise or {}
    out = {}
    for b, sigma in fit.sigma.items():
        given = [declared[k] for k in _BLOCK_NOISE.get(b, ()) if k in declared]
        out[b] = float(np.mean(given)) if given else float(sigma)
    return out


def encoder_step(rec) -> float:
    """The encoders' resolution (deg): the decimal step of the recorded angles, or the declared
    encoder noise where that is coarser; 0 when neither says."""
    q = np.degrees(np.asarray(rec.q, dtype=float))
    q = q[np.isfinite(q)]
    step = 0.0
    if q.size:
        for k in range(0, 7):
            s = q * 10.0 ** k
            if np.all(np.abs(s - np.round(s)) < 1e-6 * np.maximum(1.0, np.abs(s)) + 1e-6):
                step = 10.0 ** -k
                break
    declared = rec.noise or {}
    enc = [v for k, v in declared.items() if k == "q" or (k.startswith("q") and k[1:].isdigit())]
    if enc:
        step = max(step, float(np.degrees(max(enc))))
    return step
