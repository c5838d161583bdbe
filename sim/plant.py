"""The quasi-static plant: what a real arm would do, for the controller and the diagnosis.

Contract
--------
    plant = Plant(arm)                          # arm: flexarm.derive.armfile.Arm
    plant = Plant(arm, effects=[Effect(...)])   # extra physics (default: arm.effects)
    plant = Plant(arm, physics=Physics(...))    # or the same as numbers, in radians
    st = plant.solve(q_encoder_rad, payload=None)   # payload None -> arm.payload

`q_encoder_rad` has shape (n,) or (..., n) (vectorised over poses); `payload` is a scalar or
broadcasts against the leading shape. `solve` returns a `State` whose arrays carry the leading
shape of the poses:

    q_true (..., n)     joint angles the arm really takes (encoder + offset - yield - play)
    D, dth (..., n)     tip deflection along n_i and clockwise tip rotation of every link
    strains (..., n, 2) what the gauges read: dimensionless (x 1e6 for microstrain), with gains
    strains_true        the same without gauge gains
    loads (..., n, 3)   (Ft, M0, c) at each link's tip, c = g . n_i (the TRUE gravity)
    tau (..., n)        joint torques of conventions.md, clockwise positive
    points (..., n+1, 2) base, deflected joints, end-effector
    pose (..., 3)       end-effector (x, y, phi), phi in rad
    iterations, converged

Physics: uniform or profiled links through their Castigliano compliance and own-weight
integrals (flexarm.derive.beam.link_beam), own weight, tip weights and the payload at the end-effector,
all solved on the deflected geometry (flexarm.runtime.statics). The effect vocabulary of
../shared/spec/diagnosis.md is real physics inside that equilibrium, not an output correction:

    joint_offset      (deg)        true angle = encoder + value
    joint_compliance  (deg/torque) joint yields clockwise by value * tau_j (tau from the yielded
                                   geometry: iterated with the deflections)
    joint_backlash    (deg)        sits value/2 clockwise when tau_j > 0, ccw when tau_j < 0
    link_length       (length)     kinematic length + value (lever arms of everything beyond
                                   move with it; the beam's stiffness and weight stay nominal)
    gauge_gain        (fraction)   reading = (1 + value) * true strain
    shear             (1/force)    extra transverse tip deflection value * integral_0^L V dl,
                                   V = Ft + c * integral_0^l G; the bending gauges do not see it
                                   (it moves the tip, not the tip's tangent; the shear sag of the
                                   link's own weight along the link is not carried to lever arms)
    tip_weight        (force)      extra lumped weight at the link's tip
    gravity_tilt      (deg)        gravity rotated counter-clockwise by value

Links without EI (identified Z only, e.g. arms/feng2.yaml) cannot be simulated: `Plant` raises
`PlantError` naming the link.

Speed: building a Plant derives the beams (SymPy, cached per link); `plant.with_physics(...)`
reuses them, so a fit can make thousands of plants cheaply. `solve` on a batch of poses costs
about the same as on one.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from flexarm import tolerances as tol
from flexarm.errors import InputError
from flexarm.runtime.statics import StaticModel, equilibrium


class PlantError(InputError):
    """The arm file lacks what the plant needs (EI of a link)."""


@dataclass(frozen=True)
class Physics:
    """Effect values as numbers, radians for angles; zeros are the nominal model."""
    joint_offset: np.ndarray
    joint_compliance: np.ndarray
    joint_backlash: np.ndarray
    link_length: np.ndarray
    gauge_gain: np.ndarray          # (n, 2)
    shear: np.ndarray
    tip_weight: np.ndarray
    gravity_tilt: float = 0.0

    @classmethod
    def nominal(cls, n: int) -> "Physics":
        z = np.zeros(n)
        return cls(z.copy(), z.copy(), z.copy(), z.copy(), np.zeros((n, 2)), z.copy(), z.copy(), 0.0)

    @classmethod
    def from_effects(cls, effects, n: int) -> "Physics":
        p = cls.nominal(n)
        for e in effects:
            p = p.add(e)
        return p

    def add(self, effect) -> "Physics":
        """This physics plus one `armfile.Effect` (values add up when an effect repeats)."""
        name, v = effect.effect, float(effect.value)
        deg = math.radians
        if name == "gravity_tilt":
            return replace(self, gravity_tilt=self.gravity_tilt + deg(v))
        if name in ("joint_offset", "joint_compliance", "joint_backlash"):
            arr = getattr(self, name).copy()
            arr[_index(effect.joint, len(arr), name, "joint")] += deg(v)
            return replace(self, **{name: arr})
        if name in ("link_length", "shear", "tip_weight"):
            arr = getattr(self, name).copy()
            arr[_index(effect.link, len(arr), name, "link")] += v
            return replace(self, **{name: arr})
        if name == "gauge_gain":
            arr = self.gauge_gain.copy()
            i = _index(effect.link, arr.shape[0], name, "link")
            j = _index(effect.gauge, 2, name, "gauge")
            arr[i, j] += v
            return replace(self, gauge_gain=arr)
        raise ValueError(f"the plant has no physics for effect {name!r}")


def _index(k, n, name, what):
    if k is None or not 1 <= int(k) <= n:
        raise ValueError(f"{name}: {what} {k} is not between 1 and {n}")
    return int(k) - 1


@dataclass
class State:
    q_true: np.ndarray
    D: np.ndarray
    dth: np.ndarray
    strains: np.ndarray
    strains_true: np.ndarray
    loads: np.ndarray
    tau: np.ndarray
    points: np.ndarray
    pose: np.ndarray
    iterations: int
    converged: np.ndarray
    payload: np.ndarray = field(default=None)

    @property
    def joints(self):
        """Joint positions (base first), the vocabulary's name for `points[..., :-1, :]`."""
        return self.points[..., :-1, :]


