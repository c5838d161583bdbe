"""Arm file reader (../shared/spec/arm-file.md): YAML data in, a validated `Arm` out.

Every mistake becomes an `ArmFileError` naming the file, the line (from the YAML node) and the
field path (e.g. `links[1].EI[0].until`). Profiles go through the whitelist parser in
`flexarm.derive.expr`; nothing from the file is executed.
"""
from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import sympy as sp
import yaml

from flexarm import arms as shipped_arms
from flexarm import tolerances as tol
from flexarm.conventions import PLANT_STATICS
from flexarm.errors import ArmFileError, InputError, located  # noqa: F401 - ArmFileError: its home was here
from flexarm.names import FILL_IN, NAME_RE, RESERVED_NAMES, identifier, reserved_identifier
from flexarm.numbers import is_decimal
from flexarm.vocabulary import HISTORY_VARIABLE_RE, JOINT_VARIABLE_RE, QUANTITIES, TERM_VARIABLES
from flexarm.vocabulary import REGISTRY as EFFECTS   # named effects and their places; the plant gives their physics
from flexarm.derive import expr as E
from flexarm.derive.positivity import first_violation

EI_PLACEHOLDER = FILL_IN         # what `flexarm import-urdf` writes where URDF has no stiffness

TOP_FIELDS = {"name", "units", "gravity", "payload", "links", "effects", "description", "statics", "controller",
              "base_frame"}
CONTROLLER_FIELDS = {"tolerance"}
# where the base frame sits in a source description (flexarm import-urdf writes it; informational)
BASE_FRAME_FIELDS = {"urdf_link", "origin", "x", "y"}
TOP_REQUIRED = {"name", "links"}
LINK_FIELDS = {"length", "EI", "weight_per_length", "tip_weight", "gauges", "Z", "description"}
GAUGE_FIELDS = {"at", "offset"}
SEGMENT_FIELDS = {"until", "value"}
UNIT_FIELDS = {"length", "force", "angle"}

EFFECT_FIELDS = {"effect", "joint", "link", "gauge", "value", "unit", "stderr", "note"}


@dataclass(frozen=True)
class Segment:
    start: float
    end: float
    text: str                 # the source form, for reports and hashes
    expr: sp.Expr             # exact SymPy expression in flexarm.derive.expr.l


@dataclass(frozen=True)
class Profile:
    """A function of l on [0, L]: one or more segments (a number is one constant segment)."""
    segments: tuple[Segment, ...]

    @property
    def is_zero(self) -> bool:
        return all(s.expr == 0 for s in self.segments)

    @property
    def is_constant(self) -> bool:
        return len(self.segments) == 1 and not self.segments[0].expr.has(E.l)

    def __getstate__(self):
        # the cached lambdified functions cannot be pickled; they are rebuilt on first call
        return {k: v for k, v in self.__dict__.items() if k != "_numpy_functions"}

    @functools.cached_property
    def _numpy_functions(self):
        # lambdify costs milliseconds: once per profile, not once per call (quadrature calls often)
        return tuple(sp.lambdify(E.l, s.expr, "numpy") for s in self.segments)

    def __call__(self, x):
        """Numeric value at x (array-like) from the free end."""
        x = np.asarray(x, dtype=float)
        out = np.full(x.shape, np.nan)
        for i, (s, f) in enumerate(zip(self.segments, self._numpy_functions)):
            last = i == len(self.segments) - 1
            mask = (x >= s.start) & ((x < s.end) | (last & (x <= s.end)))
            out = np.where(mask, np.broadcast_to(np.asarray(f(x), dtype=float), x.shape), out)
        return out


@dataclass(frozen=True)
class Gauge:
    at: float                 # H, from the free end
    offset: float             # U, from the neutral surface


@dataclass(frozen=True)
class Link:
    length: float
    EI: Profile | None
    weight: Profile           # G(l), force per length
    tip_weight: float = 0.0
    gauges: tuple[Gauge, ...] = ()
    Z: tuple[float, ...] | None = None
    origin: str = field(default="", compare=False)   # "file:line: links[i]", for errors found past the reader (not part of the link)


@dataclass(frozen=True)
class Effect:
    effect: str
    value: float
    joint: int | None = None  # 1-based, as in the diagnosis output
    link: int | None = None
    gauge: int | None = None


