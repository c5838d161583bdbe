"""Backward elimination after the forward search: every finding must earn its place in the final model.

The forward search (flexarm.diagnose.search) takes an effect when it improves the model *as it
was then*. An effect chosen early can become redundant once later ones are in (it stood in for
part of them), and the extended BIC asks less of each further effect than of the first
(2 log C(K, k) grows ever more slowly in k). So when the search stops, each finding is taken out
of the final model in turn and the rest refitted; a finding whose removal makes neither the
extended BIC nor the held-out poses worse is dropped, and the pass repeats until every finding
that is left earns its place against all the others. What each one earns there (the EBIC
without it minus the EBIC with it) is kept on its step: the evidence is graded by the smaller
of that and its gain when it was added (flexarm.diagnose.diagnosis).
"""
from __future__ import annotations

from flexarm.diagnose import search as SR


def prune(s: SR.Search) -> SR.Search:
    """`s` with the findings that do not earn their place in the final model taken out."""
    fitter, K = s.fitter, s.K
    steps, final, cv = list(s.steps), s.final, s.cv_final
    while len(steps) > 1:
        fits = {id(st): _refit(fitter, final, [x.cand for x in steps if x is not st], K) for st in steps}
        st = min(steps, key=lambda x: fits[id(x)].crit)       # the one the final model misses least
        without = fits[id(st)]
        earned = without.crit - final.crit
        cv_without = SR.held_out(fitter, without)
        if earned > 0 and cv_without["crit"] > cv["crit"]:
            break
        s.rejected.append((st.cand, f"taken out again: the final model without it has EBIC {-earned:+.1f} and "
                                    f"held-out -2logL {cv_without['crit'] - cv['crit']:+.1f}"))
        steps = _rebuild(fitter, K, s.nominal, [x for x in steps if x is not st], without)
        final, cv = without, cv_without
    for st in steps:
        rest = [x.cand for x in steps if x is not st]
        st.earned = (_refit(fitter, final, rest, K).crit if rest else s.nominal.crit) - final.crit
    s.steps, s.final, s.cv_final = steps, final, cv
    return s


def _refit(fitter, final, cands, K):
    """The final model without some effects, started from the final values of the rest."""
    x0 = [v for c, v in zip(final.cands, SR.scaled(final, fitter)) if c in cands]
    return fitter.fit(cands, K, x0=x0)


def _rebuild(fitter, K, nominal, kept, final):
    """The forward steps again with the kept effects only, in their order (each fit with those before it)."""
    out, prev, cv_prev = [], nominal, SR.held_out(fitter, nominal)["crit"]
    for i, st in enumerate(kept):
        fit = final if i == len(kept) - 1 else _refit(fitter, final, [x.cand for x in kept[:i + 1]], K)
        cv_new = SR.held_out(fitter, fit)["crit"]
        out.append(SR.Step(fit, prev, st.cand, st.aliases, cv_prev, cv_new))
        prev, cv_prev = fit, cv_new
    return out
