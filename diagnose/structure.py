"""Is anything left? Tests of a residual that do not use the noise estimated from that residual.

1. `smoother_test`: do neighbouring poses predict a pose's residual better than zero does? For
   every recorded variable (joint angles, torques, payload, recording order, extra columns) and
   in joint space, each pose's residual is predicted by the mean of its k nearest neighbours
   (leave-one-out). The share of the residual's sum of squares this removes is compared with the
   same share after the poses' residuals are shuffled among them (a permutation test of the
   largest share over all variables): structure that any smooth function of a variable carries
   shows, whatever its form and whatever the noise level, and pure noise does not.
2. `declared_check`: with a declared noise (recording.md, `# noise:`), each channel's residual
   against it: a chi-square excess is structure left (beyond tol.NOISE_EXCESS_RATIO, to allow for
   the encoder's quantisation that a sensor's noise does not include), a residual far below it a
   suspicious declaration.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import gammaincc     # chi-square survival, without scipy.stats' import cost

from flexarm import tolerances as tol
from flexarm.pose_variables import joint_angles
from flexarm.vocabulary import BLOCKS


def _standardise(blocks: dict) -> np.ndarray:
    cols = []
    for r in blocks.values():
        r = np.asarray(r, dtype=float)
        for k in range(r.shape[1]):
            c = r[:, k].copy()
            ok = np.isfinite(c)
            if ok.sum() < 5:
                continue
            s = float(np.sqrt(np.mean(c[ok] ** 2)))
            if s == 0:
                continue
            c[~ok] = 0.0
            cols.append(c / s)
    return np.stack(cols, axis=1) if cols else np.zeros((0, 0))


def _neighbours(x: np.ndarray, k: int) -> np.ndarray:
    """(N, k) indices of each row's k nearest other rows (x: (N,) or (N, d))."""
    x = x[:, None] if x.ndim == 1 else x
    d = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1)
    np.fill_diagonal(d, np.inf)
    return np.argsort(d, axis=1, kind="stable")[:, :k]


def smoother_test(blocks: dict, variables: dict, *, k: int = tol.STRUCTURE_NEIGHBOURS,
                  permutations: int = tol.STRUCTURE_PERMUTATIONS, seed: int = 0) -> dict:
    """{"p", "share", "variable"}: the best variable's share of the residual that its neighbours
    predict, and the permutation p-value of the best share over all variables."""
    z = _standardise(blocks)
    N = z.shape[0]
    if N > tol.STRUCTURE_MAX_ROWS:       # neighbours cost N^2: a fixed random subset says as much
        keep = np.sort(np.random.default_rng(seed).choice(N, tol.STRUCTURE_MAX_ROWS, replace=False))
        z, variables, N = z[keep], {k: np.asarray(v)[keep] for k, v in variables.items()}, len(keep)
    if z.size == 0 or N < max(2 * k, 10):
        return {"p": 1.0, "share": 0.0, "variable": None, "tested": 0}
    nbrs, names = [], []
    for name, v in variables.items():
        v = np.asarray(v, dtype=float)
        if v.shape != (N,) or not np.all(np.isfinite(v)) or np.ptp(v) == 0 or len(np.unique(v)) < k + 2:
            continue
        nbrs.append(_neighbours(v, k))
        names.append(name)
    qs = [np.asarray(variables[n], dtype=float) for n in joint_angles(variables)]
    if len(qs) > 1:
        Q = np.stack(qs, axis=1)
        Q = (Q - Q.mean(axis=0)) / np.where(Q.std(axis=0) > 0, Q.std(axis=0), 1.0)
        nbrs.append(_neighbours(Q, k))
        names.append("joint space")
    if not nbrs:
        return {"p": 1.0, "share": 0.0, "variable": None, "tested": 0}
    idx = np.stack(nbrs)                                   # (V, N, k)
    total = float(np.sum(z * z))

    def shares(zz):
        # How much of the residual its neighbours' mean predicts: sum_i z_i . mean(z_neighbours).
        # Under noise this is zero on average whatever each pose's own noise level (the cross
        # terms of independent residuals vanish), so poses whose noise is larger (the encoders'
        # quantisation grows with the reach) do not fake structure.
        return np.sum(zz[None] * zz[idx].mean(axis=2), axis=(1, 2)) / total

    s = shares(z)
    best = int(np.argmax(s))
    # Sign flips of whole poses keep each pose's noise level and the correlation between its
    # coordinates: exact for independent, symmetric noise.
    rng = np.random.default_rng(seed)
    null = np.array([np.max(shares(z * rng.choice((-1.0, 1.0), size=(N, 1)))) for _ in range(permutations)])
    p = (1.0 + float(np.sum(null >= s[best]))) / (permutations + 1.0)
    return {"p": p, "share": float(s[best]), "variable": names[best], "tested": len(names)}


def declared_check(blocks: dict, noise: dict | None, encoders: dict | None = None) -> list[dict]:
    """Per block with a declared noise: ratio, chi-square p, excess, suspicious.

    `ratio` is the one meaning of "times the declared noise": the RMS of the residual in units of
    its declared standard deviation, sqrt(chi^2 / entries). A pose's standard deviation is the
    sensor's (x, y, phi of the noise line) with what the encoders' declared noise does to the
    predicted pose added (`encoders`: RecordingModel.encoder_covariance, per-pose covariances);
    the xy residual of a pose is whitened by its 2x2 covariance."""
    if not noise:
        return []
    out = []
    for b, r in blocks.items():
        keys = [c for c in BLOCKS[b].coordinates if c in noise]
        if not keys:
            continue
        r = np.asarray(r, dtype=float)
        extra = None if encoders is None else encoders.get(b)
        if b == "xy":
            cov = np.zeros((len(r), 2, 2)) if extra is None else np.array(extra, dtype=float)
            cov[:, 0, 0] += noise.get("x", noise.get("y")) ** 2
            cov[:, 1, 1] += noise.get("y", noise.get("x")) ** 2
            z = np.linalg.solve(np.linalg.cholesky(cov), r[..., None])[..., 0]
        else:
            var = noise[keys[0]] ** 2 + (0.0 if extra is None else np.asarray(extra, dtype=float).reshape(-1, 1))
            z = r / np.sqrt(var)
        z = z[np.isfinite(z)]
        if z.size < 5:
            continue
        chi2 = float(np.sum(z * z))
        ratio = math.sqrt(chi2 / z.size)
        p = float(gammaincc(z.size / 2.0, chi2 / 2.0))
        out.append({"block": b, "ratio": ratio, "p": p,
                    "excess": bool(p < tol.NOISE_EXCESS_P and ratio > tol.NOISE_EXCESS_RATIO),
                    "suspicious": bool(ratio < tol.NOISE_SUSPICIOUS_RATIO)})
    return out
