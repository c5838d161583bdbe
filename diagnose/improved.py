"""`--improved FILE.yaml`: the arm file plus the fitted effects, readable by simulate and diagnose."""
from __future__ import annotations

from pathlib import Path

import yaml

from flexarm.comments import comment_safe
from flexarm.diagnose.diagnosis import Result
from flexarm.vocabulary import Place


def write_improved(arm, res: Result, path, tentative: bool = False) -> None:
    """The arm file plus the fitted effects, readable by `simulate` and `diagnose`.

    Tentative findings (evidence below "strong") only when asked: each is a repair the data
    merely lean towards."""
    try:
        data = yaml.safe_load(arm.source_bytes.decode("utf-8")) if arm.source_bytes else {}
    except yaml.YAMLError:
        data = {}
    effects = list(data.get("effects") or [])
    for f in res.findings:
        if f.get("tentative") and not tentative:
            continue
        if "quantity" in f:      # a term: its expression is the model (arm-file spec, Terms)
            effects.append({"effect": f["effect"], **Place.of(f).as_dict(),
                            "quantity": f["quantity"], "expression": f["expression"],
                            "depends_on": list(f["depends_on"]), "interpretation": f["interpretation"],
                            "note": f"fitted by flexarm diagnose on {Path(res.search.model.rec.path).name}"})
            continue
        e = {"effect": f["effect"], **Place.of(f).as_dict(),
             "value": float(f"{f['value']:.6g}"), "unit": f["unit"], "stderr": float(f"{f['stderr']:.3g}"),
             "note": f"fitted by flexarm diagnose on {Path(res.search.model.rec.path).name}"
                     + (f" (tentative: {f['strength']} evidence only)" if f["tentative"] else "")}
        effects.append(e)
    data["effects"] = effects
    head = (f"# {arm.name} with the effects diagnosed from {comment_safe(Path(res.search.model.rec.path).name)}\n"
            f"# (written by flexarm diagnose; the effects' physics is in flexarm.sim.plant)\n")
    Path(path).write_text(head + yaml.safe_dump(data, sort_keys=False))
