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

from flexarm import tolerances as tol
from flexarm.diagnose.effects import candidates
from flexarm.diagnose.fitting import Fitter
from flexarm.diagnose.model import RecordingModel
from flexarm.diagnose.prune import prune
from flexarm.diagnose.selector import Search, Step, aliases, guess, held_out, physical, scaled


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
            start = guess(cur, fitter, col)
            x0 = [*scaled(cur, fitter), start]
            f = fitter.fit([*cur.cands, c], K, x0=x0)
            trials.append((f, c, col))
        ok = [t for t in trials if t[0].ident["identifiable"] and physical(t[0])]
        for f, c, _ in trials:
            if not f.crit < cur.crit:
                continue          # not an improvement anyway: nothing to report
            if f.ident["identifiable"] and not physical(f):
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
        named = aliases(best, c, col, ranked, trials)
        steps.append(Step(best, cur, c, named, cv_cur["crit"], cv_new["crit"]))
        cur, cv_cur = best, cv_new
    return prune(Search(model, fitter, nominal, cur, steps, K, cv_cur, rejected, list(fitter.dead)))
