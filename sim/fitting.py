"""Nonlinear least squares of effect parameters on the full model, and the linearised screening.

Parameters are fitted in *scaled* units (value / typical size, `effects.typical_scale`), so one
step of every candidate moves the data about equally and the Jacobian's conditioning speaks of
directions, not units. Residual blocks are weighted by their noise level; the levels are
re-estimated from the fit (sigma_b^2 = SSR_b / n_b) until they settle, which is the maximum of
the likelihood with the noise profiled out (flexarm.sim.selection).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from flexarm.sim import selection as S
from flexarm.sim.effects import Candidate, RecordingModel, typical_scale, with_values

FD_STEP = 1e-3          # finite-difference step in scaled units (1e-4 deg for an offset)
SIGMA_ROUNDS = 3


@dataclass
class Fit:
    cands: tuple[Candidate, ...]
    values: np.ndarray            # spec units
    stderr: np.ndarray
    blocks: dict[str, np.ndarray]
    sigma: dict[str, float]
    J: np.ndarray                 # weighted Jacobian in scaled units, at the solution
    ident: dict
    physics: object
    crit: float = 0.0             # extended BIC
    bic: float = 0.0
    notes: list = field(default_factory=list)

    def value_of(self, c):
        return float(self.values[self.cands.index(c)])


class Fitter:
    def __init__(self, model: RecordingModel, cands, scales: dict | None = None):
        self.model = model
        st = model.state(model.base)
        var = model.variables()
        shear_int = np.stack([var[f"shear integral {i + 1}"] for i in range(model.n)], axis=1)
        if scales is None:
            scales = {c: typical_scale(c, model, st.tau, shear_int) for c in cands}
        self.scales = scales
        self.cands = [c for c in cands if scales.get(c, 0.0) > 0]
        self.dead = [c for c in cands if not scales.get(c, 0.0) > 0]
        self.layout = model.blocks_layout()

    # ---------------------------------------------------------------- vectors
    def physics(self, cands, p):
        return with_values(self.model.base, cands, [pi * self.scales[c] for c, pi in zip(cands, p)])

    def blocks(self, cands, p):
        return self.model.residuals(self.physics(cands, p))

    def weighted(self, blocks, sigma):
        parts = [np.nan_to_num(blocks[b] / sigma[b], nan=0.0).ravel() for b in self.layout]
        return np.concatenate(parts)

    def columns(self, cands, p, extra, sigma, base_vec=None):
        """Weighted d residual / d (scaled parameter) of each candidate in `extra`, at (cands, p)."""
        if base_vec is None:
            base_vec = self.weighted(self.blocks(cands, p), sigma)
        cols = []
        for c in extra:
            if c in cands:
                k = cands.index(c)
                pp = np.array(p, dtype=float)
                pp[k] += FD_STEP
                v = self.weighted(self.blocks(cands, pp), sigma)
            else:
                v = self.weighted(self.blocks(list(cands) + [c], list(p) + [FD_STEP]), sigma)
            cols.append((v - base_vec) / FD_STEP)
        return np.stack(cols, axis=1) if cols else np.zeros((base_vec.size, 0))

    @staticmethod
    def mle_sigma(blocks):
        out = {}
        for b, r in blocks.items():
            r = r[np.isfinite(r)]
            out[b] = max(float(np.sqrt(np.mean(r * r))) if r.size else 1.0, 1e-300)
        return out

    # ---------------------------------------------------------------- fits
    def fit(self, cands, K: int, x0=None, sigma=None) -> Fit:
        cands = list(cands)
        p = np.zeros(len(cands)) if x0 is None else np.array(x0, dtype=float)
        if sigma is None:
            sigma = self.mle_sigma(self.blocks(cands, p))
        for _ in range(SIGMA_ROUNDS):
            if cands:
                res = least_squares(lambda x: self.weighted(self.blocks(cands, x), sigma), p,
                                    jac=lambda x: self.columns(cands, x, cands, sigma),
                                    method="lm", xtol=1e-10, ftol=1e-10, max_nfev=60)
                p = res.x
            new = self.mle_sigma(self.blocks(cands, p))
            settled = all(abs(new[b] / sigma[b] - 1.0) < 1e-3 for b in new)
            sigma = new
            if settled:
                break
        return self._finish(cands, p, sigma, K)

    def _finish(self, cands, p, sigma, K):
        blocks = self.blocks(cands, p)
        J = self.columns(cands, p, cands, sigma)
        ident = S.identifiability(J) if cands else {"rank": 0, "condition": 1.0, "columns": 0, "identifiable": True}
        scale = np.array([self.scales[c] for c in cands])
        try:
            cov = np.linalg.inv(J.T @ J) if cands else np.zeros((0, 0))
            se = np.sqrt(np.clip(np.diag(cov), 0, None)) * scale
        except np.linalg.LinAlgError:
            se = np.full(len(cands), np.inf)
        fit = Fit(tuple(cands), p * scale, se, blocks, sigma, J, ident, self.physics(cands, p))
        flat = {b: blocks[b].ravel() for b in blocks}
        fit.crit = S.ebic(flat, len(cands), K)
        fit.bic = S.bic(flat, len(cands))
        return fit

    def screen(self, current: Fit, pool) -> list[tuple[float, Candidate, np.ndarray]]:
        """Linearised chi-square drop of adding each candidate to `current` (others projected out)."""
        cands = list(current.cands)
        p = current.values / np.array([self.scales[c] for c in cands]) if cands else np.zeros(0)
        sigma = current.sigma
        r = self.weighted(current.blocks, sigma)
        pool = [c for c in pool if c not in cands]
        J = self.columns(cands, p, pool, sigma, base_vec=r)
        if cands:
            Jc = current.J
            J = J - Jc @ np.linalg.lstsq(Jc, J, rcond=None)[0]
        out = []
        for k, c in enumerate(pool):
            j = J[:, k]
            jj = float(j @ j)
            score = 0.0 if jj == 0 else float((j @ r) ** 2 / jj)
            out.append((score, c, j))
        out.sort(key=lambda t: -t[0])
        return out
