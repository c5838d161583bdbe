"""`flexarm identify LOADINGS.csv [--json] [--offset]`: least-squares Z1..Z6 from calibration loadings."""
from __future__ import annotations

import math

from flexarm import jsonout
from flexarm.derive.identify import REQUIRED, Z_NAMES, Fit, Loadings, fit, read_loadings


def add_arguments(p):
    p.add_argument("loadings", help="CSV with columns " + ", ".join(REQUIRED) + " [, theta_deg]")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    p.add_argument("--offset", action="store_true",
                   help="also fit a constant offset of each deflection measurement")


def _finite_or_none(x):
    return None if x is None or not math.isfinite(x) else x


def as_dict(ld: Loadings, f: Fit) -> dict:
    out = {
        "Z": f.Z,
        "stderr": f.stderr,
        "residuals": [{"load": i, "dLt": float(r[0]), "dtheta": float(r[1])} for i, r in zip(ld.ids, f.residuals)],
        "condition": _finite_or_none(f.condition),
        "condition_unscaled": _finite_or_none(f.condition_unscaled),
        "rank": f.rank,
        "dof": f.dof,
        "undetermined": list(f.undetermined),
        "ties": list(f.ties),
        "notes": list(f.notes),
    }
    if f.offset is not None:
        out["offset"] = {"dLt": f.offset[0], "dtheta": f.offset[1]}
        out["offset_stderr"] = {"dLt": f.offset_stderr[0], "dtheta": f.offset_stderr[1]}
    return out


def run(args) -> int:
    ld = read_loadings(args.loadings)
    f = fit(ld, offset=args.offset)
    if args.json:
        jsonout.emit(as_dict(ld, f), str(args.loadings))
        return 0
    print(f"{len(ld.ids)} loading(s) from {args.loadings}; rank {f.rank}, {f.dof} residual dof, "
          f"condition {f.condition:.4g} (column-scaled), {f.condition_unscaled:.4g} (raw)")
    for name, z, se in zip(Z_NAMES, f.Z, f.stderr):
        zs = "not determined" if z is None else f"{z:.6g}"
        ses = "" if z is None else ("  (stderr undefined)" if se is None else f"  +- {se:.3g}")
        print(f"  {name} = {zs}{ses}")
    if f.offset is not None:
        for name, v in zip(("dLt offset", "dtheta offset"), f.offset):
            print(f"  {name} = {'not determined' if v is None else f'{v:.6g}'}")
    print("  residuals (measured - fitted):")
    for i, r in zip(ld.ids, f.residuals):
        print(f"    load {i}: dLt {r[0]:+.4g}, dtheta {r[1]:+.4g}")
    for t in f.ties:
        print(f"  tie: {t}")
    for n in f.notes:
        print(f"  note: {n}")
    return 0
