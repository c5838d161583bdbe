"""What a diagnosis found, as data: typed findings and the frozen `Diagnosis` the presentation reads.

A finding is built once, by the diagnosis (flexarm.diagnose.diagnosis for the named effects,
.open_result for the terms), and never changed afterwards. Two kinds, told apart by their type:
`NamedFinding` (an effect of the vocabulary at a place) and `TermFinding` (a term beyond the
vocabulary, an expression in the arm file's grammar). `as_json()` gives each in the spec's form
(../shared/spec/diagnosis.md), the keys in the order the JSON has always had.

`Diagnosis` carries everything the summary (.summary), the report (.report), the plot (.plot) and
the `--improved` writer (.improved) need: none of them reaches into the search. `search` is kept
for code that studies the search itself (the proofs, tests); the presentation never reads it
(tests/diagnose/test_diagnose_layout.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from flexarm import tolerances as tol
from flexarm.vocabulary import BLOCKS, Place

GRADES = ("very strong", "strong", "positive", "weak")
CONFIDENT = GRADES[:2]


def strength(delta: float) -> str:
    """Kass & Raftery's (1995) reading of a BIC difference, applied to the extended BIC."""
    d = -delta
    return ("very strong" if d > 10 else "strong" if d > 6 else "positive" if d > 2 else "weak")


def finite(v):
    """A number JSON can carry, else None (an infinite condition number, say)."""
    return v if isinstance(v, (int, float)) and math.isfinite(v) else None


@dataclass(frozen=True)
class Entered:
    """How the named search took a named effect (absent for one the search beyond the
    vocabulary added alongside its terms: that one has no step of its own)."""
    coordinate: str               # where its evidence is largest
    where: str                    # the evidence's place in words
    variable: str                 # what the mismatch follows
    delta_ebic_final: float | None   # what it earns against the whole final model (selector)
    delta_ebic_graded: float      # the number its strength is read from
    held_out: tuple[float, float]    # held-out -2 log L before and after the step
    rivals: tuple[tuple[str, str], ...]   # every alias of the step (label, why), chosen ones included


@dataclass(frozen=True)
class NamedFinding:
    effect: str
    place: Place
    value: float
    unit: str
    stderr: float
    depends_on: tuple[str, ...]
    delta_bic: float
    delta_ebic: float
    channel: str
    evidence: str
    strength: str
    tentative: bool
    aliases: tuple[str, ...] = ()
    alias_reasons: tuple[str, ...] = ()
    entered: Entered | None = None
    leave_one_out: str | None = None   # "k/N": found again in k of the N searches leaving one pose out
    graded_on: float | None = None     # the EBIC change the grade was read from, where not delta_ebic
                                       # (or entered's): what it earns in the final model
    unresolved: str = ""               # why the recording does not resolve its size (then tentative)

    @property
    def delta_ebic_graded(self) -> float:
        """The EBIC change its strength was read from (the report prints it beside the grade)."""
        if self.graded_on is not None:
            return self.graded_on
        return self.entered.delta_ebic_graded if self.entered is not None else self.delta_ebic

    @property
    def label(self) -> str:
        return self.place.label(self.effect)

    def as_json(self) -> dict:
        out = {"effect": self.effect, **self.place.as_dict(), "value": self.value, "unit": self.unit,
               "stderr": self.stderr, "depends_on": list(self.depends_on)}
        e = self.entered
        if e is None:
            out |= {"channel": self.channel, "aliases": list(self.aliases),
                    "alias_reasons": list(self.alias_reasons), "evidence": self.evidence,
                    "strength": self.strength, "delta_bic": self.delta_bic, "delta_ebic": self.delta_ebic,
                    "tentative": self.tentative}
            return _grading_keys(self, out)
        out |= {"delta_bic": self.delta_bic, "delta_ebic": self.delta_ebic, "channel": self.channel,
                "coordinate": e.coordinate, "where": e.where, "variable": e.variable,
                "aliases": list(self.aliases), "alias_reasons": list(self.alias_reasons),
                "delta_ebic_final": e.delta_ebic_final, "evidence": self.evidence, "strength": self.strength,
                "delta_ebic_graded": self.delta_ebic_graded, "tentative": self.tentative}
        if self.leave_one_out is not None:
            out["leave_one_out"] = self.leave_one_out
        return _grading_keys(self, out)


