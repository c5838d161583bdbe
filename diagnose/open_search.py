"""Beyond the vocabulary: when the named effects leave structure, search the dictionary of terms.

`leftover(model, fit)` says whether anything is left after a fit, without trusting a noise level
estimated from that same residual (flexarm.diagnose.structure): the residual's correlation with
the model's variables (as before), the neighbours' smoother test, and the declared noise.

`run(search)` then extends the named search (flexarm.diagnose.search) with the term groups of
flexarm.diagnose.dictionary, the named effects not yet chosen competing in the same pool, under
the same guards: linearised screening, full nonlinear fits of the best few with everything
chosen so far, the extended BIC charged for the whole pool (named effects and groups), the
identifiability of the scaled Jacobian, and the held-out folds. A backward pass then drops any
effect or term that no longer earns its place next to the others (a joint offset standing in
for a periodic error before the error was found, say). The named effects found first stay
first: a joint offset stays a joint offset.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, replace

import numpy as np

from flexarm import tolerances as tol
from flexarm.pose_variables import pose_variables
from flexarm.diagnose import dictionary as DI
from flexarm.diagnose import evidence as EV
from flexarm.diagnose import structure as ST
from flexarm.diagnose.fitting import Fit
from flexarm.diagnose.selector import criterion, held_out, move_price, moves, physical, scaled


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


@dataclass
class OpenStep:
    label: str
    cands: tuple
    fit: Fit
    prev: Fit
    cv_prev: float
    cv_new: float
    # the other moves fitted at this step that came within tol.OPEN_MIN_GAIN of the chosen one
    # (what a term must earn: the data do not tell them apart): (label, extended BIC above it)
    rivals: tuple = ()


@dataclass
class OpenSearch:
    ran: bool
    why: str
    final: Fit
    cv_final: dict
    steps: list = field(default_factory=list)
    dropped: list = field(default_factory=list)       # (label, why) removed by the backward pass
    rejected: list = field(default_factory=list)
    K: int = 0
    groups: int = 0


def skipped(search, why: str) -> OpenSearch:
    return OpenSearch(False, why, search.final, search.cv_final)


def run(search) -> OpenSearch:
    model, fitter = search.model, search.fitter
    cur = replace(search.final)   # a copy: its crit is re-based on the pool, the named search's stays
    tau = model.state(cur.physics).tau
    groups = DI.build(model, tau)
    DI.linear_columns(fitter, [b for _, bs in groups for b in bs], tau)
    pool = [(label, tuple(b.candidate() for b in bs)) for label, bs in groups]
    pool += [(c.label, (c,)) for c in fitter.cands if c not in cur.cands]
    K = len(fitter.cands) + len(groups)
    cur = dataclasses.replace(cur)          # the named search's fit keeps its own criterion
    cur.crit = criterion(cur, K)
    cv_cur = search.cv_final
    out = OpenSearch(True, "", cur, cv_cur, K=K, groups=len(groups))
    for _ in range(tol.MAX_TERMS):
        chosen = set(cur.cands)
        ranked = _screen(fitter, cur, [(lb, cs) for lb, cs in pool if not set(cs) & chosen])
        trials = []
        pen = move_price(K, len(moves(cur.cands)))
        for gain, label, cs, coef in ranked[:tol.OPEN_SCREEN_KEEP]:
            if gain - pen <= tol.OPEN_MIN_GAIN:
                break          # linearised, it cannot pay for its place in the pool: no full fit
            f = fitter.fit([*cur.cands, *cs], K, x0=[*scaled(cur, fitter), *coef])
            if not physical(f):
                # A named effect that stood in for this term turns unphysical beside it (a joint
                # spring gone negative): the term replaces it.
                bad = [c for c, v in zip(f.cands, f.values) if c.term is None and c.kind.positive and v <= 0]
                keep = [c for c in cur.cands if c not in bad]
                x0 = [v / fitter.scales[c] for c, v in zip(cur.cands, cur.values) if c not in bad]
                f = fitter.fit([*keep, *cs], K, x0=[*x0, *coef])
            f.crit = criterion(f, K)
            trials.append((f, label, cs))
        ok = [t for t in trials if t[0].ident["identifiable"] and physical(t[0])]
        for f, label, _ in trials:
            if f.crit < cur.crit and not f.ident["identifiable"]:
                out.rejected.append((label, f"not identifiable with the model so far (condition {f.ident['condition']:.3g})"))
        if not ok:
            break
        best, label, cs = min(ok, key=lambda t: t[0].crit)
        if not best.crit < cur.crit - tol.OPEN_MIN_GAIN:
            if best.crit < cur.crit:
                out.rejected.append((label, f"improves the extended BIC by only {cur.crit - best.crit:.1f} "
                                            f"(a term must earn {tol.OPEN_MIN_GAIN:g}: very strong evidence)"))
            break
        cv_new = held_out(fitter, best)
        if not cv_new["crit"] < cv_cur["crit"]:
            out.rejected.append((label, "improves the fit but not on held-out poses"))
            break
        rivals = tuple((lb, float(f.crit - best.crit)) for f, lb, _ in sorted(ok, key=lambda t: t[0].crit)
                       if lb != label and f.crit - best.crit < tol.OPEN_MIN_GAIN)
        out.steps.append(OpenStep(label, cs, best, cur, cv_cur["crit"], cv_new["crit"], rivals))
        cur, cv_cur = best, cv_new
    if out.steps:
        cur, cv_cur = _backward(fitter, cur, cv_cur, K, out)
    out.final, out.cv_final = cur, cv_cur
    return out


def _screen(fitter, cur: Fit, pool):
    """(chi-square drop minus the parameters' log n, label, candidates, scaled guess), best first."""
    sigma = cur.sigma
    r = fitter.weighted(cur.blocks, sigma)
    logn = math.log(max(r.size, 2))
    Jc = fitter.chord(list(cur.cands), sigma) if cur.cands else None
    out = []
    for label, cs in pool:
        J = fitter.chord(list(cs), sigma)
        Jp = J - Jc @ np.linalg.lstsq(Jc, J, rcond=None)[0] if Jc is not None else J
        if not np.all(np.isfinite(Jp)) or np.linalg.norm(Jp) == 0:
            continue
        coef = np.linalg.lstsq(Jp, -r, rcond=None)[0]
        drop = float(-(r @ (Jp @ coef)))
        out.append((drop - len(cs) * logn, label, cs, list(coef)))
    out.sort(key=lambda t: -t[0])
    return out


def _backward(fitter, cur: Fit, cv_cur: dict, K: int, out: OpenSearch):
    """Drop every move that no longer earns its place next to the others (EBIC, then held-out)."""
    changed = True
    while changed and len(cur.cands) > 1:
        changed = False
        for key, cs in moves(cur.cands):
            rest = [c for c in cur.cands if c not in cs]
            x0 = [v / fitter.scales[c] for c, v in zip(cur.cands, cur.values) if c not in cs]
            f = fitter.fit(rest, K, x0=x0)
            f.crit = criterion(f, K)
            if f.ident["identifiable"] and f.crit <= cur.crit:
                out.dropped.append((cs, f"no longer needed next to the others (EBIC {f.crit - cur.crit:+.1f} without it)"))
                cur, cv_cur = f, held_out(fitter, f)
                changed = True
                break
    return cur, cv_cur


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
