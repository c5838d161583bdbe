"""Plots of the simulations: Fig. 16 (path mode) and the arm drawn at its poses."""
from __future__ import annotations

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save(fig, out, dpi):
    """fig written to out. PostScript (.eps, .ps) has no transparency: matplotlib renders the
    grid's alpha opaque and says so on stderr, a note about a file the user asked for that
    changes nothing of its content; that one note is not passed on."""
    import logging
    log = logging.getLogger("matplotlib.backends.backend_ps")     # it logs that note
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        fig.savefig(out, dpi=dpi)
    finally:
        log.setLevel(level)


def path_figure(res, out, title="Path mode: straight line at uniform speed"):
    """x, y, phi against time for the rigid arm, the flexible arm without and with
    compensation (thesis Fig. 16)."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7, 9), sharex=True)
    series = (("Rigid manipulator", res.rigid_arm, dict(color="k", marker="o", ms=3, lw=1)),
              ("Flexible without compensation", res.flexible, dict(color="tab:red", marker="^", ms=3, lw=1)),
              ("Flexible with compensation", res.compensated, dict(color="tab:blue", ls="--", lw=1.5)))
    labels = ("X (in)", "Y (in)", "Orientation (deg)")
    for k, ax in enumerate(axes):
        for name, data, style in series:
            v = np.degrees(data[:, k]) if k == 2 else data[:, k]
            ax.plot(res.t, v, label=name, **style)
        ax.set_ylabel(labels[k])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("Time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    save(fig, out, 120)
    plt.close(fig)


def arm_figure(plant, results, payload, out, title="Rigid command vs compensated"):
    """The deflected arm under the rigid and the compensated command, for each target."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 6))
    for k, r in enumerate(results):
        for q, style, name in ((r.rigid_q, dict(color="tab:red", lw=1), "rigid command"),
                               (r.q, dict(color="tab:blue", lw=2), "compensated")):
            pts = plant.solve(q, payload).points
            ax.plot(pts[:, 0], pts[:, 1], marker="o", ms=3, label=name if k == 0 else None, **style)
        ax.plot(r.target[0], r.target[1], "k+", ms=12, label="target" if k == 0 else None)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    save(fig, out, 120)
    plt.close(fig)


def motion_figure(t, q, poses, target, out, title):
    """Joint angles along the cubic moves and the end-effector the plant reaches meanwhile."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for j in range(q.shape[1]):
        axes[0].plot(t, np.degrees(q[:, j]), label=f"joint {j + 1}")
    axes[0].set_ylabel("joint angle (deg)")
    axes[0].legend(fontsize=8)
    for k, name in enumerate("xy"):
        axes[1].plot(t, poses[:, k] - target[k], label=f"{name} - {name}_target")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].set_ylabel("end-effector error (in)")
    axes[1].set_xlabel("Time (s)")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    save(fig, out, 120)
    plt.close(fig)
