"""`--improved FILE.yaml`: the arm file plus the fitted effects, readable by simulate and diagnose."""
from __future__ import annotations

from pathlib import Path

import yaml

from flexarm.comments import comment_safe
from flexarm.diagnose.result import Diagnosis, TermFinding


def write_improved(arm, res: Diagnosis, path, tentative: bool = False) -> None:
    """The arm file plus the fitted effects, readable by `simulate` and `diagnose`.

    Tentative findings (evidence below "strong") only when asked: each is a repair the data
    merely lean towards."""
    try:
        data = yaml.safe_load(arm.source_bytes.decode("utf-8")) if arm.source_bytes else {}
    except yaml.YAMLError:
        data = {}
    effects = list(data.get("effects") or [])
    note = f"fitted by flexarm diagnose on {Path(res.recording).name}"
    for f in res.findings:
        if f.tentative and not tentative:
            continue
        if isinstance(f, TermFinding):      # its expression is the model (arm-file spec, Terms)
            effects.append({"effect": f.effect, **f.place.as_dict(), "quantity": f.quantity,
                            "expression": f.expression, "depends_on": list(f.depends_on),
                            "interpretation": f.interpretation, "note": note})
            continue
        effects.append({"effect": f.effect, **f.place.as_dict(),
                        "value": float(f"{f.value:.6g}"), "unit": f.unit, "stderr": float(f"{f.stderr:.3g}"),
                        "note": note + (f" (tentative: {f.strength} evidence only)" if f.tentative else "")})
    data["effects"] = effects
    head = (f"# {arm.name} with the effects diagnosed from {comment_safe(Path(res.recording).name)}\n"
            f"# (written by flexarm diagnose; the effects' physics is in flexarm.sim.plant)\n")
    Path(path).write_text(head + yaml.safe_dump(data, sort_keys=False))
