"""The model search of the diagnosis: screen, fit, select, check, explain.

1. Screening: at the current model, the linearised chi-square drop of every candidate effect at
   every place (one plant solve per candidate, the effects already chosen projected out).
2. Full nonlinear fits of the best few, each with the effects already chosen (so a second
   effect is fitted *with* the first: pairs when one does not explain the data).
3. Selection by the extended BIC with the noise profiled out; a step is taken only if the
   effects stay identifiable (rank and condition of the scaled Jacobian) and the held-out poses
   (k-fold) agree that the fit improved.
4. Aliases: candidates whose columns are collinear with the chosen one on this data
   (|cos| > tol.ALIAS_COSINE) or whose own fit is as good (EBIC within tol.ALIAS_DELTA_BIC) are
   named with the finding instead of being silently outranked.
5. Rows with gross errors (residual > tol.OUTLIER_Z robust sigmas under the chosen model) are
   flagged, and the search runs again without them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flexarm import tolerances as tol
from flexarm.diagnose import selection as S
from flexarm.diagnose.effects import Candidate, candidates
from flexarm.diagnose.model import RecordingModel
from flexarm.diagnose.fitting import Fit, Fitter


@dataclass
class Step:
    fit: Fit                      # the model after this step
    prev: Fit
    cand: Candidate
    aliases: list                 # [(Candidate, reason)]
    cv_prev: float
    cv_new: float
    earned: float | None = None   # EBIC of the final model without this effect minus with it (prune)


@dataclass
class Search:
    model: RecordingModel
    fitter: Fitter
    nominal: Fit
    final: Fit
    steps: list[Step]
    K: int
    cv_final: dict
    rejected: list = field(default_factory=list)    # (Candidate, why) of steps not taken
    unidentifiable: list = field(default_factory=list)


def run(model: RecordingModel) -> Search:
    cands = candidates(model.n, model.rec.has_strain)
    fitter = Fitter(model, cands)
    K = len(fitter.cands)
    nominal = fitter.fit([], K)
    cur = nominal
    cv_cur = held_out(fitter, cur)
    steps, rejected = [], []
    for _ in range(tol.MAX_EFFECTS):
        ranked = fitter.screen(cur, fitter.cands)
        if not ranked or ranked[0][0] <= 0:
            break
        trials = []
        for score, c, col in ranked[:tol.SCREEN_KEEP]:
            guess = _guess(cur, fitter, col)
            x0 = [*scaled(cur, fitter), guess]
            f = fitter.fit([*cur.cands, c], K, x0=x0)
            trials.append((f, c, col))
        ok = [t for t in trials if t[0].ident["identifiable"] and _physical(t[0])]
        for f, c, _ in trials:
            if not f.crit < cur.crit:
                continue          # not an improvement anyway: nothing to report
            if f.ident["identifiable"] and not _physical(f):
                rejected.append((c, f"fitted value {f.value_of(c):.3g} is unphysical (must be positive)"))
            if not f.ident["identifiable"]:
                rejected.append((c, f"not identifiable with {', '.join(x.label for x in cur.cands) or 'the nominal model'} "
                                    f"(condition {f.ident['condition']:.3g})"))
        if not ok:
            break
        best, c, col = min(ok, key=lambda t: t[0].crit)
        if not best.crit < cur.crit:
            break
        cv_new = held_out(fitter, best)
        if not cv_new["crit"] < cv_cur["crit"]:
            rejected.append((c, "improves the fit but not on held-out poses"))
            break
        aliases = _aliases(best, c, col, ranked, trials)
        steps.append(Step(best, cur, c, aliases, cv_cur["crit"], cv_new["crit"]))
        cur, cv_cur = best, cv_new
    from flexarm.diagnose.prune import prune     # prune builds on this module's Search and held_out
    return prune(Search(model, fitter, nominal, cur, steps, K, cv_cur, rejected, list(fitter.dead)))


def _physical(fit: Fit) -> bool:
    """A play, a joint spring, a shear flexibility, a missing weight cannot be negative (registry)."""
    return all(v > 0 for c, v in zip(fit.cands, fit.values) if c.kind.positive)


def scaled(fit: Fit, fitter: Fitter):
    """A fit's values in the fitter's scaled units (where its steps and Jacobians live)."""
    return [v / fitter.scales[c] for c, v in zip(fit.cands, fit.values)]


def _guess(cur: Fit, fitter: Fitter, col):
    # r(p) ~ r + J p is minimised at p = -(J.r)/(J.J): the Gauss-Newton step from zero.
    r = fitter.weighted(cur.blocks, cur.sigma)
    jj = float(col @ col)
    return 0.0 if jj == 0 else -float(col @ r) / jj


def _aliases(best: Fit, c, col, ranked, trials):
    out = []
    for score, other, ocol in ranked:
        if other == c:
            continue
        cos = S.cosine(col, ocol)
        if abs(cos) > tol.ALIAS_COSINE:
            out.append((other, f"same signature on this data (|cos| = {abs(cos):.4f})"))
    named = {o for o, _ in out}
    for f, other, _ in trials:
        if (other != c and other not in named and f.ident["identifiable"] and _physical(f)
                and f.crit - best.crit < tol.ALIAS_DELTA_BIC):
            out.append((other, f"fits as well (EBIC {f.crit - best.crit:+.1f})"))
    return out


def held_out(fitter: Fitter, fit: Fit) -> dict:
    """k-fold: every pose predicted by a fit of the same effects that did not see it."""
    return fitter.held_out(fit)
