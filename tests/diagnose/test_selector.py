"""The stepwise selector (flexarm.diagnose.selector) on small linear problems, against an
exhaustive search.

The plant is replaced by a linear model (each candidate's value moves the residual along a
fixed column, y = X b + noise), so the real Fitter (Gauss-Newton, held-out folds,
identifiability) and the two searches' policies run unchanged on a problem whose every subset of
moves can be fitted. The reference is independent of the selector's loop: every admissible
subset of at most `max_moves` moves fitted and scored by the same criterion; the selection must
be its best, and the path (added, exchanged, removed) must lower the criterion at every add and
exchange."""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from flexarm import tolerances as tol
from flexarm.diagnose import selector as SL
from flexarm.diagnose.effects import Candidate
from flexarm.diagnose.fitting import Fitter
from flexarm.diagnose.open_search import Open
from flexarm.diagnose.search import Named

NAMED = [Candidate("joint_offset", joint=j) for j in (1, 2, 3)] + [Candidate("link_length", link=k) for k in (1, 2, 3)]


@dataclass(frozen=True)
class Physics:
    """The linear model's parameters: (effect or term key, place) -> value."""
    values: tuple = ()

    def add_value(self, name, place, value):
        return Physics(self.values + (((name, tuple(sorted(place.items()))), float(value)),))

    def add_term(self, key, quantity, index, function, coefficient):
        return Physics(self.values + ((key, float(coefficient)),))


@dataclass(frozen=True)
class Term:
    """A stand-in for a dictionary basis: what a term candidate needs to be a move of a group."""
    quantity: str
    index: tuple
    group: str
    key: str

    @property
    def kind(self):
        return SimpleNamespace(positive=False)       # a term's coefficient has either sign

    @property
    def label(self):
        return f"{self.quantity} {self.index}: {self.key}"


class LinearModel:
    """A recording model whose residual is X b - y (one block, "xy", one entry per pose)."""

    def __init__(self, X: np.ndarray, y: np.ndarray, cands):
        self.X, self.y, self.cands = X, y, list(cands)
        self.rec = SimpleNamespace(n=len(y))
        self.base = Physics()

    def key(self, c):
        return c.term.key if c.term is not None else (c.effect, tuple(sorted(c.place().items())))

    def residuals(self, physics):
        b = np.zeros(len(self.cands))
        keys = [self.key(c) for c in self.cands]
        for k, v in physics.values:
            b[keys.index(k)] += v
        return {"xy": (self.X @ b - self.y)[:, None]}

    def blocks_layout(self):
        return {"xy": 1}

    def subset(self, rows):
        return LinearModel(self.X[rows], self.y[rows], self.cands)


def problem(seed, truth, n=80, cands=NAMED, corr=None, noise=1.0):
    """(fitter, true coefficients) of y = X b + noise; `corr` = (k, mix, spread): column k made a
    mix of the others plus noise of that spread."""
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((n, len(cands)))
    if corr is not None:
        k, mix, spread = corr
        X[:, k] = X @ np.asarray(mix) + spread * rng.standard_normal(n)
    b = np.zeros(len(cands))
    for k, v in truth.items():
        b[k] = v
    y = X @ b + noise * rng.standard_normal(n)
    model = LinearModel(X, y, cands)
    return Fitter(model, cands, scales={c: 1.0 for c in cands}), b


def named_selection(fitter):
    K = len(fitter.cands)
    nominal = fitter.fit([], K)
    sel = SL.Selection(fitter, K, nominal, nominal, SL.held_out(fitter, nominal))
    return SL.select(Named(fitter), sel)


def exhaustive(fitter, pool, K, start=(), most=tol.MAX_EFFECTS):
    """Every admissible subset of at most `most` moves of `pool` beside `start`, by the criterion."""
    best = None
    for m in range(most + 1):
        for sub in itertools.combinations(pool, m):
            cands = [*start, *(c for mv in sub for c in mv.cands)]
            f = fitter.fit(cands, K)
            if cands and not SL.admissible(f):
                continue
            crit = SL.criterion(f, K)
            if best is None or crit < best[0]:
                best = (crit, set(cands))
    return best


def check_path(sel):
    for p in sel.path:
        if p.action in ("add", "exchange"):
            assert p.crit_after < p.crit_before, p
        else:
            # the named search takes out a move when the criterion or the held-out poses say so
            assert p.crit_after <= p.crit_before or p.cv_after <= p.cv_before, p
    if sel.path:
        assert sel.path[-1].crit_after == sel.final.crit