# Terms (arm-file spec *Terms*): a correction to one quantity at one place, as an expression.
# (the quantities, their places and units are the vocabulary's: flexarm.vocabulary.QUANTITIES)
TERM_QUANTITIES = {q.name: q.where for q in QUANTITIES.values()}
TERM_UNITS = {q.name: q.unit for q in QUANTITIES.values()}
TERM_FIELDS = {"effect", "quantity", "expression", "joint", "link", "gauge", "note", "stderr",
               "interpretation", "depends_on", "unit", "tentative"}
TERM_NAME_RE = re.compile(r"[a-z][a-z0-9_]*", re.ASCII)   # matched in full
# What a recording measures is not a variable a correction may depend on.
_MEASURED = re.compile(r"^(x|y|phi|eps\d+_\d+)$")
# Per-joint variables q, tau, phi, dir: flexarm.vocabulary.TERM_VARIABLES (docs/adr/0016).
JOINT_VARIABLES = tuple(TERM_VARIABLES)


def term_variables(n: int) -> tuple[str, ...]:
    """The variables every term may use on an n-link arm (recording columns come on top)."""
    return (*(f"{p}{i}" for p in JOINT_VARIABLES for i in range(1, n + 1)), "payload", "sample")


@dataclass(frozen=True)
class Term:
    effect: str               # a physical name, or unnamed_term
    quantity: str             # joint_angle (deg) | link_length (length) | gauge (microstrain)
    expression: str
    expr: sp.Expr
    variables: tuple[str, ...]  # the free variables, sorted
    joint: int | None = None
    link: int | None = None
    gauge: int | None = None
    where: str = ""           # field path in the arm file, for messages
    line: int | None = None

    @property
    def columns(self) -> tuple[str, ...]:
        """Variables that must come from recording columns (not q, tau, phi, dir, payload or sample)."""
        return tuple(v for v in self.variables if not (JOINT_VARIABLE_RE.match(v) or v in ("payload", "sample")))

    @property
    def history(self) -> tuple[str, ...]:
        """The history variables (dir1..dirn) it uses: run-time inputs the controller sets itself."""
        return tuple(v for v in self.variables if HISTORY_VARIABLE_RE.match(v))

    @functools.cached_property
    def _function(self):
        syms = [E.term_symbol(v) for v in self.variables]
        return sp.lambdify(syms, self.expr, modules="numpy")

    def __call__(self, values: dict) -> np.ndarray:
        """The term's value per pose from arrays of its variables (q in deg)."""
        with np.errstate(all="ignore"):
            return np.asarray(self._function(*(values[v] for v in self.variables)), dtype=float)

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k != "_function"}


@dataclass(frozen=True)
class Arm:
    name: str
    links: tuple[Link, ...]
    gravity: tuple[float, float] = (0.0, -1.0)
    payload: float = 0.0
    units: dict = field(default_factory=dict)
    effects: tuple[Effect, ...] = ()
    path: str = ""
    source_bytes: bytes = b""
    terms: tuple[Term, ...] = ()
    statics: str = "linear"
    tolerance: float | None = None     # `controller: {tolerance}`; None: relative to the reach
    base_frame: dict | None = None     # {urdf_link, origin, x, y}: the base frame in the URDF it came from

    @property
    def horizontal(self) -> bool:
        """`gravity: none`: the arm moves in a horizontal plane, no weight loads a link in it."""
        return self.gravity == (0.0, 0.0)

    @property
    def lengths(self) -> tuple[float, ...]:
        return tuple(k.length for k in self.links)

    def with_statics(self, statics: str | None) -> "Arm":
        """The same arm under another plant statics (a command's --statics; None keeps the file's)."""
        if statics is None:
            return self
        if statics not in PLANT_STATICS:
            raise ValueError(f"statics must be one of {', '.join(PLANT_STATICS)}, got {statics!r}")
        return replace(self, statics=statics)


# --------------------------------------------------------------------------- YAML with lines

class _Node:
    """A YAML value with the line it came from (1-based)."""
    __slots__ = ("value", "line")

    def __init__(self, value, line):
        self.value, self.line = value, line


_COLLECTION_TAGS = {yaml.MappingNode: "tag:yaml.org,2002:map", yaml.SequenceNode: "tag:yaml.org,2002:seq"}


