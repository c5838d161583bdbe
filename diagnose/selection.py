"""Statistics of the diagnosis: likelihood with the noise profiled out, information criteria,
held-out folds, identifiability and aliases (docs/adr/0005-diagnosis-model-selection.md).

Residuals come in *blocks* that share one unknown noise level (position x and y; orientation
phi; strains). The Gaussian likelihood with each block's variance profiled out is

    -2 log L = sum_b n_b log(SSR_b / n_b)   (+ a constant),

so no noise level has to be assumed: the data say how noisy they are. Models are compared by
the extended BIC (Chen & Chen 2008), BIC plus 2*gamma*log(C(K, k)) for choosing k effects out of
K candidates: plain BIC, searched over many candidates, would admit a spurious effect on pure
noise far too often (the best of 25 chi-square(1) draws beats log(n) one time in three).
"""
from __future__ import annotations

import math

import numpy as np

from flexarm import tolerances as tol


def neg2loglik(blocks: dict[str, np.ndarray]) -> float:
    """sum_b n_b log(SSR_b/n_b) over residual blocks (each a 1-d array, NaNs ignored)."""
    out = 0.0
    for r in blocks.values():
        r = r[np.isfinite(r)]
        if r.size == 0:
            continue
        ssr = max(float(r @ r), 1e-300)
        out += r.size * math.log(ssr / r.size)
    return out


def n_obs(blocks: dict[str, np.ndarray]) -> int:
    return int(sum(np.isfinite(r).sum() for r in blocks.values()))


def ebic(blocks, k: int, K: int, gamma: float = tol.EBIC_GAMMA) -> float:
    """Extended BIC of a model with k effect parameters chosen from K candidates."""
    n = n_obs(blocks)
    return neg2loglik(blocks) + k * math.log(max(n, 2)) + 2.0 * gamma * log_binom(max(K, k), k)


def bic(blocks, k: int) -> float:
    return neg2loglik(blocks) + k * math.log(max(n_obs(blocks), 2))


def log_binom(K, k):
    return math.lgamma(K + 1) - math.lgamma(k + 1) - math.lgamma(K - k + 1)


def robust_sigma(r: np.ndarray, dof: int = 0) -> float:
    """1.4826 * MAD, inflated for the parameters fitted: a noise level rows with gross errors do not move."""
    r = r[np.isfinite(r)]
    if r.size == 0:
        return float("nan")
    s = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    if s == 0.0:
        s = float(np.sqrt(np.mean(r * r)))
    return s * math.sqrt(r.size / max(r.size - dof, 1))


def folds(n: int, k: int = tol.HELD_OUT_FOLDS, seed: int = 0) -> list[np.ndarray]:
    """k disjoint held-out index sets covering 0..n-1 (a fixed permutation: reproducible)."""
    perm = np.random.default_rng(seed).permutation(n)
    k = max(2, min(k, n))
    return [np.sort(perm[i::k]) for i in range(k)]


def identifiability(J: np.ndarray) -> dict:
    """Rank and condition of a residual Jacobian with columns scaled to unit length.

    Scaling first makes the number about the *directions* of the effects, not their units.
    """
    J = np.asarray(J, dtype=float)
    J = J[np.all(np.isfinite(J), axis=1)]
    norms = np.linalg.norm(J, axis=0)
    if J.size == 0 or np.any(norms == 0):
        return {"rank": int(np.sum(norms > 0)), "condition": math.inf, "columns": int(J.shape[1]),
                "identifiable": False}
    s = np.linalg.svd(J / norms, compute_uv=False)
    rank = int(np.sum(s > tol.IDENT_REL_SINGULAR * s[0]))
    cond = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
    return {"rank": rank, "condition": cond, "columns": int(J.shape[1]),
            "identifiable": rank == J.shape[1] and cond < tol.IDENT_CONDITION_MAX}


def cosine(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return 0.0
    return float(a @ b / (na * nb))


def structure_score(r: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """(r, z): Pearson correlation of a residual with a variable and its Fisher z * sqrt(n - 3).

    Under pure noise z is about standard normal, so |z| above tol.STRUCTURE_Z (after looking at
    a few dozen variables) says the residual follows that variable.
    """
    ok = np.isfinite(r) & np.isfinite(v)
    r, v = r[ok], v[ok]
    if r.size < 5 or np.std(v) == 0 or np.std(r) == 0:
        return 0.0, 0.0
    c = float(np.corrcoef(r, v)[0, 1])
    c = max(min(c, 0.999999), -0.999999)
    return c, float(math.atanh(c) * math.sqrt(r.size - 3))
