"""Nonlinear least squares of effect parameters on the full model, and the linearised screening.

Parameters are fitted in *scaled* units (value / typical size, `effects.typical_scale`), so one
step of every candidate moves the data about equally and the Jacobian's conditioning speaks of
directions, not units. Residual blocks are weighted by their noise level; the levels are
re-estimated at every step (sigma_b^2 = SSR_b / n_b), so the fit converges to the maximum of
the likelihood with the noise profiled out (flexarm.diagnose.selection).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np

from flexarm import tolerances as tol
from flexarm.diagnose import selection as S
from flexarm.diagnose.effects import Candidate, typical_scale, with_values
from flexarm.diagnose.model import RecordingModel
from flexarm.sim import lockstep

FD_STEP = tol.FIT_FD_STEP
MAX_STEPS = tol.FIT_MAX_STEPS
STEP_TOL = tol.FIT_STEP_TOL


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
    """Fits of effect sets on one recording.

    Every candidate's Jacobian column is computed once, at the nominal model (one plant solve
    each), and reused: by the screening and as the chord of every fit's Gauss-Newton iteration
    (the residual itself is evaluated on the full nonlinear model at every step; effects are a
    small change of the geometry, so the chord converges in a handful of steps). The Jacobian is
    evaluated afresh at each solution for the standard errors and the identifiability check.
    `parent=(fitter, rows)` makes a fitter of a subset of the poses that reuses those columns.
    """

    def __init__(self, model: RecordingModel, cands, scales: dict | None = None, parent=None):
        self.model = model
        if scales is None:
            st = model.state(model.base)
            var = model.variables()
            shear_int = np.stack([var[f"shear integral {i + 1}"] for i in range(model.n)], axis=1)
            scales = {c: typical_scale(c, model, st.tau, shear_int) for c in cands}
        self.scales = scales
        self.layout = model.blocks_layout()
        self.parent = parent
        self._cols = {}
        self._base_blocks = None
        # A search asks for the same fit (effects, start) and the same held-out folds again and
        # again (forward, exchange, elimination, rebuild): each is computed once per fitter.
        self._fits = {}
        self._held = {}
        self._folds = None
        alive = [c for c in cands if scales.get(c, 0.0) > 0]
        if parent is None and alive:
            # An effect that leaves every residual unchanged on this data (a joint spring where
            # no torque acts) has no signature: it is reported, not fitted.
            self._base_blocks = self.blocks([], [])
            sigma = self.mle_sigma(self._base_blocks)
            # the columns are independent solves: solved together (flexarm.sim.lockstep)
            cols = lockstep.run([partial(self.raw_column, c) for c in alive])
            norms = {c: float(np.linalg.norm(self.weighted(col, sigma))) for c, col in zip(alive, cols)}
            ref = float(np.median(list(norms.values())))
            alive = [c for c in alive if norms[c] > tol.DEAD_COLUMN_REL * ref]
        self.cands = alive
        self.dead = [c for c in cands if c not in alive]

    # ---------------------------------------------------------------- vectors
    def physics(self, cands, p):
        return with_values(self.model.base, cands, [pi * self.scales[c] for c, pi in zip(cands, p)])

    def blocks(self, cands, p):
        return self.model.residuals(self.physics(cands, p))

    def weighted(self, blocks, sigma):
        parts = [np.nan_to_num(blocks[b] / sigma[b], nan=0.0).ravel() for b in self.layout]
        return np.concatenate(parts)

    def raw_column(self, c):
        """d residual blocks / d (scaled parameter of c) at the nominal model (cached)."""
        if c not in self._cols:
            if self.parent is not None:
                pf, rows = self.parent
                self._cols[c] = {b: v[rows] for b, v in pf.raw_column(c).items()}
            else:
                if self._base_blocks is None:
                    self._base_blocks = self.blocks([], [])
                r1 = self.blocks([c], [FD_STEP])
                self._cols[c] = {b: (r1[b] - self._base_blocks[b]) / FD_STEP for b in r1}
        return self._cols[c]

    def has_column(self, c) -> bool:
        return c in self._cols

    def set_column(self, c, column: dict, scale: float) -> None:
        """A candidate whose column is known without a plant solve (a dictionary basis: its place's
        constant correction times the basis' value at each pose), in units of `scale`."""
        self.scales[c] = scale
        self._cols[c] = column

    def columns(self, cands, p, extra, sigma, base_vec=None):
        """Weighted d residual / d (scaled parameter) of each candidate in `extra`, at (cands, p)."""
        if base_vec is None:
            base_vec = self.weighted(self.blocks(cands, p), sigma)
        cols = [(self.weighted(b, sigma) - base_vec) / FD_STEP
                for b in lockstep.run([partial(self._stepped, cands, p, c) for c in extra])]
        return np.stack(cols, axis=1) if cols else np.zeros((base_vec.size, 0))

    def _stepped(self, cands, p, c):
        """The residual blocks with c's scaled parameter one FD_STEP up (c added at 0 if new)."""
        if c in cands:
            pp = np.array(p, dtype=float)
            pp[cands.index(c)] += FD_STEP
            return self.blocks(cands, pp)
        return self.blocks(list(cands) + [c], list(p) + [FD_STEP])

    def chord(self, cands, sigma):
        if not cands:
            return np.zeros((sum(self.model.rec.n * m for m in self.layout.values()), 0))
        return np.stack([self.weighted(self.raw_column(c), sigma) for c in cands], axis=1)

    @staticmethod
    def mle_sigma(blocks):
        out = {}
        for b, r in blocks.items():
            r = r[np.isfinite(r)]
            out[b] = max(float(np.sqrt(np.mean(r * r))) if r.size else 1.0, 1e-300)
        return out

    # ---------------------------------------------------------------- fits
    def fit(self, cands, K: int, x0=None, sigma=None, final_jacobian=True) -> Fit:
        """Least squares with the noise levels profiled out (re-estimated at every step).

        The same effects from the same start give the same fit: it is computed once (a copy is
        returned, since callers re-base its criterion)."""
        key = (tuple(cands), K, None if x0 is None else np.asarray(x0, dtype=float).tobytes(), final_jacobian)
        if key not in self._fits:
            self._fits[key] = self._fit(list(cands), K, x0, final_jacobian)
        return replace(self._fits[key])

    def _fit(self, cands, K, x0, final_jacobian) -> Fit:
        p = np.zeros(len(cands)) if x0 is None else np.array(x0, dtype=float)
        blocks = self.blocks(cands, p)
        sigma = None
        if cands:
            for _ in range(MAX_STEPS):
                sigma = self.mle_sigma(blocks)
                r = self.weighted(blocks, sigma)
                J = self.chord(cands, sigma)
                step = np.linalg.lstsq(J, -r, rcond=None)[0]
                p = p + step
                blocks = self.blocks(cands, p)
                if np.max(np.abs(step)) < STEP_TOL:
                    break
        sigma = self.mle_sigma(blocks)
        return self._finish(cands, p, sigma, K, blocks, final_jacobian)

    def _finish(self, cands, p, sigma, K, blocks, final_jacobian=True):
        if final_jacobian:
            J = self.columns(cands, p, cands, sigma, base_vec=self.weighted(blocks, sigma))
        else:
            J = self.chord(cands, sigma)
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

    # ---------------------------------------------------------------- held-out folds
    def folds(self):
        """Per fold: (held-out rows, a fitter of the other poses, the model of the held-out ones)."""
        if self._folds is None:
            N = self.model.rec.n
            folds = []
            for test in S.folds(N):
                train = np.setdiff1d(np.arange(N), test)
                ftrain = Fitter(self.model.subset(train), [], scales=self.scales, parent=(self, train))
                folds.append((test, ftrain, self.model.subset(test)))
            self._folds = folds     # whole, in one step: fits taking turns (sim.lockstep) may ask at once
        return self._folds

    def held_out(self, fit: Fit) -> dict:
        """k-fold: every pose predicted by a fit of the same effects that did not see it."""
        x0 = [v / self.scales[c] for c, v in zip(fit.cands, fit.values)]
        key = (fit.cands, np.asarray(x0, dtype=float).tobytes())
        if key not in self._held:
            self._held[key] = self._held_out(fit, x0)
        return dict(self._held[key])

    def _held_out(self, fit: Fit, x0) -> dict:
        if not fit.cands:
            blocks = {b: v.copy() for b, v in fit.blocks.items()}
        else:
            blocks = {b: np.full_like(v, np.nan) for b, v in fit.blocks.items()}
            folds = self.folds()
            # the folds are independent fits: solved together (flexarm.sim.lockstep)
            for (test, _, _), r in zip(folds, lockstep.run([partial(_predicted, ftrain, mtest, fit.cands, x0)
                                                            for _, ftrain, mtest in folds])):
                for b in blocks:
                    blocks[b][test] = r[b]
        flat = {b: v.ravel() for b, v in blocks.items()}
        return {"blocks": blocks, "crit": S.neg2loglik(flat)}

    def screen(self, current: Fit, pool) -> list[tuple[float, Candidate, np.ndarray]]:
        """Linearised chi-square drop of adding each candidate to `current` (others projected out)."""
        cands = list(current.cands)
        sigma = current.sigma
        r = self.weighted(current.blocks, sigma)
        pool = [c for c in pool if c not in cands]
        J = self.chord(pool, sigma)
        if cands:
            Jc = self.chord(cands, sigma)
            J = J - Jc @ np.linalg.lstsq(Jc, J, rcond=None)[0]
        out = []
        for k, c in enumerate(pool):
            j = J[:, k]
            jj = float(j @ j)
            score = 0.0 if jj == 0 else float((j @ r) ** 2 / jj)
            out.append((score, c, j))
        out.sort(key=lambda t: -t[0])
        return out


def _predicted(ftrain: Fitter, mtest: RecordingModel, cands, x0) -> dict:
    """The held-out poses' residuals under the fit of `cands` to the other poses (one fold)."""
    return mtest.residuals(ftrain.fit(cands, 1, x0=x0, final_jacobian=False).physics)
