"""The dictionary of candidate terms for physics outside the vocabulary (spec: *open world*), as data.

A `Basis` is one function of the recorded variables acting on one quantity at one place
(joint_angle at a joint, link_length of a link, the reading of a gauge); bases that only make
sense together (the sine and cosine of a harmonic) form one group, added or left out as one.
Every basis carries its `Family`, its variable and (for a harmonic) its harmonic number; the
family brings everything else: which bases it has at a place (`bases`), whether its variable
has an arbitrary zero (`centred`: the recording order, extra columns, the history step enter
centred on the recording's mean, so the constant part stays with the named effects) and how
that constant is folded back into the term's expression when both are found (`fold`), how a
group's coefficients become one expression (`join`: a harmonic pair as one phase-shifted sine,
else a signed sum) and the physics its terms may be (`rules`, flexarm.diagnose.interpretations).
Adding a kind of basis is one `Family` passed to `register`.

`FAMILIES`, in the dictionary's order (the screening breaks ties by it), per place:

    family          quantity        bases (j: the place's joint)
    harmonic        joint_angle     sin, cos of k*q_i, k = 1..3, every joint i
    angle           joint_angle     q_i itself, every joint i (own: encoder scale; other: coupling)
    orientation     joint_angle     sin, cos of k*phi_i, k = 1..2, links i >= 2 (phi_1 is q_1; the
                                    link's cos/sin against gravity: a cable, a counterweight)
    history         joint_angle     the step dir_j (centred; docs/adr/0016)
    history_torque  joint_angle     dir_j * tau_j (a friction hysteresis growing with the load)
    torque_power    joint_angle     tau_j**3, tau_j*|tau_j| (the linear power is the named
                                    joint_compliance, the sign the named backlash)
    torque_other    joint_angle     tau_i, i != j
    constant        gauge           1
    payload         joint, link     payload (when recorded and not constant)
    drift           every quantity  sample (centred, folds)
    column          every quantity  every extra numeric column (centred, folds)

Every basis is scaled to max |f| = 1 on the recording, so a coefficient is the term's largest
size in the quantity's unit (deg, length, microstrain), and the fit's scaled units are a
visible size (0.1 deg, 0.1 % of the arm, 1 microstrain). The functions are plain numpy: the
plant evaluates them inside its equilibrium (torques change while it iterates).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from flexarm.diagnose import interpretations as IN
from flexarm.diagnose.effects import Candidate
from flexarm.pose_variables import pose_variables
from flexarm.vocabulary import QUANTITIES, EffectKind, Place

HARMONICS = (1, 2, 3)
PHI_HARMONICS = (1, 2)
PLACE_KEYS = {name: q.where for name, q in QUANTITIES.items()}


@dataclass(frozen=True)
class At:
    """Where the dictionary writes bases: `quantity` at the 0-based place `index` of an arm of
    `n` joints, on a recording whose varying variables beyond the joints' are `names` (sample,
    payload when recorded, the extra columns)."""
    n: int
    quantity: str
    index: tuple
    names: tuple

    @property
    def joint(self) -> int:
        """The place's 1-based joint (joint_angle)."""
        return self.index[0] + 1


@dataclass(frozen=True)
class Form:
    """One basis as its family writes it at a place, before it meets a recording."""
    group: str                    # bases of one group enter and leave together
    form: str                     # the function in the term grammar, before scaling
    variables: tuple[str, ...]
    fn: Callable = field(repr=False)   # values dict -> (N,) raw function
    harmonic: int | None = None   # k of sin(k*...), cos(k*...)

    @property
    def variable(self) -> str:
        """What the basis follows: its first variable ("" for a constant)."""
        return self.variables[0] if self.variables else ""


def signed_sum(terms) -> str:
    """`a + b - c`, never `a + -c`."""
    out = terms[0]
    for t in terms[1:]:
        out += f" - {t[1:]}" if t.startswith("-") else f" + {t}"
    return out


def summed(parts) -> str:
    """A group's (basis, scaled coefficient) pairs as the sum of its scaled bases."""
    return signed_sum([b.expression(c) for b, c in parts])


