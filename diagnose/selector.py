"""The stepwise selection both searches use (docs/adr/0015-open-world-search-and-selector.md).

A *move* is what a step adds or removes: a named effect at its place, or a group of dictionary
terms (a harmonic's sine and cosine) taken as one. The named search (flexarm.diagnose.search,
then .prune) and the search beyond the vocabulary (.open_search) select moves by the same rules,
kept here: the extended BIC over moves (`criterion`; with named effects only, one parameter per
move, it is selection.ebic), the price of one more move (`move_price`), the Gauss-Newton start of
a screened move (`guess`), positivity (`physical`), aliases, and the held-out folds
(`held_out`, computed by the fitter once per fit). `Step` and `Search` are the selection path of
the named search.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from flexarm import tolerances as tol
from flexarm.diagnose import selection as S
from flexarm.diagnose.effects import Candidate
from flexarm.diagnose.fitting import Fit, Fitter
from flexarm.diagnose.model import RecordingModel


def moves(cands) -> list[tuple]:
    """The chosen moves of a fit: each named effect alone, each term group as one."""
    out, seen = [], {}
    for c in cands:
        key = (c.term.quantity, c.term.index, c.term.group) if c.term is not None else c
        if key not in seen:
            seen[key] = len(out)
            out.append([key, [c]])
        else:
            out[seen[key]][1].append(c)
    return [(k, tuple(v)) for k, v in out]


def criterion(fit: Fit, K: int) -> float:
    """Extended BIC: parameters pay log n each, and choosing m moves of K pays 2 gamma log C(K, m)."""
    flat = {b: fit.blocks[b].ravel() for b in fit.blocks}
    n = S.n_obs(flat)
    m = len(moves(fit.cands))
    return (S.neg2loglik(flat) + len(fit.cands) * math.log(max(n, 2))
            + 2.0 * tol.EBIC_GAMMA * S.log_binom(max(K, m), m))


def move_price(K: int, m: int) -> float:
    """What the extended BIC charges for the (m+1)-th move of K beyond the parameters' log n."""
    return 2.0 * tol.EBIC_GAMMA * (S.log_binom(K, m + 1) - S.log_binom(K, m))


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




def physical(fit: Fit) -> bool:
    """A play, a joint spring, a shear flexibility, a missing weight cannot be negative (registry)."""
    return all(v > 0 for c, v in zip(fit.cands, fit.values) if c.kind.positive)


def scaled(fit: Fit, fitter: Fitter):
    """A fit's values in the fitter's scaled units (where its steps and Jacobians live)."""
    return [v / fitter.scales[c] for c, v in zip(fit.cands, fit.values)]


def guess(cur: Fit, fitter: Fitter, col):
    # r(p) ~ r + J p is minimised at p = -(J.r)/(J.J): the Gauss-Newton step from zero.
    r = fitter.weighted(cur.blocks, cur.sigma)
    jj = float(col @ col)
    return 0.0 if jj == 0 else -float(col @ r) / jj


def aliases(best: Fit, c, col, ranked, trials):
    out = []
    for score, other, ocol in ranked:
        if other == c:
            continue
        cos = S.cosine(col, ocol)
        if abs(cos) > tol.ALIAS_COSINE:
            out.append((other, f"same signature on this data (|cos| = {abs(cos):.4f})"))
    named = {o for o, _ in out}
    for f, other, _ in trials:
        if (other != c and other not in named and f.ident["identifiable"] and physical(f)
                and f.crit - best.crit < tol.ALIAS_DELTA_BIC):
            out.append((other, f"fits as well (EBIC {f.crit - best.crit:+.1f})"))
    return out


def held_out(fitter: Fitter, fit: Fit) -> dict:
    """k-fold: every pose predicted by a fit of the same effects that did not see it."""
    return fitter.held_out(fit)
