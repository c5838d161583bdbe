"""The model search of the diagnosis: screen, fit, select, check, explain.

The named search is one use of the stepwise selector (flexarm.diagnose.selector), over the
moves of the vocabulary: every effect at every place, each one move.
1. Screening: at the current model, the linearised chi-square drop of every candidate effect at
   every place (one plant solve per candidate, the effects already chosen projected out).
2. Full nonlinear fits of the best few (tol.SCREEN_KEEP), each with the effects already chosen
   (so a second effect is fitted *with* the first: pairs when one does not explain the data).
3. Selection by the extended BIC with the noise profiled out; a step is taken when it lowers it
   at all, the effects stay identifiable (rank and condition of the scaled Jacobian) and
   physical, and the held-out poses (k-fold) agree that the fit improved.
4. Aliases: candidates whose columns are collinear with the chosen one on this data
   (|cos| > tol.ALIAS_COSINE) or whose own fit is as good (EBIC within tol.ALIAS_DELTA_BIC) are
   named with the finding instead of being silently outranked.
5. Exchange and elimination (ADR 0011): each finding replaced by each of the best candidates
   screened at the model without it; a finding whose removal makes neither the EBIC nor the
   held-out poses worse is taken out (the one the final model misses least first). After a
   change the steps are rebuilt in the final model's order, so a finding's gain is what it adds
   to those before it; the evidence is graded by the smaller of that and what it earns against
   the whole final model (flexarm.diagnose.diagnosis).
6. Rows with gross errors (residual > tol.OUTLIER_Z robust sigmas under the chosen model) are
   flagged, and the search runs again without them (flexarm.diagnose.diagnosis).
"""
from __future__ import annotations

from flexarm import tolerances as tol
from flexarm.diagnose import selector as SL
from flexarm.diagnose.effects import candidates
from flexarm.diagnose.fitting import Fitter
from flexarm.diagnose.model import RecordingModel


class Named(SL.Policy):
    """The named search's rules for the selector."""
    keep = tol.SCREEN_KEEP
    max_moves = tol.MAX_EFFECTS
    min_gain = 0.0
    exchanges = True
    rebuilds = True

    def __init__(self, fitter: Fitter):
        self.fitter = fitter

    def screen(self, sel, cur):
        """Every effect not chosen, by its linearised chi-square drop (Fitter.screen)."""
        r = self.fitter.weighted(cur.blocks, cur.sigma)
        return [SL.Screened(score, SL.Move.of(c), (SL.guess(r, col),), col)
                for score, c, col in self.fitter.screen(cur, self.fitter.cands)]

    def shortlist(self, ranked, cur):
        # nothing lowers the chi-square at all, linearised: no effect is worth a full fit
        return ranked[:self.keep] if ranked and ranked[0].score > 0 else []

    def refusal(self, f, s, cur):
        if f.ident["identifiable"] and not SL.physical(f):
            return f"fitted value {f.value_of(s.move.cand):.3g} is unphysical (must be positive)"
        if not f.ident["identifiable"]:
            return (f"not identifiable with {', '.join(x.label for x in cur.cands) or 'the nominal model'} "
                    f"(condition {f.ident['condition']:.3g})")
        return None

    def aliases(self, best, s, ranked, trials):
        return SL.aliases(best, s, ranked, trials)

    def removal(self, sel):
        """The finding the final model misses least, unless both the EBIC and the held-out poses
        are worse without it."""
        if len(sel.steps) <= 1:
            return None
        fits = {id(st): SL.refit(sel, sel.final, [c for x in sel.steps if x is not st for c in x.cands])
                for st in sel.steps}
        st = min(sel.steps, key=lambda x: fits[id(x)].crit)
        without = fits[id(st)]
        earned = without.crit - sel.final.crit
        cv = SL.held_out(self.fitter, without)
        if earned > 0 and cv["crit"] > sel.cv_final["crit"]:
            return None
        return (st.move, without, cv, f"taken out again: the final model without it has EBIC {-earned:+.1f} and "
                                      f"held-out -2logL {cv['crit'] - sel.cv_final['crit']:+.1f}")


def run(model: RecordingModel) -> SL.Selection:
    cands = candidates(model.n, model.rec.has_strain)
    fitter = Fitter(model, cands)
    K = len(fitter.cands)
    nominal = fitter.fit([], K)
    sel = SL.Selection(fitter, K, nominal, nominal, SL.held_out(fitter, nominal), unidentifiable=list(fitter.dead))
    return SL.select(Named(fitter), sel)
