"""The symbolic-regression anchor of `flexarm prove --open-world` (issue 22 item 6): Operon.

Operon (pyoperon, the Python bindings of the Operon genetic-programming library) looks for an
expression of the per-pose variables without a dictionary. It regresses one value per pose, so
the residuals are first brought to one place at a time, on the same linearisation as the PySINDy
column (the named-effect fit of the diagnosis, its weighted residual r and noise levels):

- per place p (a joint's angle, a link's length, a gauge's reading) the weighted residual
  column J_p of a constant correction there; per pose k the least-squares correction
  f_k = -(J_pk . r_k) / |J_pk|^2 and what it removes, (J_pk . r_k)^2 / |J_pk|^2;
- the OPERON_PLACES places that remove most are regressed: f_k ~ g(variables) by Operon (one
  thread, a fixed seed and budget), its Pareto front (accuracy against length) cut by the
  Bayesian information criterion Operon computes;
- each place's g is scored on the whole weighted residual, r + J_p g: the extended BIC of the
  search's own terms (n log RSS/n + k log n, k = the expression's constants), against the fit
  without it; the best place is kept when it gains more than OPERON_MIN_GAIN, else no term.

The kept g is written as a term (its quantity, place and expression in the arm-file grammar) into
a copy of the arm file beside the named-effect fit, localised and checked on recording B as the
diagnosis' `--improved` file is. Poses where a place barely moves the residual (|J_pk|^2 below
OPERON_MIN_WEIGHT of the median) carry no information on f there and are left out of the
regression (Operon has no sample weights).
"""
from __future__ import annotations

import math
import re

import numpy as np

from flexarm.vocabulary import QUANTITIES

OPERON_PLACES = 2             # places regressed per case (the ones a free correction helps most)
OPERON_GENERATIONS = 200
OPERON_POPULATION = 500
OPERON_MAX_LENGTH = 20
OPERON_MAX_EVALUATIONS = 200000
OPERON_SEED = 1993
OPERON_SYMBOLS = "add,sub,mul,constant,variable,sin,cos,abs"   # no div: a pole between poses
OPERON_MIN_GAIN = 10.0        # BIC gain on the weighted residual a term must earn (strong evidence)
OPERON_MIN_WEIGHT = 0.1


def available() -> bool:
    try:
        import pyoperon.sklearn  # noqa: F401
    except ImportError:
        return False
    return True


def place_columns(search):
    """[(quantity, index, scale, J)] per place of the open search's dictionary, J (rows: poses,
    columns: weighted residual entries of the pose) of its constant correction; and the weighted
    residual R in the same layout, at the named-effect fit."""
    from flexarm.diagnose import dictionary as DI
    model, fitter, cur = search.model, search.fitter, search.final
    tau = model.state(cur.physics).tau
    order = list(QUANTITIES)
    places = sorted({(b.quantity, b.index, b.scale) for _, bs in DI.build(model, tau) for b in bs},
                    key=lambda p: (order.index(p[0]), p[1]))
    R = _per_pose(cur.blocks, cur.sigma, fitter.layout)
    out = []
    for quantity, index, scale in places:
        unit = DI.Basis.unit(quantity, index, scale).candidate()
        fitter.scales[unit] = scale
        out.append((quantity, index, scale, _per_pose(fitter.raw_column(unit), cur.sigma, fitter.layout)))
    return out, R, DI.basis_values(model, tau)


def _per_pose(blocks, sigma, layout):
    """Weighted residual entries as (poses, entries of a pose), NaN (a missing reading) as 0."""
    parts = [np.nan_to_num(np.asarray(blocks[b], dtype=float) / sigma[b], nan=0.0).reshape(len(blocks[b]), -1)
             for b in layout]
    return np.concatenate(parts, axis=1)