@dataclass(frozen=True)
class TermFinding:
    effect: str                   # the interpretation's name (thermal_expansion, ...) or a generic one
    place: Place
    quantity: str                 # joint_angle | link_length | gauge (flexarm.vocabulary.QUANTITIES)
    expression: str               # in the arm file's term grammar
    depends_on: tuple[str, ...]
    interpretation: str
    value: float                  # the term's largest size on the recording
    unit: str
    stderr: float
    delta_ebic: float             # the search beyond the vocabulary scores by the extended BIC only:
    channel: str                  # the JSON's delta_bic is this number too
    variable: str
    evidence: str
    term_group: str
    strength: str
    tentative: bool
    graded_on: float | None = None     # as NamedFinding's
    unresolved: str = ""
    competing: tuple[tuple[str, float], ...] = ()   # moves the step could not tell apart (label, EBIC above)

    @property
    def label(self) -> str:
        return self.place.label(self.effect)

    @property
    def delta_ebic_graded(self) -> float:
        return self.delta_ebic if self.graded_on is None else self.graded_on

    def as_json(self) -> dict:
        return {"effect": self.effect, **self.place.as_dict(), "quantity": self.quantity,
                "expression": self.expression, "depends_on": list(self.depends_on),
                "interpretation": self.interpretation, "value": self.value, "unit": self.unit,
                "stderr": self.stderr, "delta_bic": self.delta_ebic, "delta_ebic": self.delta_ebic,
                "channel": self.channel, "variable": self.variable, "aliases": [], "alias_reasons": [],
                "evidence": self.evidence, "term_group": self.term_group, "strength": self.strength,
                "tentative": self.tentative} | _grading_keys(self, {}) | _competing(self)


Finding = NamedFinding | TermFinding


def _competing(f) -> dict:
    """The moves a term competed with at its step (only where there were some)."""
    return {"competing": [{"move": m, "delta_ebic": d} for m, d in f.competing]} if f.competing else {}


def _grading_keys(f, out: dict) -> dict:
    """The keys a last grading adds (flexarm.diagnose.grading): only where it changed the grade's
    number or found the size unresolved, so that other findings read as they always have."""
    if f.graded_on is not None and "delta_ebic_graded" not in out:
        out["delta_ebic_graded"] = f.graded_on
    if f.unresolved:
        out["unresolved"] = f.unresolved
    return out


def display_rms(d) -> float:
    """A located coordinate's RMS in the report's units (length, deg, microstrain)."""
    return BLOCKS[d["block"]].display(d["rms"])


@dataclass(frozen=True)
class Diagnosis:
    findings: tuple[Finding, ...]
    explained: bool
    rms_before: dict              # per channel (pose, phi, strain), display units
    rms_after: dict
    held_out: dict
    noise: dict
    summary: str
    located: tuple[dict, ...]     # per coordinate of the nominal model: residual, what it follows
    flagged_lines: tuple[int, ...]
    notes: tuple[str, ...]
    evidence: tuple               # per finding: the per-pose evidence the plot draws (None: none)
    remaining: tuple              # (z, coordinate, variable, r): structure still left
    screening: tuple[tuple[float, str], ...]   # the best few at the nominal model: (score, label)
    identifiability: dict         # of the named search's final fit: rank, condition, columns
    not_identifiable: tuple[str, ...]
    rejected: tuple[tuple[str, str], ...]      # (label, why) considered and not taken
    recording: object             # the recording's path as given (str or Path)
    poses: int                    # rows used
    arm: str                      # the arm file's path, else its name
    units: dict                   # the arm file's units
    rigid_links: tuple[int, ...]  # links without EI in the arm file
    strains: bool                 # the recording has strain columns
    parameters: int               # of the named search's final fit
    search: object = field(default=None, compare=False, repr=False)

    def as_json(self) -> dict:
        ident = self.identifiability
        return {"explained": self.explained, "findings": [f.as_json() for f in self.findings],
                "residual_rms_before": self.rms_before, "residual_rms_after": self.rms_after,
                "held_out_rms_after": self.held_out, "noise_estimate": self.noise,
                "summary": self.summary,
                "identifiability": {"rank": ident["rank"], "condition": finite(ident["condition"]),
                                    "parameters": ident["columns"]},
                "where": [{"coordinate": d["coordinate"], "rms_before": display_rms(d), "follows": d["follows"],
                           "r": finite(d["r"])} for d in self.located],
                "flagged_rows": {"lines": list(self.flagged_lines),
                                 "why": f"residual above {tol.OUTLIER_Z:g} robust sigmas"},
                "not_identifiable": list(self.not_identifiable),
                "notes": list(self.notes)}
