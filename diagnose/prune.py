"""After the forward search: exchange and backward elimination, until every finding earns its place.

The forward search (flexarm.diagnose.search) takes an effect when it improves the model *as it
was then*, so its first choice is made before the others are known. Two ways that goes wrong:
- the first choice is the wrong place of a pair whose signatures nearly coincide at the nominal
  model (a tip weight at link 2 for one at link 3), and a later effect patches the difference (a
  play at joint 3): *exchange* refits the final model with each finding replaced by each of the
  best candidates screened at the model without it, and takes the best replacement when both the
  extended BIC and the held-out poses improve;
- an effect chosen early is redundant once later ones are in, or only just passed because the
  extended BIC asks less of each further effect than of the first (2 log C(K, k) grows ever more
  slowly in k): *elimination* takes each finding out of the final model in turn and refits the
  rest; one whose removal makes neither the EBIC nor the held-out poses worse is dropped.
The two repeat until nothing changes. What each finding earns in the end (the EBIC of the final
model without it minus with it) is kept on its step: the evidence is graded by the smaller of
that and its gain when it was added (flexarm.diagnose.diagnosis).
"""
from __future__ import annotations

from flexarm import tolerances as tol
from flexarm.diagnose import selector as SR


def prune(s: SR.Search) -> SR.Search:
    """`s` with its findings exchanged and eliminated until each earns its place in the final model."""
    for _ in range(2 * tol.MAX_EFFECTS):      # each change lowers the EBIC or the number of effects
        changed = _exchange(s)
        if not (_eliminate(s) or changed):
            break
    for st in s.steps:
        rest = [x.cand for x in s.steps if x is not st]
        st.earned = (_refit(s.fitter, s.final, rest, s.K).crit if rest else s.nominal.crit) - s.final.crit
    return s


def _exchange(s: SR.Search) -> bool:
    if len(s.steps) < 2:
        return False      # one effect: the forward search already compared the best few by full fits
    fitter, K = s.fitter, s.K
    best = None
    for i, st in enumerate(s.steps):
        rest = [x.cand for x in s.steps if x is not st]
        base = _refit(fitter, s.final, rest, K)
        ranked = fitter.screen(base, fitter.cands)
        p = SR.scaled(base, fitter)
        trials = []
        for _, c, col in ranked[:tol.SCREEN_KEEP]:
            x0 = [*p[:i], SR.guess(base, fitter, col), *p[i:]]
            trials.append((_trial(fitter, K, [*rest[:i], c, *rest[i:]], x0, c), c, col))
        for f, c, col in trials:
            if (c != st.cand and f.ident["identifiable"] and SR.physical(f) and f.crit < s.final.crit
                    and (best is None or f.crit < best[0].crit)):
                best = (f, c, col, i, ranked, trials)
    if best is None:
        return False
    f, c, col, i, ranked, trials = best
    cv = SR.held_out(fitter, f)
    old = s.steps[i]
    if not cv["crit"] < s.cv_final["crit"]:
        s.rejected.append((c, f"would replace {old.cand.label} (EBIC {f.crit - s.final.crit:+.1f}) "
                              f"but not on held-out poses"))
        return False
    s.rejected.append((old.cand, f"exchanged for {c.label}: EBIC {f.crit - s.final.crit:+.1f}, "
                                 f"held-out -2logL {cv['crit'] - s.cv_final['crit']:+.1f}"))
    new = SR.Step(f, s.nominal, c, SR.aliases(f, c, col, ranked, trials), 0.0, 0.0)
    kept = {x.cand: x for x in s.steps}
    for gone in (x for x in s.steps if x is not old and x.cand not in f.cands):
        s.rejected.append((gone.cand, f"taken out with the exchange: unphysical beside {c.label}"))
    steps = [new if x == c else kept[x] for x in f.cands]
    s.steps, s.final, s.cv_final = _rebuild(fitter, K, s.nominal, steps, f), f, cv
    return True


def _trial(fitter, K, cands, x0, c):
    """The fit with `c` exchanged in; effects other than `c` that it leaves unphysical (a play
    that was patching the wrong place's difference, now fitted at <= 0) are taken out."""
    f = fitter.fit(cands, K, x0=x0)
    bad = [x for x, v in zip(f.cands, f.values) if x.kind.positive and not v > 0 and x != c]
    if bad:
        f = fitter.fit([x for x in cands if x not in bad], K, x0=[v for x, v in zip(cands, x0) if x not in bad])
    return f


def _eliminate(s: SR.Search) -> bool:
    fitter, K = s.fitter, s.K
    changed = False
    while len(s.steps) > 1:
        fits = {id(st): _refit(fitter, s.final, [x.cand for x in s.steps if x is not st], K) for st in s.steps}
        st = min(s.steps, key=lambda x: fits[id(x)].crit)       # the one the final model misses least
        without = fits[id(st)]
        earned = without.crit - s.final.crit
        cv = SR.held_out(fitter, without)
        if earned > 0 and cv["crit"] > s.cv_final["crit"]:
            break
        s.rejected.append((st.cand, f"taken out again: the final model without it has EBIC {-earned:+.1f} and "
                                    f"held-out -2logL {cv['crit'] - s.cv_final['crit']:+.1f}"))
        s.steps = _rebuild(fitter, K, s.nominal, [x for x in s.steps if x is not st], without)
        s.final, s.cv_final = without, cv
        changed = True
    return changed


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
