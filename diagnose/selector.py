"""The stepwise selection of both searches (docs/adr/0015-open-world-search-and-selector.md).

A *move* is what a step adds or removes: a named effect at its place, or a group of dictionary
terms (a harmonic's sine and cosine) taken as one. `select(policy, sel)` is the one loop of the
named search (flexarm.diagnose.search) and of the search beyond the vocabulary
(flexarm.diagnose.open_search):

1. forward: the moves are screened at the current model (linearised, what is chosen projected
   out); the shortlisted ones are fitted on the full model with everything chosen so far; the
   best by the extended BIC over moves (`criterion`) is taken when it earns the policy's gain,
   the fit stays identifiable and physical, and the held-out folds (computed by the fitter)
   agree; its aliases are named with it;
2. once a move was taken, until nothing changes: *exchange* (each chosen move replaced by each
   of the best screened at the model without it, when the policy exchanges) and *backward
   elimination* (the policy's test: which move the final model no longer needs);
3. what each move earns in the final model: the final model without it refitted (`earned`).

The forward search takes a move when it improves the model *as it was then*, so its first
choice is made before the others are known: it may be the wrong place of a pair whose
signatures nearly coincide at the nominal model (a tip weight at link 2 for one at link 3,
with a later play patching the difference), which the exchange mends; or a move chosen early
is redundant once later ones are in, or only just passed because the extended BIC asks less of
each further move than of the first (2 log C(K, m) grows ever more slowly in m), which the
elimination takes out again (ADR 0011).

The result is a `Selection`: the final fit, the `Step` of each of its moves (how it entered),
the path (every move added, exchanged or removed, with the criterion and the held-out -2 log L
before and after: `PathStep`) and what was refused and why. A `Policy` holds what differs
between the two uses: how moves are screened and which are fitted, what a move must earn, how a
refused trial is told, which moves are a chosen one's aliases, whether a named effect turned
unphysical beside a new move is replaced in the forward step, whether moves are exchanged and
the steps rebuilt, and the backward test.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial

from flexarm import tolerances as tol
from flexarm.diagnose import selection as S
from flexarm.diagnose.fitting import Fit, Fitter
from flexarm.sim import lockstep


# ---------------------------------------------------------------- moves and the criterion
@dataclass(frozen=True)
class Move:
    """What a step adds or removes: one named effect, or a group of dictionary terms."""
    label: str
    cands: tuple

    @classmethod
    def of(cls, c) -> Move:
        """The move of one candidate (a named effect at its place)."""
        return cls(c.label, (c,))

    @property
    def cand(self):
        """The candidate of a one-candidate move (a named effect)."""
        return self.cands[0]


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


def physical(fit: Fit) -> bool:
    """A play, a joint spring, a shear flexibility, a missing weight cannot be negative (registry)."""
    return all(v > 0 for c, v in zip(fit.cands, fit.values) if c.kind.positive)


def admissible(fit: Fit) -> bool:
    """A fit a step may take: its effects identifiable and physical."""
    return fit.ident["identifiable"] and physical(fit)


def scaled(fit: Fit, fitter: Fitter):
    """A fit's values in the fitter's scaled units (where its steps and Jacobians live)."""
    return [v / fitter.scales[c] for c, v in zip(fit.cands, fit.values)]


def guess(r, col) -> float:
    """The Gauss-Newton start of a screened move of one column `col` at the weighted residual `r`:
    r(p) ~ r + col p is least at p = -(col.r)/(col.col)."""
    jj = float(col @ col)
    return 0.0 if jj == 0 else -float(col @ r) / jj


def held_out(fitter: Fitter, fit: Fit) -> dict:
    """k-fold: every pose predicted by a fit of the same effects that did not see it."""
    return fitter.held_out(fit)


# ---------------------------------------------------------------- the selection's records
@dataclass(frozen=True)
class Alias:
    """A move the data do not tell apart from a chosen one, and why."""
    move: Move
    why: str
    delta: float | None = None        # its full fit's extended BIC above the chosen one's (when fitted)


@dataclass
class Screened:
    """A move as the screening ranks it at a model."""
    score: float
    move: Move
    start: tuple                      # its parameters' start, scaled: the linearised best step
    column: object = None             # its weighted column, the chosen ones projected out (one-column moves)


@dataclass
class Step:
    """How a move of the final model entered: the model before and after, the held-out -2 log L."""
    move: Move
    fit: Fit                          # the model after this step
    prev: Fit
    cv_prev: float
    cv_new: float
    aliases: tuple = ()               # Alias
    earned: float | None = None       # extended BIC of the final model without this move minus with it

    @property
    def cand(self):
        return self.move.cand

    @property
    def cands(self) -> tuple:
        return self.move.cands

    @property
    def label(self) -> str:
        return self.move.label


@dataclass(frozen=True)
class PathStep:
    """One change of the model on the selection's way: a move added, exchanged in, or removed."""
    action: str                       # "add", "exchange" (for `replaced`), "remove"
    move: Move
    crit_before: float
    crit_after: float
    cv_before: float
    cv_after: float
    replaced: tuple = ()              # the moves an exchange took out