@pytest.mark.parametrize("seed", range(6))
def test_the_named_selection_is_the_best_subset(seed):
    rng = np.random.default_rng(100 + seed)
    truth = {int(k): float(rng.choice([-1, 1]) * rng.uniform(0.5, 1.0))
             for k in rng.choice(len(NAMED), size=1 + seed % 3, replace=False)}
    fitter, b = problem(seed, truth)
    sel = named_selection(fitter)
    K = len(fitter.cands)
    crit, cands = exhaustive(fitter, [SL.Move.of(c) for c in fitter.cands], K)
    assert set(sel.final.cands) == cands == {NAMED[k] for k in truth}
    assert SL.criterion(sel.final, K) == pytest.approx(crit, abs=1e-9)
    check_path(sel)
    assert [p.action for p in sel.path][:len(truth)] == ["add"] * len(truth)
    # the values are least squares' (numpy, on the chosen columns)
    cols = [NAMED.index(c) for c in sel.final.cands]
    ref = np.linalg.lstsq(fitter.model.X[:, cols], fitter.model.y, rcond=None)[0]
    assert np.allclose(sel.final.values, ref, atol=1e-8)
    # what each move earns: the final model without it, fitted afresh, against the final one
    for st in sel.steps:
        rest = [c for c in sel.final.cands if c not in st.cands]
        assert st.earned == pytest.approx(SL.criterion(fitter.fit(rest, K), K) - SL.criterion(sel.final, K), abs=1e-6)
        assert st.earned > 0


def test_nothing_is_selected_on_noise():
    for seed in range(4):
        fitter, _ = problem(50 + seed, {})
        sel = named_selection(fitter)
        assert sel.final.cands == () and sel.path == [] and not sel.added


def test_a_first_choice_the_others_make_redundant_is_taken_out():
    """Column 2 is nearly the sum of columns 0 and 1, which carry the truth: the forward pass takes
    column 2 first (it explains most alone), then 0 and 1; the exchange and the elimination must
    end at {0, 1}, the exhaustive search's best."""
    mix = [1.0, 1.0, 0, 0, 0, 0]
    for seed in range(5):
        fitter, _ = problem(seed, {0: 1.0, 1: 1.0}, n=120, corr=(2, mix, 0.5), noise=0.4)
        sel = named_selection(fitter)
        K = len(fitter.cands)
        assert sel.path[0].move == SL.Move.of(NAMED[2])
        crit, cands = exhaustive(fitter, [SL.Move.of(c) for c in fitter.cands], K)
        assert set(sel.final.cands) == cands == {NAMED[0], NAMED[1]}
        assert [p.action for p in sel.path][-1] == "remove"
        assert SL.Move.of(NAMED[2]) in [m for m, _ in sel.rejected]
        check_path(sel)
        # the steps are rebuilt in the final model's order, from the start
        assert sel.steps[0].prev is sel.start and sel.steps[-1].fit is sel.final
        assert [st.move for st in sel.steps] == [SL.Move.of(c) for c in sel.final.cands]


def _terms():
    """Two groups of two columns (a harmonic's sine and cosine, say) and two single terms."""
    groups = [("g1", 2), ("g2", 2), ("s1", 1), ("s2", 1)]
    cands, pool = [], []
    for name, size in groups:
        cs = tuple(Candidate("term", joint=1, term=Term("joint_angle", (0,), name, f"{name}.{i}")) for i in range(size))
        cands += cs
        pool.append(SL.Move(name, cs))
    return cands, pool


@pytest.mark.parametrize("seed", range(4))
def test_the_open_selection_counts_a_group_as_one_move(seed):
    """Groups enter whole, the criterion charges C(K, m) over moves (not columns), and the
    selection is again the best subset of moves."""
    cands, pool = _terms()
    truth = [{0: 0.8, 1: -0.6}, {2: 0.7, 3: 0.7, 4: -0.9}, {5: 1.0}, {0: 0.9, 1: 0.4, 5: -0.8}][seed]
    fitter, _ = problem(seed, truth, n=150, cands=cands)
    K = len(pool) + 3                       # three more moves in the pool than fitted here: C(K, m) sees them
    start = fitter.fit([], K)
    start.crit = SL.criterion(start, K)
    sel = SL.select(Open(fitter, pool, K), SL.Selection(fitter, K, start, start, SL.held_out(fitter, start)))
    crit, chosen = exhaustive(fitter, pool, K, most=tol.MAX_TERMS)
    assert set(sel.final.cands) == chosen == {cands[k] for k in truth}
    assert {st.move for st in sel.steps} == {mv for mv in pool if set(mv.cands) & chosen}
    check_path(sel)
    # the criterion by hand: -2 log L with the noise profiled out, log n per column, and
    # 2 gamma log C(K, m) for the m moves (a group is one)
    m = len({c.term.group for c in sel.final.cands})
    assert len(SL.moves(sel.final.cands)) == m
    r = sel.final.blocks["xy"].ravel()
    n, p = r.size, len(sel.final.cands)
    ref = n * math.log(float(r @ r) / n) + p * math.log(n) + 2 * tol.EBIC_GAMMA * math.log(math.comb(K, m))
    assert SL.criterion(sel.final, K) == pytest.approx(ref, abs=1e-8)
