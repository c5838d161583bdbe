"""The dictionary of candidate terms for physics outside the vocabulary (spec: *open world*).

A `Basis` is one function of the recorded variables acting on one quantity at one place
(joint_angle at a joint, link_length of a link, the reading of a gauge); bases that only make
sense together (the sine and cosine of a harmonic) form one group, added or left out as one.
Per place the dictionary holds: harmonics 1..3 of every joint's angle, every joint's angle
itself (an encoder scale at its own joint, a coupling elsewhere), powers of its own torque
(the linear power is the named joint_compliance, the sign the named backlash), the other
joints' torques, the payload, the recording order, and every extra numeric column; gauges also
a constant. A joint also has harmonics 1..2 of the absolute orientation phi_i of every link
beyond the first (phi_1 is q_1; the first harmonic is the link's cos/sin against gravity: a
cable or hose along the arm, a counterweight) and its own history (docs/adr/0016): the step
dir_j and its product with the own torque (play, hysteresis). Variables with an arbitrary zero (the recording order, extra columns) enter centred
on the recording's mean, so the constant part stays with the named effects, and is folded back
into the term's expression when both are found (flexarm.diagnose.open_search).

Every basis is scaled to max |f| = 1 on the recording, so a coefficient is the term's largest
size in the quantity's unit (deg, length, microstrain), and the fit's scaled units are a
visible size (0.1 deg, 0.1 % of the arm, 1 microstrain). The functions are plain numpy: the
plant evaluates them inside its equilibrium (torques change while it iterates).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flexarm.conventions import absolute_angles_deg
from flexarm.diagnose.effects import Candidate
from flexarm.vocabulary import QUANTITIES, EffectKind, Place

HARMONICS = (1, 2, 3)
PHI_HARMONICS = (1, 2)
PLACE_KEYS = {name: q.where for name, q in QUANTITIES.items()}


@dataclass(eq=False)
class Basis:
    quantity: str
    index: tuple                  # 0-based place: (joint,), (link,), (link, gauge)
    family: str                   # harmonic (of q or phi) | angle | history | history_torque | torque_power
                                  # | torque_other | payload | drift | column | constant
    form: str                     # the function in the term grammar, before scaling
    variables: tuple[str, ...]
    group: str
    fn: object = field(repr=False, default=None)     # values dict -> (N,) raw function
    norm: float = 1.0             # 1 / max |f| on the recording
    center: float = 0.0           # subtracted before scaling (variables with an arbitrary zero)
    scale: float = 1.0            # typical size, quantity unit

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
        return cls(quantity, index, "constant", "1", (), "1",
                   (lambda v: np.ones_like(v["sample"], dtype=float)), 1.0, 0.0, scale)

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


def _deg(v):
    return v * (np.pi / 180.0)


def _funcs(n: int, quantity: str, idx: tuple, names: list[str]):
    """(family, group, form, variables, fn, centred) of every basis at one place."""
    out = []
    if quantity == "joint_angle":
        j = idx[0] + 1
        for i in range(1, n + 1):
            for k in HARMONICS:
                g = f"h{k}q{i}"
                out.append(("harmonic", g, f"sin({k}*pi/180*q{i})", (f"q{i}",),
                            (lambda v, i=i, k=k: np.sin(k * _deg(v[f"q{i}"]))), False))
                out.append(("harmonic", g, f"cos({k}*pi/180*q{i})", (f"q{i}",),
                            (lambda v, i=i, k=k: np.cos(k * _deg(v[f"q{i}"]))), False))
        for i in range(1, n + 1):
            out.append(("angle", f"q{i}", f"q{i}", (f"q{i}",), (lambda v, i=i: v[f"q{i}"]), False))
        for i in range(2, n + 1):
            for k in PHI_HARMONICS:
                g = f"h{k}phi{i}"
                out.append(("harmonic", g, f"sin({k}*pi/180*phi{i})", (f"phi{i}",),
                            (lambda v, i=i, k=k: np.sin(k * _deg(v[f"phi{i}"]))), False))
                out.append(("harmonic", g, f"cos({k}*pi/180*phi{i})", (f"phi{i}",),
                            (lambda v, i=i, k=k: np.cos(k * _deg(v[f"phi{i}"]))), False))
        # the side joint j came from: a step (centred: its mean is an offset) and the step times
        # the torque (the band of a friction hysteresis grows with the load)
        out.append(("history", f"dir{j}", f"dir{j}", (f"dir{j}",), (lambda v: v[f"dir{j}"]), True))
        out.append(("history_torque", f"dir{j}*tau{j}", f"dir{j}*tau{j}", (f"dir{j}", f"tau{j}"),
                    (lambda v: v[f"dir{j}"] * v[f"tau{j}"]), False))
        out.append(("torque_power", f"tau{j}^3", f"tau{j}**3", (f"tau{j}",), (lambda v: v[f"tau{j}"] ** 3), False))
        out.append(("torque_power", f"tau{j}|tau{j}|", f"tau{j}*abs(tau{j})", (f"tau{j}",),
                    (lambda v: v[f"tau{j}"] * np.abs(v[f"tau{j}"])), False))
        for i in range(1, n + 1):
            if i != j:
                out.append(("torque_other", f"tau{i}", f"tau{i}", (f"tau{i}",), (lambda v, i=i: v[f"tau{i}"]), False))
    if quantity == "gauge":
        out.append(("constant", "1", "1", (), (lambda v: np.ones_like(v["sample"], dtype=float)), False))
    if "payload" in names and quantity != "gauge":
        out.append(("payload", "payload", "payload", ("payload",), (lambda v: v["payload"]), False))
    out.append(("drift", "sample", "sample", ("sample",), (lambda v: v["sample"]), True))
    for c in names:
        if c not in ("payload", "sample"):
            out.append(("column", c, c, (c,), (lambda v, c=c: v[c]), True))
    return out


def basis_values(model, tau: np.ndarray) -> dict:
    """Per pose, every variable a basis may use: q and phi (deg), tau, dir, sample, payload, extra
    columns."""
    rec, n = model.rec, model.n
    values = {f"q{j + 1}": np.degrees(rec.q[:, j]) for j in range(n)}
    phi = absolute_angles_deg(np.degrees(rec.q))
    values.update({f"phi{j + 1}": phi[:, j] for j in range(n)})
    values.update(rec.history)
    values.update({f"tau{j + 1}": tau[:, j] for j in range(n)})
    values["sample"] = np.asarray(rec.sample, dtype=float)
    values["payload"] = model.payload
    values.update(rec.extra)
    return values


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
        for family, g, form, variables, fn, centred in _funcs(n, quantity, idx, names):
            f = np.asarray(fn(values), dtype=float)
            center = float(np.mean(f)) if centred else 0.0
            m = float(np.max(np.abs(f - center))) if f.size else 0.0
            if not np.isfinite(m) or m == 0.0 or (family != "constant" and np.ptp(f) <= 1e-9 * m):
                continue
            b = Basis(quantity, idx, family, form, variables, g, fn, 1.0 / m, center, QUANTITIES[quantity].scale(span))
            groups.setdefault(g, []).append(b)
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
