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

import math
from dataclasses import dataclass, field

import numpy as np

from flexarm import tolerances as tol
from flexarm.sim import selection as S
from flexarm.sim.effects import Candidate, RecordingModel, candidates, unit
from flexarm.sim.fitting import Fit, Fitter


@dataclass
class Step:
    fit: Fit                      # the model after this step
    prev: Fit
    cand: Candidate
    aliases: list                 # [(Candidate, reason)]
    cv_prev: float
    cv_new: float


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
            x0 = [*_scaled(cur, fitter), guess]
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
    return Search(model, fitter, nominal, cur, steps, K, cv_cur, rejected, list(fitter.dead))


# A play, a joint spring, a shear flexibility and a missing weight cannot be negative.
POSITIVE = {"joint_compliance", "joint_backlash", "shear", "tip_weight"}


def _physical(fit: Fit) -> bool:
    return all(v > 0 for c, v in zip(fit.cands, fit.values) if c.effect in POSITIVE)


def _scaled(fit: Fit, fitter: Fitter):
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
    model = fitter.model
    N = model.rec.n
    blocks = {b: np.full_like(v, np.nan) for b, v in fit.blocks.items()}
    if not fit.cands:
        blocks = {b: v.copy() for b, v in fit.blocks.items()}
    else:
        x0 = _scaled(fit, fitter)
        for test in S.folds(N):
            train = np.setdiff1d(np.arange(N), test)
            mtrain = RecordingModel(model.arm, model.rec.subset(train), plant=model.plant)
            ftrain = Fitter(mtrain, list(fit.cands), scales=fitter.scales, parent=(fitter, train)).fit(
                fit.cands, 1, x0=x0, final_jacobian=False)
            mtest = RecordingModel(model.arm, model.rec.subset(test), plant=model.plant)
            r = mtest.residuals(ftrain.physics)
            for b in blocks:
                blocks[b][test] = r[b]
    flat = {b: v.ravel() for b, v in blocks.items()}
    return {"blocks": blocks, "crit": S.neg2loglik(flat)}


# --------------------------------------------------------------------------- evidence

def per_row(fitter: Fitter, vec):
    """A weighted vector back to one row of entries per pose."""
    N = fitter.model.rec.n
    parts, k = [], 0
    for b, m in fitter.layout.items():
        parts.append(vec[k:k + N * m].reshape(N, m))
        k += N * m
    return np.concatenate(parts, axis=1)


def row_z(fit: Fit) -> np.ndarray:
    """Largest |residual| / robust sigma of each pose over its entries."""
    z = None
    for b, r in fit.blocks.items():
        s = S.robust_sigma(r.ravel(), dof=len(fit.cands))
        zb = np.nanmax(np.abs(r) / s, axis=1) if r.size else None
        zb = np.nan_to_num(zb, nan=0.0)
        z = zb if z is None else np.maximum(z, zb)
    return z


EXPLAINING = {
    "joint_offset": lambda c: f"q{c.joint}",
    "joint_compliance": lambda c: f"tau_{c.joint}",
    "joint_backlash": lambda c: f"tau_{c.joint}",
    "link_length": lambda c: f"link {c.link} angle",
    "gauge_gain": lambda c: f"eps{c.link}_{c.gauge}",
    "shear": lambda c: f"shear integral {c.link}",
    "tip_weight": lambda c: "payload",
    "gravity_tilt": lambda c: "link 1 angle",
}
# Effects whose signature grows with their variable; the others are the same at every pose.
GROWING = {"joint_compliance", "joint_backlash", "gauge_gain", "shear"}


def base_candidate(c: Candidate) -> Candidate:
    """Joint effects are all seen as an apparent joint angle error; the rest as themselves."""
    return Candidate("joint_offset", joint=c.joint) if c.effect.startswith("joint_") else c