def _plain(node: yaml.Node, budget=None, ancestors=(), where=""):
    line = node.start_mark.line + 1
    allowed = _COLLECTION_TAGS.get(type(node))
    if allowed is not None and node.tag != allowed:
        raise _Err(line, "", f"YAML tag {node.tag!r} is not allowed")
    # The composer resolves an alias to the anchored node itself, so aliases can refer to an
    # ancestor (a cycle) or expand a few lines exponentially ("billion laughs"): bound both.
    budget = [tol.MAX_YAML_NODES] if budget is None else budget
    budget[0] -= 1
    if budget[0] < 0:
        raise _Err(line, "", f"more than {tol.MAX_YAML_NODES} YAML values (aliases expanding?)")
    if id(node) in ancestors:
        raise _Err(line, "", "a YAML alias refers to the value that contains it")
    if len(ancestors) > tol.MAX_YAML_DEPTH:
        raise _Err(line, "", f"nested deeper than {tol.MAX_YAML_DEPTH} levels")
    inner = (*ancestors, id(node))
    if isinstance(node, yaml.MappingNode):
        out = {}
        for k, v in node.value:
            if not isinstance(k, yaml.ScalarNode):
                raise _Err(k.start_mark.line + 1, where, f"a mapping key must be a name, got {_kind_of_node(k)}")
            key = _plain(k, budget, inner, where)
            if not isinstance(key.value, str):
                raise _Err(key.line, where, f"mapping key {key.value!r} is not a name")
            if key.value in out:
                raise _Err(key.line, _join(where, key.value), "given twice")
            out[key.value] = _plain(v, budget, inner, _join(where, key.value))
        return _Node(out, line)
    if isinstance(node, yaml.SequenceNode):
        return _Node([_plain(v, budget, inner, f"{where}[{i}]") for i, v in enumerate(node.value)], line)
    # Scalars are resolved with the safe loader's rules only (no tags, no objects).
    return _Node(_scalar(node, where), line)


def _kind_of_node(node: yaml.Node) -> str:
    return {yaml.MappingNode: "a mapping", yaml.SequenceNode: "a list"}.get(type(node), "a value")


_NUMBER_TAGS = ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")
_YAML_NONFINITE = re.compile(r"[-+]?\.(inf|Inf|INF|nan|NaN|NAN)")


def _scalar(node: yaml.ScalarNode, where=""):
    if node.tag not in ("tag:yaml.org,2002:str", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float",
                        "tag:yaml.org,2002:null", "tag:yaml.org,2002:bool"):
        raise _Err(node.start_mark.line + 1, where, f"YAML tag {node.tag!r} is not allowed")
    # YAML 1.1 reads 010 as 8, 1:30 as 90, 1_000 and 0x10 as numbers: in a data file each is
    # more likely a slip than meant. Numbers are plain decimals (flexarm.numbers), as in the CSVs.
    # An explicit tag (`!!int "010"`) makes a quoted text a number too: the same rule.
    if node.tag in _NUMBER_TAGS and not (
            is_decimal(node.value) and not re.fullmatch(r"[-+]?0[0-9]+", node.value)
            or _YAML_NONFINITE.fullmatch(node.value)):
        raise _Err(node.start_mark.line + 1, where,
                   f"{node.value!r} is not a plain decimal number (no leading zeros, underscores, "
                   "0x/0o prefixes or colons)")
    loader = yaml.SafeLoader("")
    try:
        return loader.construct_object(node, deep=True)
    finally:
        loader.dispose()


class _Err(Exception):
    def __init__(self, line, fieldname, message):
        super().__init__(message)
        self.line, self.field, self.message = line, fieldname, message


# --------------------------------------------------------------------------- reader

def load_arm(path) -> Arm:
    """An arm file by path, or a shipped arm by name (`feng3`, see flexarm.arms)."""
    path, raw = shipped_arms.read(path)
    return loads_arm(raw, path)