@dataclass
class Selection:
    fitter: Fitter
    K: int                            # moves in the pool (the extended BIC's K)
    start: Fit                        # where the selection started (the named search: the nominal model)
    final: Fit
    cv_final: dict
    steps: list = field(default_factory=list)            # Step per move of `final`, in its order
    path: list = field(default_factory=list)             # PathStep
    rejected: list = field(default_factory=list)         # (Move, why) of moves not taken or taken out
    unidentifiable: list = field(default_factory=list)   # candidates without a signature on this data
    earned: dict = field(default_factory=dict)           # candidates of a move of `final` -> what it earns
    why: str = ""                                        # why a selection did not run ("" when it ran)

    @property
    def model(self):
        return self.fitter.model

    @property
    def added(self) -> bool:
        """Whether the forward pass took a move (else `final` is `start`)."""
        return any(p.action == "add" for p in self.path)


class Policy:
    """What differs between the uses of the selector; a use overrides what it needs."""
    keep = tol.SCREEN_KEEP            # screened moves fitted fully at most (exchange: exactly these)
    max_moves = tol.MAX_EFFECTS       # forward steps at most
    min_gain = 0.0                    # what a move must lower the extended BIC by
    replaces_stand_ins = False        # forward: refit without named effects turned unphysical
    exchanges = False                 # exchange chosen moves after the forward pass
    rebuilds = False                  # re-measure the steps in the final model's order after a change

    def screen(self, sel: Selection, cur: Fit) -> list[Screened]:
        """The moves worth a look at `cur`, best first."""
        raise NotImplementedError

    def shortlist(self, ranked: list[Screened], cur: Fit) -> list[Screened]:
        """The screened moves a forward step fits on the full model."""
        return ranked[:self.keep]

    def refusal(self, f: Fit, s: Screened, cur: Fit) -> str | None:
        """Why a trial that lowers the criterion is not taken (None: nothing to report)."""
        return None if f.ident["identifiable"] else (
            f"not identifiable with the model so far (condition {f.ident['condition']:.3g})")

    def aliases(self, best: Fit, s: Screened, ranked, trials) -> tuple:
        return rivals(best, s, trials, tol.ALIAS_DELTA_BIC)

    def removal(self, sel: Selection):
        """The backward test: (move, final model without it, its held-out folds, why) or None."""
        return None


# ---------------------------------------------------------------- the loop
def select(pol: Policy, sel: Selection) -> Selection:
    """Forward steps, then exchange and elimination until each move earns its place."""
    forward(pol, sel)
    if sel.added:
        backward(pol, sel)
    return sel


def forward(pol: Policy, sel: Selection) -> None:
    for _ in range(pol.max_moves):
        cur = sel.final
        ranked = pol.screen(sel, cur)
        short = pol.shortlist(ranked, cur)
        trials = list(zip(lockstep.run([partial(trial, sel, cur, s, pol.replaces_stand_ins) for s in short]), short))
        for f, s in trials:
            why = pol.refusal(f, s, cur) if f.crit < cur.crit else None
            if why:
                sel.rejected.append((s.move, why))
        ok = [t for t in trials if admissible(t[0])]
        if not ok:
            return
        best, s = min(ok, key=lambda t: t[0].crit)
        if not best.crit < cur.crit - pol.min_gain:
            if best.crit < cur.crit:
                sel.rejected.append((s.move, f"improves the extended BIC by only {cur.crit - best.crit:.1f} "
                                             f"(a move must earn {pol.min_gain:g} here: very strong evidence)"))
            return
        cv = held_out(sel.fitter, best)
        if not cv["crit"] < sel.cv_final["crit"]:
            sel.rejected.append((s.move, "improves the fit but not on held-out poses"))
            return
        sel.steps.append(Step(s.move, best, cur, sel.cv_final["crit"], cv["crit"], pol.aliases(best, s, ranked, trials)))
        sel.path.append(PathStep("add", s.move, cur.crit, best.crit, sel.cv_final["crit"], cv["crit"]))
        sel.final, sel.cv_final = best, cv


