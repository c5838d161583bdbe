"""What a term's form says about the physics: the rules a dictionary family brings
(flexarm.diagnose.dictionary.Family.rules), next to the effect registry (flexarm.vocabulary).
A rule matches a term of its family by its quantity and how its variable relates to its place;
the first of the family's rules that matches names the physics and says it in one sentence. No
rule: `unnamed_term`, described by its form.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Callable


def joint_of(variable: str, prefix: str) -> int | None:
    """j of a per-joint variable `{prefix}{j}` (q2 -> 2 for "q"), else None."""
    m = re.fullmatch(prefix + r"(\d+)", variable or "")
    return int(m.group(1)) if m else None


def is_temperature(variable: str) -> bool:
    return bool(re.search(r"temp|thermal|^t_|celsius|kelvin", variable or "", re.IGNORECASE))


@dataclass(frozen=True)
class Rule:
    """A physical reading of a family's term: its name, when it applies (quantity, variable,
    place as a dict of 1-based numbers) and its sentence (a template in the place's keys, `var`,
    the harmonic `k`, `other` (the joint of a q or tau variable), `link_of` (of a phi) and `what`)."""
    name: str
    matches: Callable[[str, str, dict], bool]
    sentence: str


def _on_joint(q: str) -> bool:
    return q == "joint_angle"


TRANSMISSION_ERROR = Rule(
    "transmission_error", lambda q, v, p: _on_joint(q) and joint_of(v, "q") == p.get("joint"),
    "a periodic error in joint {joint}'s angle repeating {k} time(s) per turn of the joint: a transmission error "
    "(gear or harmonic-drive ripple) or an eccentric encoder")
JOINT_COUPLING = Rule(
    "joint_coupling", lambda q, v, p: _on_joint(q) and joint_of(v, "q") not in (None, p.get("joint")),
    "joint {joint}'s angle error follows joint {other}'s angle: a coupling between the joints (a cable or belt "
    "routed across joint {other}, or a misaligned axis)")
ENCODER_SCALE = Rule(
    "encoder_scale", lambda q, v, p: _on_joint(q) and joint_of(v, "q") == p.get("joint"),
    "joint {joint}'s error grows in proportion to its own angle: an encoder scale or gear-ratio error")
CABLE_ALONG_ARM = Rule(
    "cable_along_arm", lambda q, v, p: _on_joint(q) and (joint_of(v, "phi") or 0) > (p.get("joint") or 0),
    "joint {joint}'s angle error follows the orientation of link {link_of} to gravity ({var}): a cable or hose "
    "hanging along the arm beyond the joint, or a gravity-loaded cable drive")
COUNTERWEIGHT = Rule(
    "counterweight", lambda q, v, p: _on_joint(q) and joint_of(v, "phi") == p.get("joint"),
    "joint {joint}'s angle error follows the orientation of its own link to gravity ({var}): a counterweight or "
    "balancing spring on link {link_of}, or a cable hanging from it")
ORIENTATION_LOAD = Rule(
    "orientation_load", lambda q, v, p: _on_joint(q) and joint_of(v, "phi") is not None,
    "joint {joint}'s angle error follows the orientation of link {link_of} to gravity ({var}): a load hanging "
    "from link {link_of} (a cable, hose or counterweight) that acts across joint {joint}")
ENCODER_PLAY = Rule(
    "encoder_play", lambda q, v, p: _on_joint(q),
    "joint {joint}'s angle depends on the side it approached its pose from ({var}): encoder-side play or a "
    "friction hysteresis, a step of one size whatever the load (torque-side backlash follows the sign of "
    "the torque instead: the named joint_backlash)")
FRICTION_HYSTERESIS = Rule(
    "friction_hysteresis", lambda q, v, p: _on_joint(q),
    "joint {joint}'s angle depends on the side it approached its pose from, more under a larger torque "
    "({var}): a friction hysteresis in a compliant transmission (the belt or gear settles differently "
    "going up than going down)")
NONLINEAR_STIFFNESS = Rule(
    "nonlinear_stiffness", lambda q, v, p: _on_joint(q),
    "joint {joint} yields more than in proportion to its torque: a nonlinear (softening or stiffening) joint stiffness")
TORQUE_COUPLING = Rule(
    "torque_coupling", lambda q, v, p: _on_joint(q),
    "joint {joint} yields under the torque at joint {other}: a compliant transmission shared with joint {other}")
THERMAL_EXPANSION = Rule(
    "thermal_expansion", lambda q, v, p: q == "link_length" and is_temperature(v),
    "link {link}'s length follows {var}: thermal expansion of the link or its mounts")
GAUGE_THERMAL_DRIFT = Rule(
    "gauge_thermal_drift", lambda q, v, p: q == "gauge" and is_temperature(v),
    "gauge {gauge} on link {link} reads an extra strain that follows {var}: the gauge's thermal output "
    "(apparent strain of a gauge not matched to its material)")
GAUGE_ZERO_OFFSET = Rule(
    "gauge_zero_offset", lambda q, v, p: q == "gauge",
    "gauge {gauge} on link {link} reads a constant extra strain: a zero offset (bridge imbalance, or a gauge zeroed under load)")
DRIFT = Rule(
    "drift", lambda q, v, p: True,
    "the {what} drifts along the recording (with `sample`): a slipping encoder, creep, or a warm-up")
PAYLOAD_ERROR = Rule(
    "payload_error", lambda q, v, p: True,
    "the {what} changes with the payload: a load or compliance at the end-effector the model lacks "
    "(a gripper mechanism, a compliant wrist)")

WHAT = {"joint_angle": "angle of joint {joint}", "link_length": "length of link {link}",
        "gauge": "reading of gauge {gauge} on link {link}"}


def interpret(rules, quantity: str, variable: str, place: dict, k: int | None = None) -> tuple[str, str]:
    """(effect name, one sentence) for a term of this form, by the first of `rules` that matches."""
    blank = {"joint": "", "link": "", "gauge": ""}
    what = WHAT[quantity].format(**{**blank, **place})
    fields = {**place, "var": variable, "k": k or "", "other": joint_of(variable, "q") or joint_of(variable, "tau") or "",
              "link_of": joint_of(variable, "phi") or "", "what": what}
    for rule in rules:
        if rule.matches(quantity, variable, place):
            return rule.name, rule.sentence.format(**{**blank, **fields})
    return "unnamed_term", f"the {what} follows {variable or 'nothing recorded'} in a way no known physics names"
