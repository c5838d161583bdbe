"""Beyond the vocabulary: when the named effects leave structure, search the dictionary of terms.

`leftover(model, fit)` says whether anything is left after a fit, without trusting a noise level
estimated from that same residual (flexarm.diagnose.structure): the residual's correlation with
the model's variables (as before), the neighbours' smoother test, and the declared noise.

`run(search)` then extends the named search (flexarm.diagnose.search) with the term groups of
flexarm.diagnose.dictionary by the same stepwise selector (flexarm.diagnose.selector, its policy
`Open` here), the named effects not yet chosen competing in the same pool, under
the same guards: linearised screening, full nonlinear fits of the best few with everything
chosen so far, the extended BIC charged for the whole pool (named effects and groups), the
identifiability of the scaled Jacobian, and the held-out folds. A backward pass then drops any
effect or term that no longer earns its place next to the others (a joint offset standing in
for a periodic error before the error was found, say). The named effects found first stay
first: a joint offset stays a joint offset.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np

from flexarm import tolerances as tol
from flexarm.pose_variables import pose_variables
from flexarm.diagnose import dictionary as DI
from flexarm.diagnose import evidence as EV
from flexarm.diagnose import structure as ST
from flexarm.diagnose import selector as SL


def test_variables(model, fit) -> dict:
    """What the structure test smooths a residual left over in (flexarm.pose_variables, in its
    order: the smoother test keeps the first of equal shares): the angles, the torques at `fit`,
    payload (when recorded), order, extra columns. Not phi, a function of the angles whose
    neighbours the test's joint space already compares, nor dir, whose two or three values have
    no neighbours to smooth over (docs/adr/0016)."""
    return pose_variables(np.degrees(model.rec.q), tau=model.state(fit.physics).tau, phi=False,
                          payload=model.payload if model.payload_known else None, sample=model.rec.sample,
                          columns=model.rec.extra)


def leftover(model, fit, search=None) -> dict:
    """Is structure left in `fit`'s residual? ({"left", "why", "smoother", "declared", "correlation"})."""
    corr = EV.remaining_structure(search) if search is not None else []
    sm = ST.smoother_test(fit.blocks, test_variables(model, fit))
    dec = ST.declared_check(fit.blocks, model.rec.noise, model.encoder_covariance(fit.physics))
    why = []
    if corr:
        z, coord, var, r = corr[0]
        why.append(f"the {coord} residual follows {var} (r = {r:.2f})")
    weak = None
    if sm["p"] < tol.STRUCTURE_P and sm["share"] >= tol.STRUCTURE_MIN_SHARE:
        why.append(f"neighbouring poses in {sm['variable']} predict {sm['share']:.0%} of the residual "
                   f"(p = {sm['p']:.3g}, sign-flip test)")
    elif sm["p"] < tol.STRUCTURE_P:
        weak = (f"neighbouring poses in {sm['variable']} share {sm['share']:.0%} of what is left (p = {sm['p']:.3g}): "
                f"structure below {tol.STRUCTURE_MIN_SHARE:.0%} of the residual, not modelled")
    for d in dec:
        if d["excess"]:
            # the ratio itself is printed once, beside the residual's RMS (flexarm.diagnose.summary)
            why.append(f"the {d['block']} residual exceeds the declared noise (p = {d['p']:.2g})")
    return {"left": bool(why), "why": why, "smoother": sm, "declared": dec, "correlation": corr, "weak": weak}


class Open(SL.Policy):
    """The rules of the search beyond the vocabulary for the selector: term groups and the named
    effects not yet chosen, one pool; a move must earn tol.OPEN_MIN_GAIN."""
    keep = tol.OPEN_SCREEN_KEEP
    max_moves = tol.MAX_TERMS
    min_gain = tol.OPEN_MIN_GAIN
    replaces_stand_ins = True

    def __init__(self, fitter, pool: list, K: int):
        self.fitter, self.pool, self.K = fitter, pool, K

    def screen(self, sel, cur):
        """(chi-square drop minus the parameters' log n) of every move not chosen, best first; its
        start the linearised coefficients (scaled)."""
        chosen = set(cur.cands)
        fitter, sigma = self.fitter, cur.sigma
        r = fitter.weighted(cur.blocks, sigma)
        logn = math.log(max(r.size, 2))
        Jc = fitter.chord(list(cur.cands), sigma) if cur.cands else None
        out = []
        for move in (m for m in self.pool if not set(m.cands) & chosen):
            J = fitter.chord(list(move.cands), sigma)
            Jp = J - Jc @ np.linalg.lstsq(Jc, J, rcond=None)[0] if Jc is not None else J
            if not np.all(np.isfinite(Jp)) or np.linalg.norm(Jp) == 0:
                continue
            coef = np.linalg.lstsq(Jp, -r, rcond=None)[0]
            drop = float(-(r @ (Jp @ coef)))
            out.append(SL.Screened(drop - len(move.cands) * logn, move, tuple(coef)))
        out.sort(key=lambda t: -t.score)
        return out

    def shortlist(self, ranked, cur):
        """The best few, while a move's linearised gain can pay for its place in the pool."""
        pen = SL.move_price(self.K, len(SL.moves(cur.cands)))
        out = []
        for s in ranked[:self.keep]:
            if s.score - pen <= self.min_gain:
                break
            out.append(s)
        return out

    def aliases(self, best, s, ranked, trials):
        # the other moves that came within what a move must earn of the chosen one
        return SL.rivals(best, s, trials, self.min_gain)

    def removal(self, sel):
        """The first move (in the final model's order) without which the extended BIC is no worse
        and the rest stays identifiable: no longer needed next to the others."""
        cur = sel.final
        if not len(cur.cands) > 1:
            return None
        for _, cs in SL.moves(cur.cands):
            f = SL.refit(sel, cur, [c for c in cur.cands if c not in cs])
            if f.ident["identifiable"] and f.crit <= cur.crit:
                move = next((m for m in self.pool if m.cands == cs), None) or SL.Move(cs[0].label, cs)
                return (move, f, SL.held_out(self.fitter, f),
                        f"no longer needed next to the others (EBIC {f.crit - cur.crit:+.1f} without it)")
        return None