def backward(pol: Policy, sel: Selection) -> Selection:
    """Exchange and elimination until nothing changes; then what each move earns."""
    for _ in range(2 * pol.max_moves):      # each change lowers the criterion or the number of moves
        changed = pol.exchanges and exchange(pol, sel)
        if not (eliminate(pol, sel) or changed):
            break
    sel.earned = earned(sel.fitter, sel.final, sel.K)
    for st in sel.steps:
        st.earned = sel.earned[st.cands]
    return sel


def trial(sel: Selection, cur: Fit, s: Screened, replace_stand_ins: bool) -> Fit:
    """`cur` with the move of `s` added, fitted from the screening's start."""
    cands, x0 = [*cur.cands, *s.move.cands], [*scaled(cur, sel.fitter), *s.start]
    if replace_stand_ins:
        return without_stand_ins(sel, cands, x0, s.move)
    f = sel.fitter.fit(cands, sel.K, x0=x0)
    f.crit = criterion(f, sel.K)
    return f


def without_stand_ins(sel: Selection, cands, x0, move: Move) -> Fit:
    """The fit of `cands` from `x0`; named effects other than `move`'s that it leaves unphysical
    (a play that was patching the wrong place's difference, a joint spring standing in for a
    term, now fitted at <= 0) are taken out: the new move replaces them."""
    f = sel.fitter.fit(cands, sel.K, x0=x0)
    bad = [x for x, v in zip(f.cands, f.values)
           if x.term is None and x.kind.positive and not v > 0 and x not in move.cands]
    if bad:
        f = sel.fitter.fit([x for x in cands if x not in bad], sel.K,
                           x0=[v for x, v in zip(cands, x0) if x not in bad])
    f.crit = criterion(f, sel.K)
    return f


def refit(sel: Selection, fit: Fit, cands) -> Fit:
    """`fit` with only `cands` (some of its own), started from its values of them."""
    x0 = [v for c, v in zip(fit.cands, scaled(fit, sel.fitter)) if c in cands]
    f = sel.fitter.fit(cands, sel.K, x0=x0)
    f.crit = criterion(f, sel.K)
    return f


def earned(fitter: Fitter, fit: Fit, K: int) -> dict:
    """Per move of `fit` (its candidates): the extended BIC of `fit` without it (refitted) minus
    that of `fit`."""
    out = {}
    base = criterion(fit, K)
    for _, cs in moves(fit.cands):
        rest = [c for c in fit.cands if c not in cs]
        x0 = [v / fitter.scales[c] for c, v in zip(fit.cands, fit.values) if c not in cs]
        out[cs] = float(criterion(fitter.fit(rest, K, x0=x0), K) - base)
    return out


def exchange(pol: Policy, sel: Selection) -> bool:
    """Each chosen move replaced by each of the best moves screened at the final model without
    it; the best replacement that lowers the criterion is taken when the held-out folds agree."""
    if len(sel.steps) < 2:
        return False      # one move: the forward pass already compared the best few by full fits
    best = None
    for i, st in enumerate(sel.steps):
        rest = [c for x in sel.steps if x is not st for c in x.cands]
        at = sum(len(x.cands) for x in sel.steps[:i])
        base = refit(sel, sel.final, rest)
        ranked = pol.screen(sel, base)
        p = scaled(base, sel.fitter)
        short = ranked[:pol.keep]
        trials = list(zip(lockstep.run([partial(without_stand_ins, sel, [*rest[:at], *s.move.cands, *rest[at:]],
                                                [*p[:at], *s.start, *p[at:]], s.move) for s in short]), short))
        for f, s in trials:
            if (s.move != st.move and admissible(f) and f.crit < sel.final.crit
                    and (best is None or f.crit < best[0].crit)):
                best = (f, s, i, ranked, trials)
    return best is not None and exchanged(pol, sel, *best)


