"""The effect library of the diagnosis: candidates of the vocabulary at their places.

A `Candidate` is one effect of the vocabulary (`REGISTRY`, declared once in flexarm.vocabulary
and re-exported here) at one place, with a physical parameter in the spec's unit. The diagnosis
never adds regression columns: a candidate's value goes into the plant's `Physics`
(flexarm.sim.plant), and the whole nominal model is evaluated again (flexarm.diagnose.model),
the equilibrium on the deflected geometry included.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm.sim.plant import Physics
from flexarm.vocabulary import REGISTRY, Place, ScaleContext

__all__ = ["REGISTRY", "Candidate", "candidates", "unit", "with_values", "typical_scale", "depends_on"]


@dataclass(frozen=True)
class Candidate:
    effect: str
    joint: int | None = None
    link: int | None = None
    gauge: int | None = None
    term: object = None        # a dictionary basis (flexarm.diagnose.dictionary.Basis) for effect "term"

    @property
    def label(self) -> str:
        if self.term is not None:
            return self.term.label
        return self.where.label(self.effect)

    @property
    def where(self) -> Place:
        return Place(self.joint, self.link, self.gauge)

    def place(self) -> dict:
        return self.where.as_dict()

    @property
    def kind(self):
        return self.term.kind if self.term is not None else REGISTRY[self.effect]


def unit(effect: str, units: dict) -> str:
    return REGISTRY[effect].unit_in(units)


def depends_on(c: Candidate, n: int) -> list[str]:
    """The variables the mismatch of `c` follows (spec: joint_compliance at joint 2 -> ["tau2"])."""
    return list(c.kind.depends_on(c.place(), n))


def candidates(n: int, with_strain: bool) -> list[Candidate]:
    """Every effect at every place it can take: joint effects, link effects, gauge effects, the rest."""
    out = []
    for where in (("joint",), ("link",), ("link", "gauge"), ()):
        for name, kind in REGISTRY.items():
            if kind.where != where or (kind.needs_strain and not with_strain):
                continue
            if where == ("joint",):
                out += [Candidate(name, joint=j) for j in range(1, n + 1)]
            elif where == ("link",):
                out += [Candidate(name, link=k) for k in range(1, n + 1)]
            elif where == ("link", "gauge"):
                out += [Candidate(name, link=k, gauge=g) for k in range(1, n + 1) for g in (1, 2)]
            else:
                out.append(Candidate(name))
    return out


def with_values(physics: Physics, cands, values) -> Physics:
    """`physics` plus each candidate's value (spec units), as the plant's numbers (radians)."""
    for c, v in zip(cands, values):
        if c.term is not None:
            physics = physics.add_term(c.term.key, c.term.quantity, c.term.index, c.term, float(v))
        else:
            physics = physics.add_value(c.effect, c.place(), float(v))
    return physics


def typical_scale(c: Candidate, model, tau: np.ndarray, shear_int: np.ndarray) -> float:
    """A size of the effect that moves the data visibly (about 0.1 deg or 0.1 % of the arm)."""
    total = float(np.sum(model.plant.model.weight)) + float(np.mean(model.payload))
    ctx = ScaleContext(tau, shear_int, float(np.sum(model.arm.lengths)), total)
    return float(c.kind.scale(ctx, c.place()))