def regress(X, y, names):
    """Operon's model of y(X) on the Pareto front cut by BIC: (expression in `names`, constants)."""
    from pyoperon.sklearn import SymbolicRegressor
    reg = SymbolicRegressor(allowed_symbols=OPERON_SYMBOLS, objectives=["r2", "length"],
                            model_selection_criterion="bayesian_information_criterion", n_threads=1,
                            random_state=OPERON_SEED, generations=OPERON_GENERATIONS,
                            population_size=OPERON_POPULATION, max_length=OPERON_MAX_LENGTH,
                            max_evaluations=OPERON_MAX_EVALUATIONS)
    reg.fit(X, y)
    text = reg.get_model_string(reg.model_, 12, list(names))
    return text, reg.predict(X), _constants(text)


_NUMBER = re.compile(r"(?<![A-Za-z_0-9.])\d+(\.\d*)?([eE][-+]?\d+)?")


def _constants(text: str) -> int:
    return len(_NUMBER.findall(text))


def grammar(text: str) -> str:
    """Operon's infix model string in the arm-file term grammar (`^` is not there: `**`)."""
    return text.replace("^", "**")


def anchor(search):
    """(terms, scored places, variables) of the Operon anchor on one diagnosis' search: terms as
    arm-file effects entries (at most one), each regressed place's numbers, and the per-pose
    variables Operon was given (those of the dictionary that vary on the recording)."""
    cols, R, values = place_columns(search)
    names = [k for k, v in values.items() if np.ptp(np.asarray(v, dtype=float)) > 0]
    X = np.stack([np.asarray(values[k], dtype=float) for k in names], axis=1)
    rss0 = float(np.sum(R * R))
    n_rows = int(np.count_nonzero(R)) or 1
    gains = []
    for quantity, index, scale, J in cols:
        w = np.einsum("ij,ij->i", J, J)
        jr = np.einsum("ij,ij->i", J, R)
        ok = w > 0
        gains.append(float(np.sum(jr[ok] ** 2 / w[ok])))
    best = np.argsort(gains)[::-1][:OPERON_PLACES]
    scored, chosen = [], None
    for k in best:
        quantity, index, scale, J = cols[k]
        w = np.einsum("ij,ij->i", J, J)
        use = w > OPERON_MIN_WEIGHT * np.median(w[w > 0]) if np.any(w > 0) else w > 0
        f = -np.einsum("ij,ij->i", J, R)[use] / w[use]
        text, _, consts = regress(X[use], f, names)
        g = _evaluate(text, names, X)
        if g is None:
            scored.append({"quantity": quantity, "index": index, "expression": text, "delta_bic": None})
            continue
        rss = float(np.sum((R + J * g[:, None]) ** 2))
        delta = n_rows * math.log(max(rss, 1e-300) / rss0) + consts * math.log(n_rows)
        scored.append({"quantity": quantity, "index": index, "expression": text, "delta_bic": delta})
        if delta < -OPERON_MIN_GAIN and (chosen is None or delta < chosen[1]):
            chosen = ((quantity, index, scale, text), delta)
    if chosen is None:
        return [], scored, names
    quantity, index, scale, text = chosen[0]
    return [_entry(quantity, index, scale, text)], scored, names


def _evaluate(text, names, X):
    """The model's values on every pose, through the arm file's whitelist parser (None: outside
    the grammar or not finite)."""
    import sympy as sp

    from flexarm.derive.expr import ExpressionError, parse_term
    try:
        expr = parse_term(grammar(text), names)
    except ExpressionError:
        return None
    syms = [sp.Symbol(k, real=True) for k in names]
    fn = sp.lambdify(syms, expr, modules=["numpy"])
    with np.errstate(all="ignore"):
        g = np.broadcast_to(np.asarray(fn(*X.T), dtype=float), (len(X),))
    return g.copy() if np.all(np.isfinite(g)) else None


def _entry(quantity, index, scale, text) -> dict:
    keys = QUANTITIES[quantity].where
    place = {k: i + 1 for k, i in zip(keys, index)}
    return {"effect": "operon_term", **place, "quantity": quantity,
            "expression": f"{scale:.12g}*({grammar(text)})"}


def variables_of(entry, names) -> list[str]:
    """The variables an entry's expression uses (its `depends_on`)."""
    return [k for k in names if re.search(rf"(?<![A-Za-z_0-9]){re.escape(k)}(?![A-Za-z_0-9])", entry["expression"])]
