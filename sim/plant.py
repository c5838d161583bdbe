"""The quasi-static plant: what a real arm would do, for the controller and the diagnosis.

Contract
--------
    plant = Plant(arm)                          # arm: flexarm.derive.armfile.Arm
    plant = Plant(arm, effects=[Effect(...)])   # extra physics (default: arm.effects)
    plant = Plant(arm, physics=Physics(...))    # or the same as numbers, in radians
    plant = Plant(arm, statics="second-order")  # statics: default the arm file's (linear)
    plant.with_statics("linear")                # the same plant under the other statics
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

Statics: `linear` (the thesis', Tables X/XI) bends each link as a linear beam under its tip loads
and its weight; `second-order` makes each link an inextensible elastica (flexarm.runtime.statics):
the axial force acts on the link's own deflection and the bent chord is shorter than L, and the
gauges read that moment. The Castigliano Z constants of the controller stay linear.

Links without EI (identified Z only, e.g. arms/feng2.yaml) cannot be simulated: `Plant` raises
`PlantError` naming the link.

Speed: building a Plant derives the beams (SymPy, cached per link); `plant.with_physics(...)`
reuses them, so a fit can make thousands of plants cheaply. `solve` on a batch of poses costs
about the same as on one.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from flexarm.errors import InputError
from flexarm.conventions import MICRO, PLANT_STATICS, history_directions
from flexarm.pose_variables import pose_variables, torques
from flexarm.derive.armfile import Term
from flexarm.vocabulary import PLACES, REGISTRY, history_joint
from flexarm.runtime.statics import LinkGrid, StaticModel
from flexarm.sim import lockstep


class PlantError(InputError):
    """The arm file lacks what the plant needs (EI of a link)."""


def _shape(kind, n: int) -> tuple:
    return {(): (), ("joint",): (n,), ("link",): (n,), ("link", "gauge"): (n, 2)}[kind.where]


class Physics:
    """Effect values as numbers (radians for angles), one array per effect of the vocabulary
    (flexarm.vocabulary.REGISTRY) shaped by where it acts; zeros are the nominal model.
    `physics.joint_offset` reads one; `add` and `add_value` return a new Physics."""

    __slots__ = ("values", "n", "terms")

    def __init__(self, values: dict, n: int, terms: tuple = ()):
        # terms: (key, quantity, index, function, coefficient); the correction is
        # coefficient * function(variables) in the quantity's unit (deg, length, microstrain).
        self.values, self.n, self.terms = values, n, tuple(terms)

    def __getattr__(self, name):
        try:
            return object.__getattribute__(self, "values")[name]
        except KeyError:
            raise AttributeError(name) from None

    @classmethod
    def nominal(cls, n: int) -> "Physics":
        vals = {}
        for name, kind in REGISTRY.items():
            shape = _shape(kind, n)
            vals[name] = np.zeros(shape) if shape else 0.0
        return cls(vals, n)

    @classmethod
    def from_effects(cls, effects, n: int) -> "Physics":
        """Named effects (`armfile.Effect`) and terms (`armfile.Term`) as one Physics."""
        p = cls.nominal(n)
        for e in effects:
            p = p.add(e)
        return p

    def add_term(self, key, quantity: str, index: tuple, function, coefficient: float) -> "Physics":
        """This physics plus coefficient * function(variables) on `quantity` at `index`
        (0-based joint, link, or (link, gauge)); the same key adds to its coefficient."""
        terms = list(self.terms)
        for k, t in enumerate(terms):
            if t[0] == key:
                terms[k] = (*t[:4], t[4] + float(coefficient))
                break
        else:
            terms.append((key, quantity, tuple(index), function, float(coefficient)))
        return Physics(self.values, self.n, tuple(terms))

    def add_value(self, name: str, place: dict, value: float) -> "Physics":
        """This physics plus `value` (the spec's unit) of effect `name` at `place`."""
        kind = REGISTRY.get(name)
        if kind is None:
            raise ValueError(f"the plant has no physics for effect {name!r}")
        v = math.radians(value) if kind.angle else float(value)
        vals = dict(self.values)
        if not kind.where:
            vals[name] = self.values.get(name, 0.0) + v
        else:
            arr = np.array(self.values[name], dtype=float, copy=True)
            if kind.where == ("link", "gauge"):
                arr[_index(place.get("link"), arr.shape[0], name, "link"),
                    _index(place.get("gauge"), 2, name, "gauge")] += v
            else:
                w = kind.where[0]
                arr[_index(place.get(w), arr.shape[0], name, w)] += v
            vals[name] = arr
        return Physics(vals, self.n, self.terms)

    def add(self, effect) -> "Physics":
        """This physics plus one `armfile.Effect` or `armfile.Term` (values add up when an effect repeats)."""
        if isinstance(effect, Term):
            return self.add_term(("arm", effect.where, effect.expression), effect.quantity,
                                 _term_index(effect, self.n), effect, 1.0)
        place = {k: getattr(effect, k) for k in PLACES}
        return self.add_value(effect.effect, place, float(effect.value))


def _term_index(t, n) -> tuple:
    if t.quantity == "joint_angle":
        return (_index(t.joint, n, t.effect, "joint"),)
    if t.quantity == "link_length":
        return (_index(t.link, n, t.effect, "link"),)
    return (_index(t.link, n, t.effect, "link"), _index(t.gauge, 2, t.effect, "gauge"))


def check_term_columns(terms, available, source: str, arm_path: str = "") -> None:
    """A term that needs a column the recording (or the simulation) lacks is an input error."""
    for t in terms:
        missing = [c for c in t.columns if c not in available]
        if missing:
            raise PlantError(f"{arm_path}:{t.line}: {t.where}.expression: needs column "
                             f"{missing[0]!r}, which {source} does not have"
                             + (f" (its extra columns: {', '.join(sorted(available))})" if available else ""))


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
    lengths: np.ndarray = field(default=None)       # (..., n) kinematic lengths, terms included
    gauge_offset: np.ndarray = field(default=None)  # (..., n, 2) strain the gauge terms add to the readings

    @property
    def joints(self):
        """Joint positions (base first), the vocabulary's name for `points[..., :-1, :]`."""
        return self.points[..., :-1, :]


@functools.lru_cache(maxsize=256)
def _beam(link):
    from flexarm.derive.beam import link_beam     # SymPy: only when a plant is built
    return link_beam(link)


@functools.lru_cache(maxsize=256)
def _grid(link):
    from flexarm.derive.beamgrid import collocation
    c = collocation(link)
    return LinkGrid(c.length, c.Q, c.EI, c.G, c.gauge_rows, c.gauge_factor)


class Plant:
    def __init__(self, arm, effects=None, physics: Physics | None = None, statics: str | None = None):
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
            physics = Physics.from_effects((*arm.effects, *arm.terms) if effects is None else effects, n)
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
        self.statics = "linear"
        self._base = self._statics_of(statics or getattr(arm, "statics", "linear"))
        self.sensitivity = np.array([b.sensitivity if b.sensitivity is not None else np.zeros((2, 3))
                                     for b in beams], dtype=float)
        self.has_gauges = np.array([b.sensitivity is not None for b in beams])
        self.model = self._apply(physics)
        self._second_order_solves = {}        # shared by the with_ copies (_second_order_share)

    def _apply(self, p: Physics) -> StaticModel:
        fields = {f.name: getattr(self._base, f.name) for f in dataclasses.fields(self._base)}
        for name in REGISTRY:
            if name in STATICS:
                fields = STATICS[name](fields, getattr(p, name))
        return self._base.with_(**fields)

    def _statics_of(self, statics: str) -> StaticModel:
        if statics not in PLANT_STATICS:
            raise ValueError(f"statics must be one of {', '.join(PLANT_STATICS)}, got {statics!r}")
        self.statics = statics
        grids = tuple(_grid(k) for k in self.arm.links) if statics == "second-order" else None
        return self._base.with_(grids=grids)

    def with_statics(self, statics: str) -> "Plant":
        """A plant of the same arm and physics under `linear` or `second-order` statics."""
        other = object.__new__(Plant)
        other.__dict__.update(self.__dict__)
        other._base = other._statics_of(statics)
        other.model = other._apply(self.physics)
        return other

    def with_physics(self, physics: Physics) -> "Plant":
        """A plant of the same arm with other effect values; reuses the derived beams."""
        other = object.__new__(Plant)
        other.__dict__.update(self.__dict__)
        other.physics = physics
        other.model = self._apply(physics)
        return other

    def with_effects(self, effects) -> "Plant":
        return self.with_physics(Physics.from_effects(effects, self.n))

    def solve(self, q_encoder, payload=None, variables: dict | None = None) -> State:
        """`variables`: per-pose arrays of what terms may use besides q, tau, phi and payload
        (`sample`, `dir1..dirn`, recording columns); `sample` defaults to 1, 2, ... along the
        first axis, and `dir{j}` to the direction of joint j's last change along it (0 for the
        first pose, and for a single pose: flexarm.conventions.history_directions)."""
        payload = self.arm.payload if payload is None else payload
        model, gauge_terms, values = self.model, [], None
        if self.physics.terms:
            values = _term_values(np.asarray(q_encoder, dtype=float), payload, variables,
                                  _uses_history(self.physics.terms))
            model, gauge_terms = _with_terms(model, self.physics.terms, values, self.n)
        eq = lockstep.solve(model, q_encoder, payload)      # equilibrium, or with others' (sim.lockstep)
        true = eq.strains if eq.strains is not None else np.einsum("nkj,...nj->...nk", self.sensitivity, eq.loads)
        read = true
        for name in REGISTRY:
            if name in READINGS:
                read = READINGS[name](read, getattr(self.physics, name))
        offset = np.zeros_like(read)
        if gauge_terms:
            with_tau = {**values, **torques(eq.tau)}
            for (i, g), fn, coef in gauge_terms:
                offset[..., i, g] += coef * fn(with_tau) * MICRO
            read = read + offset
        read = np.where(self.has_gauges[:, None], read, np.nan)
        st = State(eq.q_true, eq.D, eq.dth, read, np.where(self.has_gauges[:, None], true, np.nan),
                   eq.loads, eq.tau, eq.points, eq.pose, eq.iterations, eq.converged,
                   np.asarray(payload, dtype=float), eq.lengths, offset)
        for name in REGISTRY:
            if name in SOLVES:
                st = SOLVES[name](self, st, getattr(self.physics, name), q_encoder, payload, variables)
        return st


def _uses_history(terms) -> bool:
    """Whether a term (an arm-file Term or a dictionary basis: both carry `variables`) uses dir."""
    return any(history_joint(v) for t in terms for v in getattr(t[3], "variables", ()))


def _term_values(q, payload, variables, history: bool = True) -> dict:
    """The per-pose variables terms are evaluated on (flexarm.pose_variables), without the
    torques, which change while the equilibrium iterates."""
    lead, n = q.shape[:-1], q.shape[-1]
    q_deg = np.degrees(q)
    # dir: the order along the first axis, unless given (a recording's own history); only when
    # a term uses it (the fits solve often)
    dirs = None
    if history and not all(f"dir{j + 1}" in (variables or {}) for j in range(n)):
        d = history_directions(q_deg.reshape(lead[0], -1)).reshape(q.shape) if lead else np.zeros(q.shape)
        dirs = {f"dir{j + 1}": d[..., j] for j in range(n)}
    # recording order along the first axis of the poses
    order = np.arange(1.0, lead[0] + 1).reshape((lead[0],) + (1,) * (len(lead) - 1)) if lead else 1.0
    return pose_variables(q_deg, history=dirs, payload=payload, sample=order, columns=variables)


def _with_terms(model: StaticModel, terms, values: dict, n: int):
    """The statics with the joint and length terms as functions of the torques; the gauge terms."""
    joint = [(idx[0], fn, coef) for _, qty, idx, fn, coef in terms if qty == "joint_angle"]
    length = [(idx[0], fn, coef) for _, qty, idx, fn, coef in terms if qty == "link_length"]
    gauge = [(idx, fn, coef) for _, qty, idx, fn, coef in terms if qty == "gauge"]

    def of(parts, convert):
        if not parts:
            return None

        def f(tau):
            v = {**values, **torques(tau)}
            out = np.zeros(tau.shape)
            for j, fn, coef in parts:
                out[..., j] += coef * fn(v)
            return convert(out)
        return f
    return model.with_(joint_term=of(joint, np.radians), length_term=of(length, lambda x: x)), gauge


def _plus(physics, effects):
    for e in effects:
        physics = physics.add(e)
    return physics


# How each effect's value enters the statics (flexarm.runtime.statics solves the equilibrium with
# them): effect -> f(StaticModel fields, value) -> fields. An effect on what the gauges read
# instead goes into READINGS: effect -> f(readings (..., n, 2), value) -> readings.
def _adding(field_name):
    return lambda f, v: {**f, field_name: f[field_name] + v}


def _tilted(f, v):
    ct, st = math.cos(v), math.sin(v)
    g = f["gravity"]
    return {**f, "gravity": np.array([ct * g[0] - st * g[1], st * g[0] + ct * g[1]])}


STATICS = {
    "joint_offset": _adding("joint_offset"),
    "joint_compliance": _adding("joint_compliance"),
    "joint_backlash": _adding("joint_backlash"),
    "link_length": _adding("lengths"),
    "shear": _adding("shear"),
    "tip_weight": _adding("tip_weight"),
    "gravity_tilt": _tilted,
}
READINGS = {
    "gauge_gain": lambda read, v: read * (1.0 + v),
}


SECOND_ORDER_KEPT = 64


def _second_order_share(plant, st: State, share: float, q, payload, variables) -> State:
    """A linear plant plus `share` of what second-order statics change (the diagnosis' effect
    `second_order`: 1 is the plant with `statics: second-order`)."""
    if not share or plant.statics != "linear":
        return st
    vals = dict(plant.physics.values)
    vals["second_order"] = 0.0
    # A fit of the share alone asks for the same second-order solve at every step: solved once
    # per plant (the with_ copies share the memo) for the same numbers, terms, poses and columns.
    key = (tuple((k, np.asarray(v).tobytes()) for k, v in vals.items()),
           tuple((t[0], t[1], t[2], id(t[3]), t[4]) for t in plant.physics.terms),
           np.shape(q), np.asarray(q, dtype=float).tobytes(), np.shape(payload), np.asarray(payload, dtype=float).tobytes(),
           id(variables))
    hit = plant._second_order_solves.get(key)
    if hit is not None and hit[0] is variables and all(a[3] is b[3] for a, b in zip(hit[1], plant.physics.terms)):
        s2 = hit[2]
    else:
        other = plant.with_statics("second-order").with_physics(Physics(vals, plant.n, plant.physics.terms))
        s2 = other.solve(q, payload, variables)
        if len(plant._second_order_solves) >= SECOND_ORDER_KEPT:
            plant._second_order_solves.clear()      # one step, safe while searches take turns (sim.lockstep)
        # the objects keyed by id are kept with it, so that their ids are not reused
        plant._second_order_solves[key] = (variables, plant.physics.terms, s2)

    def mix(a, b):
        return a + share * (b - a)
    return State(mix(st.q_true, s2.q_true), mix(st.D, s2.D), mix(st.dth, s2.dth), mix(st.strains, s2.strains),
                 mix(st.strains_true, s2.strains_true), mix(st.loads, s2.loads), mix(st.tau, s2.tau),
                 mix(st.points, s2.points), mix(st.pose, s2.pose), max(st.iterations, s2.iterations),
                 np.asarray(st.converged) & np.asarray(s2.converged), st.payload,
                 mix(st.lengths, s2.lengths), st.gauge_offset)


# Effects that change the whole solution rather than a number of the statics: effect ->
# f(plant, state, value, q, payload, variables) -> state.
SOLVES = {
    "second_order": _second_order_share,
}

