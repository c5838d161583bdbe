"""Evidence of the diagnosis: where the residual is, what it follows, and what a finding changed.

Each finding is shown through a *base* quantity per pose: joint effects as the apparent joint
angle error (the offset that would explain that pose alone), the others as their own apparent
value; plotted against the variable that explains them (the torque for a joint spring, its sign
for a play, the strain for a gauge gain, ...). The explaining variables are the model's, not the
recording's: a measured strain carries the very noise of its residual.
"""
from __future__ import annotations

import math

import numpy as np

from flexarm import tolerances as tol
from flexarm.diagnose import selection as S
from flexarm.diagnose.effects import Candidate, unit
from flexarm.diagnose.model import RecordingModel
from flexarm.diagnose.fitting import Fit, Fitter
from flexarm.diagnose.selector import Selection, Step, scaled
from flexarm.vocabulary import BLOCKS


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
        # a row without this block's entries (an empty phi field: NaN) has z 0 here
        a = np.abs(r) / s
        zb = np.max(np.where(np.isnan(a), -np.inf, a), axis=1, initial=0.0) if r.size else None
        z = zb if z is None else np.maximum(z, zb)
    return z


def base_candidate(c: Candidate) -> Candidate:
    """Joint effects are all seen as an apparent joint angle error; the rest as themselves."""
    base = c.kind.base
    return c if base == c.effect else Candidate(base, **c.place())


def apparent(fitter: Fitter, fit: Fit, c: Candidate, sigma):
    """Per pose, the value of `base_candidate(c)` that would explain that pose's residual alone.

    `sigma` weighs the channels; before and after must share it, else the noisier-looking
    model's channels count less and the two are not comparable."""
    b = base_candidate(c)
    p = scaled(fit, fitter)
    col = fitter.columns(list(fit.cands), p, [b], sigma)[:, 0]
    r = fitter.weighted(fit.blocks, sigma)
    J, R = per_row(fitter, col), per_row(fitter, r)
    jj = np.sum(J * J, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = -np.sum(J * R, axis=1) / jj * fitter.scales[b]
    a[jj < 1e-12 * max(float(np.max(jj)), 1e-300)] = np.nan
    return b, a


def evidence(search: Selection, step: Step) -> dict:
    fitter, c = search.fitter, step.cand
    variables = search.model.variables()
    vname = c.kind.explaining(c.place())
    if vname not in variables:
        vname = f"link {c.link or 1} angle"
    v = variables[vname]
    b, before = apparent(fitter, step.prev, c, step.fit.sigma)
    _, after = apparent(fitter, search.final, c, step.fit.sigma)      # after: the whole final model
    u = unit(b.effect, search.model.arm.units)
    what = b.kind.words.format(**b.place())
    # A growing effect seen as itself shows as apparent * variable; a constant one as a level.
    shown = before * v if b.kind.shape == "grows" else before
    # A play is a step at zero torque: it follows the torque's sign, not its size.
    follows = np.sign(v) if c.kind.shape == "steps" else v
    rr, z = S.structure_score(shown, follows)
    ok = np.isfinite(before)
    if c.kind.shape == "steps":
        text = f"{what} steps with the sign of {vname} (r = {rr:.2f})"
    elif c.kind.shape == "grows":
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
    tot = {}
    for blk, d in drops.items():
        ch = BLOCKS[blk].channel
        tot[ch] = tot.get(ch, 0.0) + float(np.sum(d))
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


def remaining_structure(search: Selection) -> list[tuple[float, str, str, float]]:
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


def locate(search: Selection) -> list[dict]:
    """Where the nominal model's residual is largest, and what it follows (before any fit)."""
    fit = search.start      # the named search starts from the nominal model
    variables = search.model.variables()
    names = coordinate_names(search.model)
    out = []
    for blk, r in fit.blocks.items():
        for k in range(r.shape[1]):
            best = max(((abs(S.structure_score(r[:, k], v)[1]), vn, S.structure_score(r[:, k], v)[0])
                        for vn, v in variables.items()), default=(0.0, "", 0.0))
            col = r[:, k]
            rms = float(np.sqrt(np.nanmean(col * col)))
            # the residual and what it follows, for the plot of a recording without findings
            out.append({"coordinate": names[blk][k], "block": blk, "rms": rms, "follows": best[1],
                        "r": best[2], "z": best[0], "residual": col,
                        "x": variables[best[1]] if best[1] else None})
    return out