def skipped(search, why: str) -> SL.Selection:
    return SL.Selection(search.fitter, 0, search.final, search.final, search.cv_final, why=why)


def run(search) -> SL.Selection:
    """The named search `search` extended by the dictionary's term groups (the named effects not
    yet chosen competing in the same pool)."""
    model, fitter = search.model, search.fitter
    tau = model.state(search.final.physics).tau
    groups = DI.build(model, tau)
    DI.linear_columns(fitter, [b for _, bs in groups for b in bs], tau)
    pool = [SL.Move(label, tuple(b.candidate() for b in bs)) for label, bs in groups]
    pool += [SL.Move.of(c) for c in fitter.cands if c not in search.final.cands]
    K = len(fitter.cands) + len(groups)
    cur = replace(search.final)   # a copy: its crit is re-based on the pool, the named search's stays
    cur.crit = SL.criterion(cur, K)
    pol = Open(fitter, pool, K)
    sel = SL.select(pol, SL.Selection(fitter, K, cur, cur, search.cv_final))
    for _ in range(2 * pol.max_moves):       # each exchange lowers the criterion
        if not (sel.added and exchange_any(pol, sel)):
            break
        SL.backward(pol, sel)
    return sel


def exchange_any(pol: Open, sel: SL.Selection) -> bool:
    """Every move of the final model and every pair of them, named effects found first or terms,
    replaced by each of the best moves screened at the model without them (issue 22 item 3: a
    joint offset and a linear term standing in for a periodic coupling, which alone fits better;
    no one-for-one exchange gets there); the best replacement that lowers the extended BIC is
    taken when the held-out folds agree. The selector's own exchange looks at the search's steps
    only, which here are the terms: the named effects of the start are moves of the final model
    too."""
    cur, best = sel.final, None
    chosen = [cs for _, cs in SL.moves(cur.cands)]
    for out in [(m,) for m in chosen] + list(itertools.combinations(chosen, 2)):
        taken = {c for cs in out for c in cs}
        rest = [c for c in cur.cands if c not in taken]
        base = SL.refit(sel, cur, rest)
        p = SL.scaled(base, sel.fitter)
        trials = [(SL.without_stand_ins(sel, [*rest, *s.move.cands], [*p, *s.start], s.move), s)
                  for s in pol.screen(sel, base)[:pol.keep] if s.move.cands not in out]
        for f, s in trials:
            if SL.admissible(f) and f.crit < cur.crit and (best is None or f.crit < best[0].crit):
                best = (f, s, out, trials)
    if best is None:
        return False
    f, s, out, trials = best
    cv = SL.held_out(sel.fitter, f)
    olds = [next((m for m in pol.pool if m.cands == cs), None) or SL.Move(cs[0].label, cs) for cs in out]
    names = " and ".join(m.label for m in olds)
    if not cv["crit"] < sel.cv_final["crit"]:
        sel.rejected.append((s.move, f"would replace {names} (EBIC {f.crit - cur.crit:+.1f}) but not on held-out poses"))
        return False
    for old in olds:
        sel.rejected.append((old, f"exchanged for {s.move.label}: EBIC {f.crit - cur.crit:+.1f}, "
                                  f"held-out -2logL {cv['crit'] - sel.cv_final['crit']:+.1f}"))
    gone = [SL.Move(cs[0].label, cs) for cs in chosen if cs not in out and not all(c in f.cands for c in cs)]
    sel.path.append(SL.PathStep("exchange", s.move, cur.crit, f.crit, sel.cv_final["crit"], cv["crit"],
                                (*olds, *gone)))
    # graded like a forward step: against the model without it, not by the exchange's margin
    prev = SL.refit(sel, f, [c for c in f.cands if c not in s.move.cands])
    step = SL.Step(s.move, f, prev, SL.held_out(sel.fitter, prev)["crit"], cv["crit"],
                   pol.aliases(f, s, None, trials))
    sel.steps = [x for x in sel.steps if all(c in f.cands for c in x.cands)] + [step]
    sel.final, sel.cv_final = f, cv
    return True


def linear_dictionary(search):
    """The dictionary as a linear problem at the named-effect fit, for an independent sparse
    regression (the PySINDy column of `flexarm prove --open-world`): (Theta, r, bases) with Theta
    the weighted residual Jacobian of every basis (rows: weighted residual entries) and r the
    weighted residual; r + Theta c ~ 0 at the best coefficients c (scaled units)."""
    model, fitter, cur = search.model, search.fitter, search.final
    tau = model.state(cur.physics).tau
    bases = [b for _, bs in DI.build(model, tau) for b in bs]
    DI.linear_columns(fitter, bases, tau)
    theta = fitter.chord([b.candidate() for b in bases], cur.sigma)
    return theta, fitter.weighted(cur.blocks, cur.sigma), bases