def with_constant(b, coef: float, constant: float) -> str | None:
    """A lone centred basis and the constant correction at its place (the named joint_offset or
    link_length, a gauge's constant term) as one term, a*(form - c), c the variable's value where
    they cancel (a reference temperature); None for a zero slope."""
    a = coef * b.norm
    if a == 0:
        return None
    c = b.center - constant / a
    return f"{a:.6g}*({b.form} {'-' if c >= 0 else '+'} {abs(c):.6g})"


def phase_shifted(parts) -> str:
    """A harmonic's sine and cosine as one phase-shifted sine (any other group: the sum)."""
    if len(parts) != 2:
        return summed(parts)
    (bs, cs), (bc, cc) = sorted(parts, key=lambda t: t[0].form)[::-1]     # sin, then cos
    a, b = cs * bs.norm, cc * bc.norm
    phase = math.atan2(b, a)
    return (f"{math.hypot(a, b):.6g}*sin({bs.harmonic}*pi/180*{bs.variable} "
            f"{'-' if phase < 0 else '+'} {abs(phase):.4f})")


@dataclass(frozen=True)
class Family:
    """A kind of basis: its bases at a place, how they enter, fold, join and read."""
    name: str
    bases: Callable[[At], list[Form]] = field(repr=False)
    rules: tuple = ()             # flexarm.diagnose.interpretations.Rule, first match wins
    centred: bool = False         # an arbitrary zero: enters centred on the recording's mean
    fold: Callable | None = None  # (basis, coefficient, the constant at its place) -> expression
                                  # with the constant in, or None (None: the family never folds)
    join: Callable = field(default=summed, repr=False)     # [(basis, coefficient)] -> expression

    def interpret(self, quantity: str, variable: str, place: dict, k: int | None = None) -> tuple[str, str]:
        return IN.interpret(self.rules, quantity, variable, place, k)


def _deg(v):
    return v * (np.pi / 180.0)


def _sin_cos(var: str, k: int) -> list[Form]:
    g = f"h{k}{var}"
    return [Form(g, f"sin({k}*pi/180*{var})", (var,), (lambda v: np.sin(k * _deg(v[var]))), k),
            Form(g, f"cos({k}*pi/180*{var})", (var,), (lambda v: np.cos(k * _deg(v[var]))), k)]


def _of(quantity: str, make):
    """A family's bases only on one quantity."""
    return lambda at: make(at) if at.quantity == quantity else []


def _one(variable: str, fn, group: str | None = None, form: str | None = None) -> Form:
    return Form(group or variable, form or variable, tuple(variable.split("*")), fn)


def _harmonic(at: At) -> list[Form]:
    return [b for i in range(1, at.n + 1) for k in HARMONICS for b in _sin_cos(f"q{i}", k)]


def _angle(at: At) -> list[Form]:
    return [_one(f"q{i}", (lambda v, i=i: v[f"q{i}"])) for i in range(1, at.n + 1)]


def _orientation(at: At) -> list[Form]:
    return [b for i in range(2, at.n + 1) for k in PHI_HARMONICS for b in _sin_cos(f"phi{i}", k)]


def _history(at: At) -> list[Form]:
    d = f"dir{at.joint}"
    return [_one(d, (lambda v: v[d]))]


def _history_torque(at: At) -> list[Form]:
    d, t = f"dir{at.joint}", f"tau{at.joint}"
    return [_one(f"{d}*{t}", (lambda v: v[d] * v[t]))]


def _torque_power(at: At) -> list[Form]:
    t = f"tau{at.joint}"
    return [Form(f"{t}^3", f"{t}**3", (t,), (lambda v: v[t] ** 3)),
            Form(f"{t}|{t}|", f"{t}*abs({t})", (t,), (lambda v: v[t] * np.abs(v[t])))]


def _torque_other(at: At) -> list[Form]:
    return [_one(f"tau{i}", (lambda v, i=i: v[f"tau{i}"])) for i in range(1, at.n + 1) if i != at.joint]


def _ones(v):
    return np.ones_like(v["sample"], dtype=float)


def _constant(at: At) -> list[Form]:
    return [Form("1", "1", (), _ones)] if at.quantity == "gauge" else []