@functools.lru_cache(maxsize=256)
def _beam(link):
    from flexarm.derive.beam import link_beam     # SymPy: only when a plant is built
    return link_beam(link)


class Plant:
    def __init__(self, arm, effects=None, physics: Physics | None = None):
        self.arm = arm
        n = len(arm.links)
        self.n = n
        beams = []
        for i, link in enumerate(arm.links, start=1):
            b = _beam(link)
            if b.compliance is None:
                raise PlantError(f"{arm.path or arm.name}: links[{i - 1}].EI: the plant needs the "
                                 f"link's stiffness; link {i} has identified Z constants only")
            beams.append(b)
        self.beams = beams
        if physics is None:
            physics = Physics.from_effects(arm.effects if effects is None else effects, n)
        elif effects:
            physics = _plus(physics, effects)
        self.physics = physics
        self._base = StaticModel(
            lengths=np.array(arm.lengths, dtype=float),
            gravity=np.array(arm.gravity, dtype=float),
            compliance=np.array([b.compliance for b in beams], dtype=float),
            cw=np.array([[b.compliance[0, 2], b.compliance[1, 2], b.c33] for b in beams]),
            weight=np.array([b.weight for b in beams]),
            moment=np.array([b.moment for b in beams]),
            tip_weight=np.array([k.tip_weight for k in arm.links], dtype=float),
        )
        self.sensitivity = np.array([b.sensitivity if b.sensitivity is not None else np.zeros((2, 3))
                                     for b in beams], dtype=float)
        self.has_gauges = np.array([b.sensitivity is not None for b in beams])
        self.model = self._apply(physics)

    def _apply(self, p: Physics) -> StaticModel:
        b = self._base
        ct, st = math.cos(p.gravity_tilt), math.sin(p.gravity_tilt)
        g = np.array([ct * b.gravity[0] - st * b.gravity[1], st * b.gravity[0] + ct * b.gravity[1]])
        return b.with_(lengths=b.lengths + p.link_length, gravity=g,
                       tip_weight=b.tip_weight + p.tip_weight, shear=np.asarray(p.shear, dtype=float),
                       joint_offset=p.joint_offset, joint_compliance=p.joint_compliance,
                       joint_backlash=p.joint_backlash)

    def with_physics(self, physics: Physics) -> "Plant":
        """A plant of the same arm with other effect values; reuses the derived beams."""
        other = object.__new__(Plant)
        other.__dict__.update(self.__dict__)
        other.physics = physics
        other.model = self._apply(physics)
        return other

    def with_effects(self, effects) -> "Plant":
        return self.with_physics(Physics.from_effects(effects, self.n))

    @property
    def nominal_model(self) -> StaticModel:
        """The arm file's statics without effects (what a controller may assume)."""
        return self._base

    def solve(self, q_encoder, payload=None) -> State:
        payload = self.arm.payload if payload is None else payload
        eq = equilibrium(self.model, q_encoder, payload)
        true = np.einsum("nkj,...nj->...nk", self.sensitivity, eq.loads)
        read = true * (1.0 + self.physics.gauge_gain)
        read = np.where(self.has_gauges[:, None], read, np.nan)
        return State(eq.q_true, eq.D, eq.dth, read, np.where(self.has_gauges[:, None], true, np.nan),
                     eq.loads, eq.tau, eq.points, eq.pose, eq.iterations, eq.converged,
                     np.asarray(payload, dtype=float))


def _plus(physics, effects):
    for e in effects:
        physics = physics.add(e)
    return physics