def loads_arm(raw: bytes | str, path="<arm file>") -> Arm:
    if isinstance(raw, str):
        raw = raw.encode()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ArmFileError(path, None, "", "not UTF-8 text") from None
    try:
        docs = list(yaml.compose_all(text, Loader=yaml.SafeLoader))
    except RecursionError:
        raise ArmFileError(path, None, "", "YAML nested too deeply") from None
    except yaml.reader.ReaderError as exc:     # a character YAML does not allow (a NUL, say)
        line = text.count("\n", 0, exc.position) + 1
        ch = chr(exc.character) if isinstance(exc.character, int) else exc.character
        raise ArmFileError(path, line, "", f"a character YAML does not allow: {ch!r} "
                           f"(column {exc.position - text.rfind(chr(10), 0, exc.position)})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark else None
        raise ArmFileError(path, line, "", f"YAML syntax: {getattr(exc, 'problem', exc)}") from None
    if len(docs) != 1 or docs[0] is None:
        raise ArmFileError(path, None, "", "expected exactly one YAML document")
    try:
        root = _plain(docs[0])
        return _arm(root, path, raw)
    except _Err as e:
        raise ArmFileError(path, e.line, e.field, e.message) from None


def _fields(node: _Node, where: str, allowed: set, required: set):
    if not isinstance(node.value, dict):
        raise _Err(node.line, where, f"expected a mapping, got {_kind(node.value)}")
    for k, v in node.value.items():
        if k not in allowed:
            raise _Err(v.line, _join(where, k), "unknown field (allowed: " + ", ".join(sorted(allowed)) + ")")
    for k in sorted(required):
        if k not in node.value:
            raise _Err(node.line, _join(where, k), "missing required field")
    return node.value


def _join(where, key):
    return f"{where}.{key}" if where else key


def _kind(v):
    return {dict: "a mapping", list: "a list", str: "a string", type(None): "nothing"}.get(type(v), type(v).__name__)


def _num(node: _Node, where: str, *, positive=False, nonneg=False) -> float:
    v = node.value
    if isinstance(v, str) and is_decimal(v):
        v = float(v)       # PyYAML reads 10e6 (no dot) as a string; a plain literal is a number
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        shown = f" {E.shorten(repr(v))}" if not isinstance(v, (list, dict)) else ""
        raise _Err(node.line, where, f"expected a number, got {_kind(v)}{shown}")
    v = _float(v, node.line, where)
    if not math.isfinite(v):
        raise _Err(node.line, where, f"must be finite, got {v}")
    if positive and v <= 0:
        raise _Err(node.line, where, f"must be positive, got {v:g}")
    if nonneg and v < 0:
        raise _Err(node.line, where, f"must not be negative, got {v:g}")
    return v


def _float(v, line, where) -> float:
    try:
        return float(v)
    except OverflowError:          # an integer of hundreds of digits
        raise _Err(line, where, f"number of {len(str(v))} digits is too large for a double") from None


def _int(node: _Node, where: str, lo: int, hi: int) -> int:
    v = node.value
    if isinstance(v, bool) or not isinstance(v, int):
        shown = f" {v!r}" if not isinstance(v, (list, dict)) else ""
        raise _Err(node.line, where, f"expected a whole number, got {_kind(v)}{shown}")
    if not lo <= v <= hi:
        raise _Err(node.line, where, f"must be between {lo} and {hi}, got {v}")
    return v


def _expr(node: _Node, where: str) -> tuple[str, sp.Expr]:
    v = node.value
    if isinstance(v, bool):
        raise _Err(node.line, where, "expected a number or an expression in l, got a boolean")
    if isinstance(v, (int, float)):
        if not math.isfinite(_float(v, node.line, where)):
            raise _Err(node.line, where, f"must be finite, got {v}")
        return repr(v), E.number(v)
    if isinstance(v, str):
        try:
            return v, E.parse(v)
        except E.ExpressionError as exc:
            raise _Err(node.line, where, str(exc)) from None
    raise _Err(node.line, where, f"expected a number, an expression in l or segments, got {_kind(v)}")


def _profile(node: _Node, where: str, length: float, *, positive: bool) -> Profile:
    if isinstance(node.value, list):
        if not node.value:
            raise _Err(node.line, where, "segments: empty list")
        segs, start = [], 0.0
        for i, item in enumerate(node.value):
            w = f"{where}[{i}]"
            f = _fields(item, w, SEGMENT_FIELDS, SEGMENT_FIELDS)
            until = _num(f["until"], f"{w}.until")
            if until < start - 1e-12 * max(1.0, length):
                raise _Err(f["until"].line, f"{w}.until",
                           f"segments overlap: until={until:g} is before the previous end {start:g}")
            if abs(until - start) <= 1e-12 * max(1.0, length):
                raise _Err(f["until"].line, f"{w}.until", f"empty segment ending at {until:g}")
            text, ex = _expr(f["value"], f"{w}.value")
            segs.append(Segment(start, until, text, ex))
            start = until
        if abs(start - length) > 1e-9 * max(1.0, length):
            last = node.value[-1].value["until"]
            msg = (f"segments end at {start:g}, not at the link's length {length:g}" if start < length
                   else f"segments run past the link's length {length:g} (to {start:g})")
            raise _Err(last.line, f"{where}[{len(node.value) - 1}].until", msg)
        # Segments are contiguous by construction (each starts at the previous until); make the
        # last end exactly L so that no rounding leaves a gap.
        segs[-1] = Segment(segs[-1].start, length, segs[-1].text, segs[-1].expr)
        prof = Profile(tuple(segs))
    else:
        text, ex = _expr(node, where)
        prof = Profile((Segment(0.0, length, text, ex),))
    for s in prof.segments:
        extra = s.expr.free_symbols - {E.l}
        if extra:
            raise _Err(node.line, where, f"unknown symbols {sorted(map(str, extra))}")
        _check_sign(s, node.line, where, positive)
    return prof


def _check_sign(s: Segment, line, where, positive: bool):
    """Sample the segment densely; a profile must be finite and > 0 (EI) or >= 0 (weight)."""
    xs = np.linspace(s.start, s.end, tol.PROFILE_SAMPLES)
    try:
        f = sp.lambdify(E.l, s.expr, "numpy")
        with np.errstate(all="ignore"):
            vals = np.broadcast_to(np.asarray(f(xs), dtype=complex), xs.shape)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError) as exc:
        raise _Err(line, where, f"cannot evaluate {E.shorten(s.text)!r}: {exc}") from None
    bad_imag = np.abs(vals.imag) > 1e-12 * np.maximum(1.0, np.abs(vals.real))
    re_ = vals.real
    if np.any(~np.isfinite(re_)) or np.any(bad_imag):
        i = int(np.argmax(~np.isfinite(re_) | bad_imag))
        raise _Err(line, where, f"{E.shorten(s.text)!r} is not a finite real number at l={xs[i]:g}")
    if positive and np.any(re_ <= 0):
        i = int(np.argmin(re_))
        raise _Err(line, where, f"must be positive everywhere on the link; {E.shorten(s.text)!r} = {re_[i]:g} at l={xs[i]:g}")
    if not positive and np.any(re_ < 0):
        i = int(np.argmin(re_))
        raise _Err(line, where, f"must not be negative; {E.shorten(s.text)!r} = {re_[i]:g} at l={xs[i]:g}")
    # The samples are only a quick first look: the sign is proved on the whole segment.
    try:
        bad = first_violation(s.expr, E.l, s.start, s.end, strict=positive, scale=s.end)
    except TypeError:
        bad = None             # no interval rule (never for the whitelist): the samples stand
    if bad is not None:
        x, v = bad
        need = "must be positive everywhere on the link" if positive else "must not be negative"
        if v is None:
            what = "has a zero or a pole"
        elif v != v or abs(v.imag) > 0 or abs(v.real) == math.inf:
            what = "is not a finite real number"
        else:
            what = f"= {v.real:g}"
        raise _Err(line, where, f"{need}; {E.shorten(s.text)!r} {what} at l={x:.10g}")


