"""`--improved FILE.yaml`: the arm file plus the fitted effects, readable by simulate and diagnose."""
from __future__ import annotations

from pathlib import Path

import yaml

from flexarm.diagnose.diagnosis import Result


def write_improved(arm, res: Result, path) -> None:
    """The arm file plus the fitted effects, readable by `simulate` and `diagnose`."""
    try:
        data = yaml.safe_load(arm.source_bytes.decode("utf-8")) if arm.source_bytes else {}
    except yaml.YAMLError:
        data = {}
    effects = list(data.get("effects") or [])
    for f in res.findings:
        e = {"effect": f["effect"], **{k: f[k] for k in ("joint", "link", "gauge") if k in f},
             "value": float(f"{f['value']:.6g}"), "unit": f["unit"], "stderr": float(f"{f['stderr']:.3g}"),
             "note": f"fitted by flexarm diagnose on {Path(res.search.model.rec.path).name}"}
        effects.append(e)
    data["effects"] = effects
    head = (f"# {arm.name} with the effects diagnosed from {Path(res.search.model.rec.path).name}\n"
            f"# (written by flexarm diagnose; the effects' physics is in flexarm.sim.plant)\n")
    Path(path).write_text(head + yaml.safe_dump(data, sort_keys=False))