def _payload(at: At) -> list[Form]:
    return [_one("payload", (lambda v: v["payload"]))] if "payload" in at.names and at.quantity != "gauge" else []


def _drift(at: At) -> list[Form]:
    return [_one("sample", (lambda v: v["sample"]))]


def _columns(at: At) -> list[Form]:
    return [Form(c, c, (c,), (lambda v, c=c: v[c])) for c in at.names if c not in ("payload", "sample")]


FAMILIES: dict[str, Family] = {}


def register(family: Family) -> Family:
    """Add a family to the dictionary, after those already in it (ties in the screening go to
    the earlier). A family replaced by name keeps its place."""
    FAMILIES[family.name] = family
    return family


for _f in (
        Family("harmonic", _of("joint_angle", _harmonic), (IN.TRANSMISSION_ERROR, IN.JOINT_COUPLING), join=phase_shifted),
        Family("angle", _of("joint_angle", _angle), (IN.JOINT_COUPLING, IN.ENCODER_SCALE)),
        Family("orientation", _of("joint_angle", _orientation),
               (IN.CABLE_ALONG_ARM, IN.COUNTERWEIGHT, IN.ORIENTATION_LOAD), join=phase_shifted),
        # the side joint j came from: a step (centred: its mean is an offset) and the step times
        # the torque (the band of a friction hysteresis grows with the load)
        Family("history", _of("joint_angle", _history), (IN.ENCODER_PLAY,), centred=True),
        Family("history_torque", _of("joint_angle", _history_torque), (IN.FRICTION_HYSTERESIS,)),
        Family("torque_power", _of("joint_angle", _torque_power), (IN.NONLINEAR_STIFFNESS,)),
        Family("torque_other", _of("joint_angle", _torque_other), (IN.TORQUE_COUPLING,)),
        Family("constant", _constant, (IN.GAUGE_ZERO_OFFSET,)),
        Family("payload", _payload, (IN.PAYLOAD_ERROR,)),
        Family("drift", _drift, (IN.DRIFT,), centred=True, fold=with_constant),
        Family("column", _columns, (IN.THERMAL_EXPANSION, IN.GAUGE_THERMAL_DRIFT), centred=True, fold=with_constant)):
    register(_f)
CONSTANT = FAMILIES["constant"]


@dataclass(eq=False)
class Basis:
    quantity: str
    index: tuple                  # 0-based place: (joint,), (link,), (link, gauge)
    family: Family
    form: str                     # the function in the term grammar, before scaling
    variables: tuple[str, ...]
    group: str
    fn: object = field(repr=False, default=None)     # values dict -> (N,) raw function
    norm: float = 1.0             # 1 / max |f| on the recording
    center: float = 0.0           # subtracted before scaling (variables with an arbitrary zero)
    scale: float = 1.0            # typical size, quantity unit
    variable: str = ""            # what it follows (its first variable; "" for a constant)
    harmonic: int | None = None   # k of a harmonic's sin(k*...), cos(k*...)

    @property
    def key(self):
        return ("dict", self.quantity, self.index, self.form)

    def __eq__(self, other):
        return isinstance(other, Basis) and self.key == other.key

    def __hash__(self):
        return hash(self.key)

    def __call__(self, values: dict) -> np.ndarray:
        return (self.fn(values) - self.center) * self.norm

    @property
    def place(self) -> dict:
        return {k: i + 1 for k, i in zip(PLACE_KEYS[self.quantity], self.index)}

    @property
    def label(self) -> str:
        return f"term {self.form} on {self.quantity} ({Place(**self.place).words()})"

    @property
    def kind(self) -> EffectKind:
        k = self.__dict__.get("_kind")
        if k is None:
            k = EffectKind("term", PLACE_KEYS[self.quantity], QUANTITIES[self.quantity].unit, self.form,
                           depends_on=lambda p, n: list(self.variables), shape="grows",
                           scale=lambda ctx, p: self.scale)
            self.__dict__["_kind"] = k
        return k

    @classmethod
    def unit(cls, quantity: str, index: tuple, scale: float) -> "Basis":
        """The constant 1 at a place: the correction every basis there scales pose by pose."""
        return cls(quantity, index, CONSTANT, "1", (), "1", _ones, 1.0, 0.0, scale)

    def candidate(self) -> Candidate:
        return Candidate("term", term=self, **self.place)

    def term_for(self, coef_scaled: float) -> dict:
        """An arm-file `effects:` entry of this basis with a coefficient in the fitter's scaled units."""
        return {"effect": "unnamed_term", **self.place, "quantity": self.quantity,
                "expression": self.expression(coef_scaled * self.scale)}

    def expression(self, coef: float) -> str:
        """coef * the scaled basis, in the term grammar (numbers to 6 significant digits)."""
        a = coef * self.norm
        c = self.center
        inner = self.form if not c else f"({self.form} {'-' if c > 0 else '+'} {abs(c):.6g})"
        return f"{a:.6g}*{inner}"