def _gauges(node: _Node, where: str, link_len: float, EI: Profile | None) -> tuple[Gauge, ...]:
    if not isinstance(node.value, list):
        raise _Err(node.line, where, f"expected a list of two gauges, got {_kind(node.value)}")
    if len(node.value) != 2:
        raise _Err(node.line, where, f"exactly two gauges are needed, got {len(node.value)}")
    out = []
    for j, g in enumerate(node.value):
        w = f"{where}[{j}]"
        f = _fields(g, w, GAUGE_FIELDS, GAUGE_FIELDS)
        at = _num(f["at"], f"{w}.at")
        if not 0.0 <= at <= link_len:
            raise _Err(f["at"].line, f"{w}.at", f"gauge at {at:g} is outside the link [0, {link_len:g}]")
        if EI is not None and any(abs(at - seg.end) <= 1e-9 * link_len for seg in EI.segments[:-1]):
            raise _Err(f["at"].line, f"{w}.at", f"gauge at {at:g} sits on a step of EI: the strain "
                       "there has two values; move it into one segment")
        off = _num(f["offset"], f"{w}.offset")
        if off == 0:
            raise _Err(f["offset"].line, f"{w}.offset", "a gauge on the neutral surface reads no bending strain")
        out.append(Gauge(at, off))
    if abs(out[0].at - out[1].at) <= 1e-9 * link_len:
        raise _Err(node.value[1].value["at"].line, f"{where}[1].at",
                   f"both gauges at {out[0].at:g}: two places are needed to solve for Ft and M0")
    cond = gauge_condition(out, link_len)
    if not cond < tol.GAUGE_CONDITION_MAX:
        raise _Err(node.line, where, f"the two strains cannot be solved for the tip loads: condition "
                   f"number {cond:.3g} (limit {tol.GAUGE_CONDITION_MAX:g}); move the gauges apart "
                   f"or away from the free end")
    return tuple(out)