def apparent(fitter: Fitter, fit: Fit, c: Candidate, sigma):
    """Per pose, the value of `base_candidate(c)` that would explain that pose's residual alone.

    `sigma` weighs the channels; before and after must share it, else the noisier-looking
    model's channels count less and the two are not comparable."""
    b = base_candidate(c)
    p = _scaled(fit, fitter)
    if b not in fitter.scales:
        fitter.scales[b] = 0.1
    col = fitter.columns(list(fit.cands), p, [b], sigma)[:, 0]
    r = fitter.weighted(fit.blocks, sigma)
    J, R = per_row(fitter, col), per_row(fitter, r)
    jj = np.sum(J * J, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = -np.sum(J * R, axis=1) / jj * fitter.scales[b]
    a[jj < 1e-12 * max(float(np.max(jj)), 1e-300)] = np.nan
    return b, a


def evidence(search: Search, step: Step) -> dict:
    fitter, c = search.fitter, step.cand
    variables = search.model.variables()
    vname = EXPLAINING[c.effect](c)
    if vname not in variables:
        vname = f"link {c.link or 1} angle"
    v = variables[vname]
    b, before = apparent(fitter, step.prev, c, step.fit.sigma)
    _, after = apparent(fitter, step.fit, c, step.fit.sigma)
    u = unit(b.effect, search.model.arm.units)
    what = {"joint_offset": f"apparent joint {b.joint} angle error",
            "link_length": f"apparent link {b.link} length error",
            "gauge_gain": f"apparent gain of gauge {b.gauge} on link {b.link}",
            "shear": f"apparent shear flexibility of link {b.link}",
            "tip_weight": f"apparent extra weight at the tip of link {b.link}",
            "gravity_tilt": "apparent gravity tilt"}[b.effect]
    # A growing effect shows as apparent * variable; a constant one as a level.
    shown = before * v if b.effect in ("gauge_gain", "shear") else before
    # A play is a step at zero torque: it follows the torque's sign, not its size.
    follows = np.sign(v) if c.effect == "joint_backlash" else v
    rr, z = S.structure_score(shown, follows)
    ok = np.isfinite(before)
    if c.effect == "joint_backlash":
        text = f"{what} steps with the sign of {vname} (r = {rr:.2f})"
    elif c.effect in GROWING:
        text = f"{what} follows {vname} (r = {rr:.2f})"
    else:
        m, s = float(np.nanmean(before)), float(np.nanstd(before))
        text = f"{what} is about the same at every pose ({m:.3g} +- {s:.2g} {u}; r with {vname} = {rr:.2f})"
    # Channel and coordinate where the fit gained most.
    drops = {}
    for blk, r0 in step.prev.blocks.items():
        r1 = step.fit.blocks[blk]
        s2 = step.fit.sigma[blk] ** 2
        drops[blk] = (np.nansum(r0 * r0, axis=0) - np.nansum(r1 * r1, axis=0)) / s2
    channel_of = {"xy": "pose", "phi": "pose", "strain": "strain"}
    tot = {}
    for blk, d in drops.items():
        tot[channel_of[blk]] = tot.get(channel_of[blk], 0.0) + float(np.sum(d))
    channel = max(tot, key=tot.get)
    names = coordinate_names(search.model)
    flat = [(float(d[k]), names[blk][k]) for blk, d in drops.items() for k in range(d.size)]
    coord = max(flat)[1]
    # Where in the workspace / load range the improvement concentrates.
    row_drop = np.zeros(search.model.rec.n)
    for blk, r0 in step.prev.blocks.items():
        r1 = step.fit.blocks[blk]
        row_drop += np.nansum(r0 * r0 - r1 * r1, axis=1) / step.fit.sigma[blk] ** 2
    where = _where(row_drop, variables)
    return {"variable": vname, "r": rr, "z": z, "text": text, "channel": channel, "coordinate": coord,
            "where": where, "x": v, "before": before, "after": after, "shown_as": what, "unit": u,
            "ok": ok}


def coordinate_names(model: RecordingModel) -> dict:
    names = {"xy": ["x", "y"], "phi": ["phi"]}
    if model.has_strain_channel:
        names["strain"] = [f"eps{i + 1}_{g + 1}" for i in range(model.n) if model.gauged[i] for g in range(2)]
    return names


def _where(row_drop, variables) -> str:
    parts = []
    for name in ("reach", "payload"):
        if name not in variables:
            continue
        v = variables[name]
        levels = np.unique(v)
        if len(levels) <= 6:
            groups = [(f"{name} {lv:g}", v == lv) for lv in levels]
        else:
            t1, t2 = np.quantile(v, [1 / 3, 2 / 3])
            groups = [(f"{name} < {t1:.3g}", v < t1), (f"{t1:.3g} <= {name} < {t2:.3g}", (v >= t1) & (v < t2)),
                      (f"{name} >= {t2:.3g}", v >= t2)]
        means = [(float(np.mean(row_drop[m])) if m.any() else -math.inf, label) for label, m in groups]
        total = sum(max(m, 0) for m, _ in means)
        top, label = max(means)
        if total > 0 and top / total > 0.5:
            parts.append(f"mostly at {label}")
    return "; ".join(parts) if parts else "spread over the whole recording"


def remaining_structure(search: Search) -> list[tuple[float, str, str, float]]:
    """(|z|, coordinate, variable, r) for residual coordinates that still follow a variable."""
    fit = search.final
    variables = search.model.variables(fit.physics)
    names = coordinate_names(search.model)
    found = []
    for blk, r in fit.blocks.items():
        for k in range(r.shape[1]):
            for vn, v in variables.items():
                rr, z = S.structure_score(r[:, k], v)
                if abs(z) > tol.STRUCTURE_Z:
                    found.append((abs(z), names[blk][k], vn, rr))
    found.sort(reverse=True)
    return found


def locate(search: Search) -> list[dict]:
    """Where the nominal model's residual is largest, and what it follows (before any fit)."""
    fit = search.nominal
    variables = search.model.variables()
    names = coordinate_names(search.model)
    out = []
    for blk, r in fit.blocks.items():
        for k in range(r.shape[1]):
            best = max(((abs(S.structure_score(r[:, k], v)[1]), vn, S.structure_score(r[:, k], v)[0])
                        for vn, v in variables.items()), default=(0.0, "", 0.0))
            col = r[:, k]
            rms = float(np.sqrt(np.nanmean(col * col)))
            out.append({"coordinate": names[blk][k], "block": blk, "rms": rms, "follows": best[1],
                        "r": best[2], "z": best[0]})
    return out