def forms(n: int, quantity: str, idx: tuple, names) -> list[tuple[Family, Form]]:
    """Every basis of every family at one place, in the dictionary's order."""
    at = At(n, quantity, tuple(idx), tuple(names))
    return [(fam, b) for fam in FAMILIES.values() for b in fam.bases(at)]


def basis_values(model, tau: np.ndarray) -> dict:
    """Per pose, every variable a basis may use (flexarm.pose_variables): q, tau, phi, dir,
    payload, sample and the extra columns, at the torques `tau` ((N, n))."""
    rec = model.rec
    return pose_variables(np.degrees(rec.q), tau=tau, history=rec.history, payload=model.payload,
                          sample=rec.sample, columns=rec.extra)


def build(model, tau: np.ndarray) -> list[tuple[str, list[Basis]]]:
    """Every group of the dictionary on this recording: [(group label, [Basis, ...])]."""
    rec, n = model.rec, model.n
    values = basis_values(model, tau)
    names = ["sample"]
    if model.payload_known and np.ptp(model.payload) > 0:
        names.append("payload")
    for c, v in rec.extra.items():
        if c.isidentifier() and np.ptp(v) > 0:
            names.append(c)
    span = float(np.sum(model.arm.lengths))
    places = [("joint_angle", (j,)) for j in range(n)] + [("link_length", (i,)) for i in range(n)]
    if rec.has_strain:
        places += [("gauge", (i, g)) for i in range(n) if model.gauged[i] for g in range(2)]
    out = []
    for quantity, idx in places:
        groups: dict[str, list[Basis]] = {}
        for family, form in forms(n, quantity, idx, names):
            f = np.asarray(form.fn(values), dtype=float)
            center = float(np.mean(f)) if family.centred else 0.0
            m = float(np.max(np.abs(f - center))) if f.size else 0.0
            if not np.isfinite(m) or m == 0.0 or (family is not CONSTANT and np.ptp(f) <= 1e-9 * m):
                continue
            b = Basis(quantity, idx, family, form.form, form.variables, form.group, form.fn, 1.0 / m, center,
                      QUANTITIES[quantity].scale(span), form.variable, form.harmonic)
            groups.setdefault(form.group, []).append(b)
        where = Place(**{k: i + 1 for k, i in zip(PLACE_KEYS[quantity], idx)}).words()
        for g, bases in groups.items():
            out.append((f"{quantity} ({where}): {g}", bases))
    return out


def linear_columns(fitter, bases: list[Basis], tau: np.ndarray) -> None:
    """Put each basis' residual column (d residual / d scaled coefficient) into the fitter's cache.

    Poses are independent, so a term acting on one quantity at one place moves each pose's
    residual like that place's constant correction does, times the basis' value at the pose:
    one plant solve per place (a joint offset, a length, a constant gauge reading) instead of
    one per basis. Torque-dependent bases are linearised at the current torques; the fits
    evaluate the full model."""
    values = basis_values(fitter.model, tau)
    unit_cols = {}
    for b in bases:
        c = b.candidate()
        if fitter.has_column(c):
            continue
        key = (b.quantity, b.index)
        if key not in unit_cols:
            uc = Basis.unit(b.quantity, b.index, b.scale).candidate()
            fitter.scales[uc] = b.scale
            unit_cols[key] = fitter.raw_column(uc)
        f = b(values)
        fitter.set_column(c, {blk: col * f[:, None] for blk, col in unit_cols[key].items()}, b.scale)
