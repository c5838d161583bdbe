"""The effect vocabulary (../shared/spec/diagnosis.md): every effect declared once.

An `EffectKind` holds everything the project knows about one named perturbation of the nominal
model: where it acts, its unit, how its value enters the plant, a size that moves the data
visibly, what the mismatch it causes depends on, whether it needs strains, the words the
evidence uses, and the size range the proof conceals it at. The arm-file reader
(flexarm.derive.armfile) checks effect names and places against it, the plant
(flexarm.sim.plant) builds its `Physics` from it, and the diagnosis (flexarm.diagnose, which
re-exports it as `flexarm.diagnose.effects.REGISTRY`) takes its candidates, scales, evidence
and proof from it. It lives here, in the lowest layer, because the arm-file reader needs it and
derive/ may not import the diagnosis.

A new effect is one entry here (`register`) plus its physics in the plant
(`flexarm.sim.plant.STATICS` or `READINGS`).

Beside the effects it declares the other words the layers share: a `Place` (joint, link, gauge),
the `QUANTITIES` a term (arm-file spec *Terms*) corrects, with their places, unit and the size
the diagnosis' dictionary scales them to, the per-joint `TERM_VARIABLES` a term's expression may
use (q, tau, phi, dir: what each means and how the generated code gets it), and the residual `BLOCKS` of the diagnosis (position,
orientation, strain: the channel a finding is reported in, the report's name and unit).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Callable

PLACES = ("joint", "link", "gauge")


@dataclass(frozen=True)
class Place:
    """Where an effect or a term acts: 1-based joint, link and gauge numbers (None: not used)."""
    joint: int | None = None
    link: int | None = None
    gauge: int | None = None

    @classmethod
    def of(cls, mapping) -> "Place":
        """The place of a dict with place keys (a finding, an arm-file entry); other keys are ignored."""
        return cls(**{k: mapping[k] for k in PLACES if mapping.get(k)})

    def as_dict(self) -> dict:
        return {k: v for k in PLACES if (v := getattr(self, k))}

    def items(self) -> tuple:
        return tuple(self.as_dict().items())

    def words(self, sep: str = ", ") -> str:
        """'joint 2', 'link 1, gauge 2' (empty for an effect of the whole arm)."""
        return sep.join(f"{k} {v}" for k, v in self.as_dict().items())

    def label(self, effect: str) -> str:
        """An effect at this place as the reports name it: 'joint_offset at joint 2'."""
        where = self.words()
        return effect + (" at " + where if where else "")


@dataclass(frozen=True)
class Quantity:
    """A quantity a term corrects (arm-file spec *Terms*)."""
    name: str
    where: tuple[str, ...]            # the places it needs
    unit: str                         # template in {L} (length)
    scale: Callable[[float], float]   # the dictionary's scaled unit, from the arm's span

    def unit_in(self, units: dict) -> str:
        return self.unit.format(L=units.get("length", "length"))


QUANTITIES: dict[str, Quantity] = {q.name: q for q in (
    Quantity("joint_angle", ("joint",), "deg", lambda span: 0.1),
    Quantity("link_length", ("link",), "{L}", lambda span: 1e-3 * span),
    Quantity("gauge", ("link", "gauge"), "microstrain", lambda span: 1.0),
)}


@dataclass(frozen=True)
class TermVariable:
    """A per-joint (per-link) variable of the term grammar: `{prefix}{j}`, j = 1..n."""
    prefix: str
    unit: str
    meaning: str
    run_time: str                     # how the generated code and the controller get its value
    shown: str = "{prefix}{j}"        # how reports print it (conventions.md writes the torque tau_j)

    def name(self, j: int) -> str:
        """The variable of joint (link) j, 1-based, as the grammar and every table of values spell it."""
        return f"{self.prefix}{j}"


# The order is the grammar's (arm-file spec *Terms*, docs/adr/0016); flexarm.conventions computes
# phi and dir from the encoder angles and their history.
TERM_VARIABLES: dict[str, TermVariable] = {v.prefix: v for v in (
    TermVariable("q", "deg", "joint j's encoder angle", "the encoder angle (an argument)"),
    TermVariable("tau", "{F}*{L}", "joint j's torque (conventions.md, clockwise positive)",
                 "computed from the weight model at the pose", shown="{prefix}_{j}"),
    TermVariable("phi", "deg", "absolute orientation of link j, q1 + ... + qj of the encoder "
                 "angles (without the deflections)", "computed from the encoder angles"),
    TermVariable("dir", "-", "the sign of joint j's last move (+1 counter-clockwise, -1 clockwise, "
                 "0 unknown): the side it approached its pose from",
                 "a run-time input (`dir{j}`), which the controller sets from its own commands"),
)}
JOINT_VARIABLE_RE = re.compile(r"^(" + "|".join(TERM_VARIABLES) + r")(\d+)$")
HISTORY_VARIABLE_RE = re.compile(r"^dir([1-9][0-9]*)$")


def shown(name: str) -> str:
    """A variable as the reports print it (spec diagnosis.md: "grows with tau_2"): a per-joint one
    by its `TermVariable.shown`, any other by its name."""
    m = JOINT_VARIABLE_RE.match(name)
    if not m:
        return name
    return TERM_VARIABLES[m.group(1)].shown.format(prefix=m.group(1), j=m.group(2))


def history_joint(name: str) -> int | None:
    """j of a history variable or input `dir{j}`, else None."""
    m = HISTORY_VARIABLE_RE.match(name)
    return int(m.group(1)) if m else None


def _identity(v):
    return v


def _degrees(v):
    return math.degrees(v)


def _micro(v):
    return v * 1e6


@dataclass(frozen=True)
class Block:
    """A block of the diagnosis' residuals: entries that share one unknown noise level."""
    name: str                         # xy | phi | strain
    channel: str                      # the channel a finding's evidence is reported in
    report: str                       # its name in the report's RMS and noise (pose, phi, strain)
    coordinates: tuple[str, ...]      # what its columns are called
    unit: str                         # in the report (template in {L}), after `display`
    display: Callable[[float], float] # model units (length, rad, strain) -> the report's


