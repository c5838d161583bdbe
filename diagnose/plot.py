"""`--plot FILE.png`: residuals before and after against the variable that explains them."""
from __future__ import annotations

import re

import numpy as np

from flexarm.diagnose.result import Diagnosis
from flexarm.sim.figures import save


def axis_label(var: str, units: dict) -> str:
    """A variable with its unit, as the recording and the arm file give them: `q1 [deg]`."""
    L, F = units.get("length", ""), units.get("force", "")
    if re.fullmatch(r"q\d+(_cmd)?|link \d+ angle", var):
        unit = "deg"
    elif re.fullmatch(r"eps\d+_\d", var):
        unit = "microstrain"
    elif re.fullmatch(r"tau_?\d+", var):
        unit = f"{F}*{L}" if F and L else ""
    elif var == "payload":
        unit = F
    elif var == "reach" or var.startswith("shear integral"):
        unit = L if var == "reach" else (f"{F}*{L}" if F and L else "")
    else:
        unit = ""                          # sample (an order), or a recording's own column
    return f"{var} [{unit}]" if unit else var


def _without_evidence(ax, f) -> None:
    """A named effect the search beyond the vocabulary chose beside its terms took no step of its
    own, so it has no before/after of its own to draw: its panel says so."""
    ax.text(0.5, 0.5, f"{f.evidence}:\nno per-pose evidence of its own", ha="center", va="center",
            transform=ax.transAxes, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(f"{f.effect} {f.place.words()}: {f.value:.3g} {f.unit}", fontsize=9)


def plot(res: Diagnosis, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    evid = res.evidence
    n = max(1, len(evid))
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4.2), squeeze=False)
    if not evid:
        ax = axes[0, 0]
        d = max(res.located, key=lambda d: abs(d["z"]))
        var = d["x"] if d["follows"] else np.arange(d["residual"].size)
        ax.plot(var, d["residual"], ".", color="0.4")
        ax.set_xlabel(axis_label(d["follows"], res.units) if d["follows"] else "pose")
        ax.set_ylabel(f"{d['coordinate']} residual")
        ax.set_title("no finding: largest residual coordinate")
    for ax, ev, f in zip(axes[0], evid, res.findings):
        if ev is None:
            _without_evidence(ax, f)
            continue
        ok = ev["ok"]
        ax.plot(ev["x"][ok], ev["before"][ok], "o", ms=4, color="tab:red", alpha=0.7, label="before")
        ax.plot(ev["x"][ok], ev["after"][ok], "o", ms=4, color="tab:blue", alpha=0.7, label="after")
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_xlabel(axis_label(ev["variable"], res.units))
        ax.set_ylabel(f"{ev['shown_as']} [{ev['unit']}]")
        ax.set_title(f"{f.effect} {f.place.words()}: {f.value:.3g} {f.unit}", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, path, 110)
    plt.close(fig)
