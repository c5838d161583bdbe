"""Findings of the search beyond the vocabulary: terms as the spec's findings, folded and named.

A term group's fitted coefficients become one expression in the arm file's grammar, the way its
family joins them (flexarm.diagnose.dictionary.Family: a harmonic pair as one phase-shifted
sine, else a sum); a lone basis of a family that folds (a centred variable) takes the named
constant at its place in by the family's `fold`, so that `0.002*(temperature - 19.8)` reads as thermal expansion with
its reference temperature instead of a length error beside a slope. The family's rules name it
(flexarm.diagnose.interpretations); the evidence is the per-pose value of the quantity that
would explain each pose alone, before and after, against the variable it depends on.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from flexarm.vocabulary import QUANTITIES, Place
from flexarm.diagnose import evidence as EV
from flexarm.diagnose import open_search as OS
from flexarm.diagnose.dictionary import CONSTANT, PLACE_KEYS, Basis, basis_values
from flexarm.diagnose.result import CONFIDENT, TermFinding, strength
from flexarm.diagnose.selector import moves

_CONSTANT_OF = {"joint_angle": "joint_offset", "link_length": "link_length"}


def _values(model, fit) -> dict:
    """What the terms are evaluated on: the dictionary's variables at `fit`'s torques."""
    return basis_values(model, model.state(fit.physics).tau)


def term_findings(search, osr, units: dict) -> tuple[list[TermFinding], list[dict], set]:
    """(findings, evidence, named candidates folded into a term) of the open search's final fit."""
    model, fit = search.model, osr.final
    values = _values(model, fit)
    step_of = {}
    for st in osr.steps:
        for c in st.cands:
            step_of[c] = st
    findings, evid, folded = [], [], set()
    for key, cs in moves(fit.cands):
        if cs[0].term is None:
            continue
        parts = [(c.term, fit.value_of(c)) for c in cs]
        b0 = parts[0][0]
        place = b0.place
        expr = b0.family.join(parts)
        size = np.zeros(model.rec.n)
        for b, v in parts:
            size = size + v * b(values)
        # A centred variable's constant: the named constant at the same place, folded in.
        const = _constant_at(fit, b0) if b0.family.fold is not None and len(parts) == 1 else None
        if const is not None:
            d = fit.value_of(const)
            with_it = b0.family.fold(b0, parts[0][1], d)
            if with_it is not None:
                expr, size = with_it, size + d
                folded.add(const)
        var = b0.variable
        name, sentence = b0.family.interpret(b0.quantity, var, place, b0.harmonic)
        st = step_of.get(cs[0])
        gain = _gain(st) if st is not None else 0.0
        unit = QUANTITIES[b0.quantity].unit_in(units)
        se = float(np.sqrt(np.sum([fit.stderr[fit.cands.index(c)] ** 2 for c in cs])))
        channel = "strain" if (b0.quantity == "gauge" and model.has_strain_channel) else "pose"
        delta = float(st.fit.crit - st.prev.crit) if st else 0.0
        grade = strength(delta)
        f = TermFinding(
            effect=name, place=Place(**place), quantity=b0.quantity, expression=expr,
            depends_on=tuple(b0.variables), interpretation=sentence, value=float(np.max(np.abs(size))),
            unit=unit, stderr=se, delta_ebic=delta, channel=channel, variable=var,
            evidence=f"the {b0.quantity.replace('_', ' ')} correction follows {var or 'nothing'}: "
                     f"the term removes {gain:.0%} of the squared residual, in declared or estimated "
                     f"noise units, that the named effects left",
            term_group=b0.group, strength=grade, tentative=grade not in CONFIDENT,
            competing=tuple((a.move.label, a.delta) for a in st.aliases) if st is not None else ())
        findings.append((cs, f))
        evid.append(_evidence(search, osr, b0, var, values, st))
    # A constant term folded into a centred variable's expression is in that expression: its own
    # finding would count it twice (in --improved, in what the controller is derived from).
    keep = [k for k, (cs, _) in enumerate(findings) if not all(c in folded for c in cs)]
    return [findings[k][1] for k in keep], [evid[k] for k in keep], folded


def _constant_at(fit, b0: Basis):
    """The constant correction at the basis' place among the fit's (the last one listed)."""
    const = None
    for c in fit.cands:
        if c.term is None and c.effect == _CONSTANT_OF.get(b0.quantity) and c.place() == b0.place:
            const = c
        elif (c.term is not None and c.term.family is CONSTANT and c.term.quantity == b0.quantity
              and c.term.index == b0.index):
            const = c
    return const


def _gain(st) -> float:
    a = sum(float(np.nansum((r / st.prev.sigma[b]) ** 2)) for b, r in st.prev.blocks.items())
    c = sum(float(np.nansum((r / st.prev.sigma[b]) ** 2)) for b, r in st.fit.blocks.items())
    return max(0.0, 1.0 - c / a) if a > 0 else 0.0


def _evidence(search, osr, b0: Basis, var: str, values: dict, st) -> dict:
    """Per pose, the correction at the term's place that would explain that pose alone."""
    fitter = search.fitter
    unit = Basis.unit(b0.quantity, b0.index, b0.scale).candidate()
    sigma = (st.fit if st else osr.final).sigma
    prev = st.prev if st else search.final
    _, before = EV.apparent(fitter, prev, unit, sigma)
    _, after = EV.apparent(fitter, osr.final, unit, sigma)
    x = values.get(var, np.asarray(search.model.rec.sample, dtype=float))
    where = ", ".join(f"{k} {v}" for k, v in zip(PLACE_KEYS[b0.quantity], (i + 1 for i in b0.index)))
    return {"variable": var or "sample", "x": np.asarray(x, dtype=float), "before": before, "after": after,
            "ok": np.isfinite(before), "shown_as": f"apparent {b0.quantity.replace('_', ' ')} correction ({where})",
            "unit": QUANTITIES[b0.quantity].unit_in(search.model.arm.units)}


def still_left(search, osr) -> dict:
    shim = SimpleNamespace(final=osr.final, model=search.model)
    return OS.leftover(search.model, osr.final, shim)