BLOCKS: dict[str, Block] = {b.name: b for b in (
    Block("xy", "pose", "pose", ("x", "y"), "{L}", _identity),
    Block("phi", "pose", "phi", ("phi",), "deg", _degrees),
    Block("strain", "strain", "strain", ("eps",), "microstrain", _micro),
)}


@dataclass(frozen=True)
class ScaleContext:
    """What a typical size needs from one recording: torques (N, n), shear integrals (N, n),
    the arm's span and the total weight it carries."""
    tau: object
    shear_integral: object
    span: float
    total_weight: float


@dataclass(frozen=True)
class EffectKind:
    name: str
    where: tuple[str, ...]            # places it needs: () | ("joint",) | ("link",) | ("link", "gauge")
    unit: str                         # template in {L} (length) and {F} (force)
    meaning: str
    angle: bool = False               # value in deg in files and reports, radians in the plant
    positive: bool = False            # a negative value is unphysical (a play, a spring, a weight)
    max_abs: float | None = None      # |value| beyond this (file units) is no such effect (an angle of turns)
    above: float | None = None        # the value must exceed this (a gain of -1 reads nothing)
    needs_strain: bool = False        # invisible without recorded strains
    # The variables the mismatch follows, by place and number of links (spec: `depends_on`).
    depends_on: Callable[[dict, int], list[str]] = lambda place, n: []
    # The per-pose variable the evidence plots the apparent value against.
    explaining: Callable[[dict], str] = lambda place: "link 1 angle"
    shape: str = "level"              # level (same at every pose) | grows (with its variable) | steps (with its sign)
    seen_as: str = ""                 # the effect whose apparent value shows it ("" = itself)
    words: str = ""                   # what its apparent value is called, template in the place
    scale: Callable[[ScaleContext, dict], float] = lambda ctx, place: 0.0
    proof_size: tuple | None = None   # (low, high, signed, per): visible size range concealed by the proof
    # per: None (the value itself), "tau" (degrees of yield at the largest torque), "shear"
    # (length of deflection at the largest shear integral)

    def unit_in(self, units: dict) -> str:
        return self.unit.format(L=units.get("length", "length"), F=units.get("force", "force"))

    @property
    def base(self) -> str:
        return self.seen_as or self.name


def _joint_torque_scale(ctx, place):
    m = float(abs(ctx.tau[:, place["joint"] - 1]).max()) if ctx.tau.size else 0.0
    return 0.1 / m if m > 0 else 0.0


def _shear_scale(ctx, place):
    m = float(abs(ctx.shear_integral[:, place["link"] - 1]).max())
    return 1e-3 * ctx.span / m if m > 0 else 0.0


def _outboard_angles(place, n):
    """A load on link i turns with the absolute angle of link i: q1..qi, and beyond for what it carries."""
    return [f"q{j}" for j in range(1, n + 1)]