def exchanged(pol: Policy, sel: Selection, f: Fit, s: Screened, i: int, ranked, trials) -> bool:
    """Take the exchange of step `i` for `s`'s move (fitted as `f`), if the held-out folds agree."""
    cv = held_out(sel.fitter, f)
    old = sel.steps[i]
    if not cv["crit"] < sel.cv_final["crit"]:
        sel.rejected.append((s.move, f"would replace {old.label} (EBIC {f.crit - sel.final.crit:+.1f}) "
                                     f"but not on held-out poses"))
        return False
    sel.rejected.append((old.move, f"exchanged for {s.move.label}: EBIC {f.crit - sel.final.crit:+.1f}, "
                                   f"held-out -2logL {cv['crit'] - sel.cv_final['crit']:+.1f}"))
    new = Step(s.move, f, sel.start, 0.0, 0.0, pol.aliases(f, s, ranked, trials))
    gone = [x for x in sel.steps if x is not old and not all(c in f.cands for c in x.cands)]
    for x in gone:
        sel.rejected.append((x.move, f"taken out with the exchange: unphysical beside {s.move.label}"))
    kept = {x.cands: x for x in sel.steps}
    steps = [new if cs == s.move.cands else kept[cs] for _, cs in moves(f.cands)]
    sel.path.append(PathStep("exchange", s.move, sel.final.crit, f.crit, sel.cv_final["crit"], cv["crit"],
                             (old.move, *(x.move for x in gone))))
    sel.steps = rebuild(sel, steps, f) if pol.rebuilds else steps
    sel.final, sel.cv_final = f, cv
    return True


def eliminate(pol: Policy, sel: Selection) -> bool:
    """Take out what the policy's backward test says the final model no longer needs."""
    changed = False
    while (out := pol.removal(sel)) is not None:
        move, without, cv, why = out
        sel.rejected.append((move, why))
        sel.path.append(PathStep("remove", move, sel.final.crit, without.crit, sel.cv_final["crit"], cv["crit"]))
        steps = [x for x in sel.steps if x.cands != move.cands]
        sel.steps = rebuild(sel, steps, without) if pol.rebuilds else steps
        sel.final, sel.cv_final = without, cv
        changed = True
    return changed


def rebuild(sel: Selection, kept: list[Step], final: Fit) -> list[Step]:
    """The steps again with the kept moves only, in their order (each fit with those before it),
    from the selection's start: a move's gain is what it adds to those before it in the end."""
    out, prev, cv_prev = [], sel.start, held_out(sel.fitter, sel.start)["crit"]
    for i, st in enumerate(kept):
        fit = final if i == len(kept) - 1 else refit(sel, final, [c for x in kept[:i + 1] for c in x.cands])
        cv_new = held_out(sel.fitter, fit)["crit"]
        out.append(Step(st.move, fit, prev, cv_prev, cv_new, st.aliases))
        prev, cv_prev = fit, cv_new
    return out


# ---------------------------------------------------------------- aliases
def aliases(best: Fit, s: Screened, ranked, trials) -> tuple:
    """Moves with the chosen one's signature on this data (|cos| of the screened columns above
    tol.ALIAS_COSINE), then the fitted ones whose fit is as good (within tol.ALIAS_DELTA_BIC)."""
    out = []
    for other in ranked:
        if other.move == s.move:
            continue
        cos = S.cosine(s.column, other.column)
        if abs(cos) > tol.ALIAS_COSINE:
            out.append(Alias(other.move, f"same signature on this data (|cos| = {abs(cos):.4f})"))
    named = {a.move for a in out}
    for f, other in trials:
        if (other.move != s.move and other.move not in named and admissible(f)
                and f.crit - best.crit < tol.ALIAS_DELTA_BIC):
            out.append(Alias(other.move, f"fits as well (EBIC {f.crit - best.crit:+.1f})", f.crit - best.crit))
    return tuple(out)


def rivals(best: Fit, s: Screened, trials, within: float) -> tuple:
    """The other admissible moves fitted at a step whose fit came within `within` of the chosen
    one (the data do not tell them apart), best first."""
    ok = sorted((t for t in trials if admissible(t[0])), key=lambda t: t[0].crit)
    return tuple(Alias(o.move, f"fits within {within:g} (EBIC {f.crit - best.crit:+.1f})", float(f.crit - best.crit))
                 for f, o in ok if o.move != s.move and f.crit - best.crit < within)