def gauge_condition(gauges, length: float) -> float:
    """Condition number of the map (Ft*L, M0) -> (eps1, eps2), rows normalised.

    eps_j = U_j/EI(H_j) * (Ft*H_j + M0 + ...): the row scale U/EI does not affect solvability,
    so each row is normalised and Ft is scaled by L to make the two columns commensurate.
    """
    A = np.array([[g.at / length, 1.0] for g in gauges])
    A = A / np.linalg.norm(A, axis=1, keepdims=True)
    s = np.linalg.svd(A, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def _link(node: _Node, where: str, origin: str = "") -> Link:
    f = _fields(node, where, LINK_FIELDS, {"length"})
    length = _num(f["length"], f"{where}.length", positive=True)
    lo, hi = tol.LINK_LENGTH_RANGE
    if not lo <= length <= hi:
        # the IK squares products of lengths: a 1e-80 arm underflows to zeros that look reachable
        raise _Err(f["length"].line, f"{where}.length", f"{length:g} is outside [{lo:g}, {hi:g}], the "
                   "range the generated kinematics carry (the IK squares products of lengths); "
                   "use another length unit")
    if "EI" in f and isinstance(f["EI"].value, str) and f["EI"].value.startswith(EI_PLACEHOLDER):
        raise _Err(f["EI"].line, f"{where}.EI", "not filled in: URDF carries no stiffness, so "
                   "`flexarm import-urdf` left this placeholder; give the link's bending stiffness "
                   "(a number, an expression in l, or segments) or its identified Z constants")
    EI = _profile(f["EI"], f"{where}.EI", length, positive=True) if "EI" in f else None
    weight = (_profile(f["weight_per_length"], f"{where}.weight_per_length", length, positive=False)
              if "weight_per_length" in f else Profile((Segment(0.0, length, "0", sp.Integer(0)),)))
    tip = _num(f["tip_weight"], f"{where}.tip_weight", nonneg=True) if "tip_weight" in f else 0.0
    gauges = _gauges(f["gauges"], f"{where}.gauges", length, EI) if "gauges" in f else ()
    Z = None
    if "Z" in f:
        zn = f["Z"]
        if not isinstance(zn.value, list) or len(zn.value) != 6:
            n = len(zn.value) if isinstance(zn.value, list) else _kind(zn.value)
            raise _Err(zn.line, f"{where}.Z", f"Z must be a list of six numbers (Z1..Z6), got {n}")
        Z = tuple(_num(z, f"{where}.Z[{k}]") for k, z in enumerate(zn.value))
    if EI is None and Z is None:
        raise _Err(node.line, f"{where}.EI", "missing: a link needs EI, or identified Z constants")
    return Link(length, EI, weight, tip, gauges, Z, origin)


def _effect(node: _Node, where: str, links):
    n_links = len(links)
    if isinstance(node.value, dict) and ("quantity" in node.value or "expression" in node.value):
        return _term(node, where, n_links)
    f = _fields(node, where, EFFECT_FIELDS, {"effect", "value"})
    name = f["effect"].value
    if name not in EFFECTS:
        raise _Err(f["effect"].line, f"{where}.effect",
                   f"unknown effect {name!r} (known: " + ", ".join(sorted(EFFECTS)) + ")")
    need = set(EFFECTS[name].where)
    for k in ("joint", "link", "gauge"):
        if k in need and k not in f:
            raise _Err(node.line, f"{where}.{k}", f"missing: {name} needs {k}")
        if k not in need and k in f:
            raise _Err(f[k].line, f"{where}.{k}", f"{name} takes no {k}")
    joint = _int(f["joint"], f"{where}.joint", 1, n_links) if "joint" in f else None
    link = _int(f["link"], f"{where}.link", 1, n_links) if "link" in f else None
    gauge = _int(f["gauge"], f"{where}.gauge", 1, 2) if "gauge" in f else None
    value = _effect_value(EFFECTS[name], f["value"], f"{where}.value", link, links)
    return Effect(name, value, joint, link, gauge)


def _effect_value(kind, node: _Node, where: str, link: int | None, links) -> float:
    """The registry's rules for a named effect's value (flexarm.vocabulary): sign and range."""
    v = _num(node, where, nonneg=kind.positive)
    if kind.max_abs is not None and abs(v) > kind.max_abs:
        raise _Err(node.line, where, f"{kind.name} of {v:g} {kind.unit}: beyond +-{kind.max_abs:g} "
                   f"{kind.unit}, no such {kind.name.replace('_', ' ')}")
    if kind.above is not None and not v > kind.above:
        raise _Err(node.line, where, f"{kind.name} must be above {kind.above:g}, got {v:g}")
    if kind.name == "link_length" and link is not None and not links[link - 1].length + v > 0:
        raise _Err(node.line, where, f"link {link}'s true length {links[link - 1].length:g} + "
                   f"({v:g}) would not be positive")
    return v


def _term(node: _Node, where: str, n_links: int) -> Term:
    f = _fields(node, where, TERM_FIELDS, {"effect", "quantity", "expression"})
    name = f["effect"].value
    if not isinstance(name, str) or not TERM_NAME_RE.fullmatch(name):
        raise _Err(f["effect"].line, f"{where}.effect", f"a term's effect must be a name [a-z][a-z0-9_]*, got {name!r}")
    if name in EFFECTS:
        raise _Err(f["effect"].line, f"{where}.effect",
                   f"{name} is a named effect: give it a value, not a quantity and an expression")
    q = f["quantity"].value
    if q not in TERM_QUANTITIES:
        raise _Err(f["quantity"].line, f"{where}.quantity",
                   f"unknown quantity {q!r} (known: " + ", ".join(TERM_QUANTITIES) + ")")
    need = TERM_QUANTITIES[q]
    for k in ("joint", "link", "gauge"):
        if k in need and k not in f:
            raise _Err(node.line, f"{where}.{k}", f"missing: a {q} term needs {k}")
        if k not in need and k in f:
            raise _Err(f[k].line, f"{where}.{k}", f"a {q} term takes no {k}")
    joint = _int(f["joint"], f"{where}.joint", 1, n_links) if "joint" in f else None
    link = _int(f["link"], f"{where}.link", 1, n_links) if "link" in f else None
    gauge = _int(f["gauge"], f"{where}.gauge", 1, 2) if "gauge" in f else None
    en = f["expression"]
    text = en.value
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise _Err(en.line, f"{where}.expression", f"expected an expression string, got {_kind(text)}")
    text = str(text)
    try:
        names = _term_names(text, n_links)
        expr = E.parse_term(text, names)
    except E.ExpressionError as exc:
        raise _Err(en.line, f"{where}.expression", str(exc)) from None
    variables = tuple(sorted(str(s_) for s_ in expr.free_symbols))
    return Term(name, q, text, expr, variables, joint, link, gauge, where, en.line)


def _term_names(text: str, n: int) -> list[str]:
    """Every name the term may use: the fixed variables, and any other identifier as a column.

    A name that looks like a variable of another arm (q7 on three links), a measured channel
    (x, y, phi, eps1_2) or a function used as a value is refused with the allowed list."""
    import ast
    fixed = set(term_variables(n))
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        return sorted(fixed)       # the parser reports the syntax error
    out = set(fixed)
    calls = {c.func.id for c in ast.walk(tree) if isinstance(c, ast.Call) and isinstance(c.func, ast.Name)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and node.id not in calls and node.id != "pi":
            v = node.id
            if v in fixed:
                continue
            if JOINT_VARIABLE_RE.match(v) or _MEASURED.match(v) or v in E.TERM_FUNCTION_NAMES or v == "l":
                raise E.ExpressionError(
                    f"unknown variable {v!r} (allowed: q1..q{n}, tau1..tau{n}, phi1..phi{n}, "
                    f"dir1..dir{n}, payload, sample, and the name of a recording column)")
            out.add(v)
    return sorted(out)


def _arm(root: _Node, path, raw: bytes) -> Arm:
    f = _fields(root, "", TOP_FIELDS, TOP_REQUIRED)
    name = f["name"].value
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        raise _Err(f["name"].line, "name", f"must match [a-z0-9_-]+, got {E.shorten(repr(name))}")
    if len(name) > tol.ARM_NAME_MAX:
        raise _Err(f["name"].line, "name", f"longer than {tol.ARM_NAME_MAX} characters "
                   "(it names files and C functions)")
    if reserved_identifier(name):
        raise _Err(f["name"].line, "name", f"{name!r} is reserved: its C identifier "
                   f"{identifier(name)!r} is in the C controller's namespace (fa_...); choose another name")
    if name in RESERVED_NAMES:
        raise _Err(f["name"].line, "name", f"{name!r} is reserved: generated/{name}/ "
                   + ("is Python's cache folder" if name.startswith("_") else
                      f"contains {name}.h, which would shadow the header <{name}.h> (a C or POSIX "
                      "header, or the C controller's)") + "; choose another name")
    units = {}
    if "units" in f:
        u = _fields(f["units"], "units", UNIT_FIELDS, set())
        for k, v in u.items():
            if not isinstance(v.value, str):
                raise _Err(v.line, f"units.{k}", f"expected a unit name, got {_kind(v.value)}")
            units[k] = v.value
        if units.get("angle", "deg") not in ("deg", "rad"):
            raise _Err(u["angle"].line, "units.angle", "must be deg or rad")
    gravity = (0.0, -1.0)
    if "gravity" in f and f["gravity"].value == "none":
        # a horizontal arm: weights act along the joint axes, in no link's plane of bending
        gravity = (0.0, 0.0)
    elif "gravity" in f:
        g = f["gravity"]
        if not isinstance(g.value, list) or len(g.value) != 2:
            raise _Err(g.line, "gravity", "expected two numbers [gx, gy], or none (an arm in a horizontal plane)")
        gx, gy = (_num(v, f"gravity[{i}]") for i, v in enumerate(g.value))
        norm = math.hypot(gx, gy)
        if norm == 0:
            raise _Err(g.line, "gravity", "direction (0, 0) has no direction")
        gravity = (gx / norm, gy / norm)
    payload = _num(f["payload"], "payload", nonneg=True) if "payload" in f else 0.0
    ln = f["links"]
    if not isinstance(ln.value, list):
        raise _Err(ln.line, "links", f"expected a list of links, got {_kind(ln.value)}")
    if not 1 <= len(ln.value) <= 6:
        raise _Err(ln.line, "links", f"an arm has 1 to 6 links, got {len(ln.value)}")
    links = tuple(_link(v, f"links[{i}]", f"{path}:{v.line}: links[{i}]") for i, v in enumerate(ln.value))
    effects, terms = (), ()
    if "effects" in f:
        en = f["effects"]
        if not isinstance(en.value, list):
            raise _Err(en.line, "effects", f"expected a list, got {_kind(en.value)}")
        entries = [_effect(v, f"effects[{i}]", links) for i, v in enumerate(en.value)]
        effects = tuple(e for e in entries if isinstance(e, Effect))
        terms = tuple(e for e in entries if isinstance(e, Term))
    statics = "linear"
    if "statics" in f:
        st = f["statics"]
        if st.value not in PLANT_STATICS:
            raise _Err(st.line, "statics", f"must be one of {', '.join(PLANT_STATICS)}, got {st.value!r}")
        statics = st.value
    tolerance = None
    if "controller" in f:
        c = _fields(f["controller"], "controller", CONTROLLER_FIELDS, set())
        if "tolerance" in c:
            tolerance = _num(c["tolerance"], "controller.tolerance", positive=True)
            if tolerance >= sum(k.length for k in links):
                raise _Err(c["tolerance"].line, "controller.tolerance",
                           f"{tolerance:g} is not below the arm's reach (the sum of the link lengths)")
    base_frame = _base_frame(f["base_frame"]) if "base_frame" in f else None
    return Arm(name, links, gravity, payload, units, effects, str(path), raw, terms, statics, tolerance,
               base_frame)


def _base_frame(node: _Node) -> dict:
    """origin, x, y: three numbers each, x and y unit and orthogonal (to 1e-9); urdf_link a name."""
    f = _fields(node, "base_frame", BASE_FRAME_FIELDS, {"origin", "x", "y"})
    out = {}
    for key in ("origin", "x", "y"):
        v = f[key]
        if not isinstance(v.value, list) or len(v.value) != 3:
            raise _Err(v.line, f"base_frame.{key}", "expected three numbers [x, y, z]")
        out[key] = tuple(_num(c, f"base_frame.{key}[{i}]") for i, c in enumerate(v.value))
    x, y = np.array(out["x"]), np.array(out["y"])
    if abs(x @ x - 1) > 1e-9 or abs(y @ y - 1) > 1e-9 or abs(x @ y) > 1e-9:
        raise _Err(node.line, "base_frame", "x and y must be orthogonal unit vectors")
    if "urdf_link" in f:
        if not isinstance(f["urdf_link"].value, str):
            raise _Err(f["urdf_link"].line, "base_frame.urdf_link", f"expected a link name, got {_kind(f['urdf_link'].value)}")
        out["urdf_link"] = f["urdf_link"].value
    return out
