"""What a term's form says about the physics: the registry of interpretations next to the effect
registry (flexarm.vocabulary). A rule matches a term by its quantity, the family of its bases
and how its variable relates to its place; the first rule that matches names the physics and
says it in one sentence. No rule: `unnamed_term`, described by its form.
"""
from __future__ import annotations

import re


def _var_joint(v: str, prefix: str):
    m = re.fullmatch(prefix + r"(\d+)", v or "")
    return int(m.group(1)) if m else None


def _is_temperature(v: str) -> bool:
    return bool(re.search(r"temp|thermal|^t_|celsius|kelvin", v or "", re.IGNORECASE))


# (name, matches(quantity, family, variable, place), sentence template)
RULES = [
    ("transmission_error", lambda q, f, v, p: q == "joint_angle" and f == "harmonic" and _var_joint(v, "q") == p.get("joint"),
     "a periodic error in joint {joint}'s angle repeating {k} time(s) per turn of the joint: a transmission error "
     "(gear or harmonic-drive ripple) or an eccentric encoder"),
    ("joint_coupling", lambda q, f, v, p: q == "joint_angle" and f in ("harmonic", "angle") and _var_joint(v, "q") not in (None, p.get("joint")),
     "joint {joint}'s angle error follows joint {other}'s angle: a coupling between the joints (a cable or belt "
     "routed across joint {other}, or a misaligned axis)"),
    ("encoder_scale", lambda q, f, v, p: q == "joint_angle" and f == "angle" and _var_joint(v, "q") == p.get("joint"),
     "joint {joint}'s error grows in proportion to its own angle: an encoder scale or gear-ratio error"),
    ("cable_along_arm", lambda q, f, v, p: q == "joint_angle" and f == "harmonic" and (_var_joint(v, "phi") or 0) > (p.get("joint") or 0),
     "joint {joint}'s angle error follows the orientation of link {link_of} to gravity ({var}): a cable or hose "
     "hanging along the arm beyond the joint, or a gravity-loaded cable drive"),
    ("counterweight", lambda q, f, v, p: q == "joint_angle" and f == "harmonic" and _var_joint(v, "phi") == p.get("joint"),
     "joint {joint}'s angle error follows the orientation of its own link to gravity ({var}): a counterweight or "
     "balancing spring on link {link_of}, or a cable hanging from it"),
    ("orientation_load", lambda q, f, v, p: q == "joint_angle" and f == "harmonic" and _var_joint(v, "phi") is not None,
     "joint {joint}'s angle error follows the orientation of link {link_of} to gravity ({var}): a load hanging "
     "from link {link_of} (a cable, hose or counterweight) that acts across joint {joint}"),
    ("encoder_play", lambda q, f, v, p: q == "joint_angle" and f == "history",
     "joint {joint}'s angle depends on the side it approached its pose from ({var}): encoder-side play or a "
     "friction hysteresis, a step of one size whatever the load (torque-side backlash follows the sign of "
     "the torque instead: the named joint_backlash)"),
    ("friction_hysteresis", lambda q, f, v, p: q == "joint_angle" and f == "history_torque",
     "joint {joint}'s angle depends on the side it approached its pose from, more under a larger torque "
     "({var}): a friction hysteresis in a compliant transmission (the belt or gear settles differently "
     "going up than going down)"),
    ("nonlinear_stiffness", lambda q, f, v, p: q == "joint_angle" and f == "torque_power",
     "joint {joint} yields more than in proportion to its torque: a nonlinear (softening or stiffening) joint stiffness"),
    ("torque_coupling", lambda q, f, v, p: q == "joint_angle" and f == "torque_other",
     "joint {joint} yields under the torque at joint {other}: a compliant transmission shared with joint {other}"),
    ("thermal_expansion", lambda q, f, v, p: q == "link_length" and f == "column" and _is_temperature(v),
     "link {link}'s length follows {var}: thermal expansion of the link or its mounts"),
    ("gauge_thermal_drift", lambda q, f, v, p: q == "gauge" and f == "column" and _is_temperature(v),
     "gauge {gauge} on link {link} reads an extra strain that follows {var}: the gauge's thermal output "
     "(apparent strain of a gauge not matched to its material)"),
    ("gauge_zero_offset", lambda q, f, v, p: q == "gauge" and f == "constant",
     "gauge {gauge} on link {link} reads a constant extra strain: a zero offset (bridge imbalance, or a gauge zeroed under load)"),
    ("drift", lambda q, f, v, p: f == "drift",
     "the {what} drifts along the recording (with `sample`): a slipping encoder, creep, or a warm-up"),
    ("payload_error", lambda q, f, v, p: f == "payload",
     "the {what} changes with the payload: a load or compliance at the end-effector the model lacks "
     "(a gripper mechanism, a compliant wrist)"),
]

WHAT = {"joint_angle": "angle of joint {joint}", "link_length": "length of link {link}",
        "gauge": "reading of gauge {gauge} on link {link}"}


def interpret(quantity: str, family: str, variable: str, place: dict, k: int | None = None) -> tuple[str, str]:
    """(effect name, one sentence) for a term of this form."""
    fields = {**place, "var": variable, "k": k or "", "other": _var_joint(variable, "q") or _var_joint(variable, "tau") or "",
              "link_of": _var_joint(variable, "phi") or "",
              "what": WHAT[quantity].format(**{**{"joint": "", "link": "", "gauge": ""}, **place})}
    for name, match, sentence in RULES:
        if match(quantity, family, variable, place):
            return name, sentence.format(**{**{"joint": "", "link": "", "gauge": ""}, **fields})
    what = WHAT[quantity].format(**{**{"joint": "", "link": "", "gauge": ""}, **place})
    return "unnamed_term", f"the {what} follows {variable or 'nothing recorded'} in a way no known physics names"