REGISTRY: dict[str, EffectKind] = {}


def register(kind: EffectKind) -> EffectKind:
    if kind.name in REGISTRY:
        raise ValueError(f"effect {kind.name!r} is already registered")
    if not set(kind.where) <= set(PLACES):
        raise ValueError(f"effect {kind.name!r}: places must be among {PLACES}")
    REGISTRY[kind.name] = kind
    return kind


def kind(name: str) -> EffectKind:
    return REGISTRY[name]


# The order is the spec's table; candidates, the proof's plan and reports follow it.
register(EffectKind(
    "joint_offset", ("joint",), "deg", "true joint angle = encoder + value (zero/calibration error)",
    angle=True, max_abs=180.0, explaining=lambda p: f"q{p['joint']}", words="apparent joint {joint} angle error",
    scale=lambda ctx, p: 0.1, proof_size=(0.05, 0.5, True, None)))
register(EffectKind(
    "joint_compliance", ("joint",), "deg/({F}*{L})", "joint yields clockwise by value * tau_j",
    angle=True, positive=True, depends_on=lambda p, n: [f"tau{p['joint']}"],
    explaining=lambda p: shown(f"tau{p['joint']}"), shape="grows", seen_as="joint_offset",
    scale=_joint_torque_scale, proof_size=(0.05, 0.5, False, "tau")))
register(EffectKind(
    "joint_backlash", ("joint",), "deg", "joint sits value/2 clockwise of the encoder when tau_j > 0, "
    "counter-clockwise when tau_j < 0", angle=True, positive=True, max_abs=180.0,
    depends_on=lambda p, n: [f"tau{p['joint']}"], explaining=lambda p: shown(f"tau{p['joint']}"),
    shape="steps", seen_as="joint_offset", scale=lambda ctx, p: 0.1, proof_size=(0.06, 0.5, False, None)))
register(EffectKind(
    "link_length", ("link",), "{L}", "true length = arm file's + value",
    explaining=lambda p: f"link {p['link']} angle", words="apparent link {link} length error",
    scale=lambda ctx, p: 1e-3 * ctx.span, proof_size=(0.02, 0.2, True, None)))
register(EffectKind(
    "gauge_gain", ("link", "gauge"), "fraction", "gauge reads (1 + value) times the true strain",
    needs_strain=True, above=-1.0, depends_on=lambda p, n: [f"eps{p['link']}_{p['gauge']}"],
    explaining=lambda p: f"eps{p['link']}_{p['gauge']}", shape="grows",
    words="apparent gain of gauge {gauge} on link {link}", scale=lambda ctx, p: 0.01,
    proof_size=(0.02, 0.10, True, None)))
register(EffectKind(
    "shear", ("link",), "1/{F}", "shear flexibility 1/(kappa*G*A): extra transverse tip deflection "
    "value * integral_0^L V(l) dl, not seen by the bending gauges", positive=True,
    depends_on=lambda p, n: _outboard_angles(p, n) + ["payload"],
    explaining=lambda p: f"shear integral {p['link']}", shape="grows",
    words="apparent shear flexibility of link {link}", scale=_shear_scale,
    proof_size=(0.02, 0.2, False, "shear")))
register(EffectKind(
    "tip_weight", ("link",), "{F}", "a lumped weight at the link's tip that the arm file lacks",
    positive=True, depends_on=_outboard_angles, explaining=lambda p: "payload",
    words="apparent extra weight at the tip of link {link}",
    scale=lambda ctx, p: 0.02 * ctx.total_weight if ctx.total_weight > 0 else 0.02,
    proof_size=(0.5, 5.0, False, None)))
register(EffectKind(
    "gravity_tilt", (), "deg", "true gravity is the arm file's rotated counter-clockwise by value",
    angle=True, max_abs=180.0, depends_on=_outboard_angles, explaining=lambda p: "link 1 angle",
    words="apparent gravity tilt", scale=lambda ctx, p: 0.1, proof_size=(0.5, 3.0, True, None)))
register(EffectKind(
    "second_order", (), "fraction", "the links bend as elastica (the axial load on their own bending, "
    "the chord shortened by the bend), which a linear model leaves out: the share of that "
    "second-order effect (1 = all of it, as `statics: second-order` computes it)",
    positive=True, depends_on=lambda p, n: [f"q{j}" for j in range(1, n + 1)] + ["payload"],
    explaining=lambda p: "payload", words="apparent share of second-order statics",
    scale=lambda ctx, p: 0.1))

