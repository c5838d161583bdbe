"""`--plot FILE.png`: residuals before and after against the variable that explains them."""
from __future__ import annotations

import numpy as np

from flexarm.diagnose.diagnosis import Result
from flexarm.sim.figures import save
from flexarm.vocabulary import Place


def plot(res: Result, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    evid = res.evidence
    n = max(1, len(evid))
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4.2), squeeze=False)
    if not evid:
        ax = axes[0, 0]
        d = max(res.located, key=lambda d: abs(d["z"]))
        var = res.search.model.variables()[d["follows"]] if d["follows"] else np.arange(res.search.model.rec.n)
        r = res.search.nominal.blocks[d["block"]]
        k = [x["coordinate"] for x in res.located if x["block"] == d["block"]].index(d["coordinate"])
        ax.plot(var, r[:, k], ".", color="0.4")
        ax.set_xlabel(d["follows"])
        ax.set_ylabel(f"{d['coordinate']} residual")
        ax.set_title("no finding: largest residual coordinate")
    for ax, ev, f in zip(axes[0], evid, res.findings):
        ok = ev["ok"]
        ax.plot(ev["x"][ok], ev["before"][ok], "o", ms=4, color="tab:red", alpha=0.7, label="before")
        ax.plot(ev["x"][ok], ev["after"][ok], "o", ms=4, color="tab:blue", alpha=0.7, label="after")
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_xlabel(ev["variable"])
        ax.set_ylabel(f"{ev['shown_as']} [{ev['unit']}]")
        where = Place.of(f).words()
        ax.set_title(f"{f['effect']} {where}: {f['value']:.3g} {f['unit']}", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, path, 110)
    plt.close(fig)
