"""`flexarm simulate ARM.yaml --target X Y [PHI] ...`: rigid vs compensated poses on the plant.

Point mode (default): per target the pose the rigid-body command reaches on the flexible plant
and the one the compensation loop reaches, with joint commands and iterations. Path mode: the
targets are the corners of a straight-line path at uniform speed (thesis Fig. 16).

The controller is the one `Controller.from_generated(name)` builds: generated/<name>/params.py
when it was derived from this arm file (its sha256), else the same numbers made in memory by the
code that writes params.py (experiment.params_for); the kinematics need a generated arm with
the same link lengths.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from flexarm import jsonout, outpaths
from flexarm import tolerances as tol
from flexarm.conventions import PLANT_STATICS
from flexarm.errors import InputError
from flexarm.numbers import option_float, option_int, parse_decimal
from flexarm.runtime.kinematics import Unreachable


def add_arguments(p):
    p.add_argument("arm", help="arm file (YAML), or a shipped arm's name (flexarm arms)")
    p.add_argument("--target", nargs="+", action="append", type=option_float, metavar="X Y [PHI]",
                   required=True, help="target position (and orientation in deg for 3+ links); repeatable")
    p.add_argument("--payload", type=option_float, default=None, help="payload at the end-effector (default: the arm file's)")
    p.add_argument("--branch", type=option_int, choices=(1, -1), default=-1, help="IK branch (-1: q2 < 0, as in the thesis)")
    p.add_argument("--mode", choices=("point", "path"), default="point")
    p.add_argument("--steps", type=option_int, default=20, help="path mode: path points per segment")
    p.add_argument("--duration", type=option_float, default=20.0, help="path mode: seconds per segment")
    p.add_argument("--statics", choices=PLANT_STATICS, default=None,
                   help="the plant's statics (default: the arm file's, else linear): second-order makes each link an elastica")
    p.add_argument("--predictive", action="store_true", help="predict the deflections at the commanded configuration")
    p.add_argument("--input", action="append", default=[], metavar="NAME=VALUE",
                   help="value of a recording column the arm file's terms use (e.g. temperature=31.5), for the "
                        "plant and the controller; sample=N sets the recording order a drift term sees (default 1)")
    p.add_argument("--tolerance", type=option_float, default=None,
                   help="the loop's pose tolerance in the arm's length unit (default: the arm file's "
                        "controller.tolerance, else 1e-6 of the reach)")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p.add_argument("--plot", metavar="FILE.png", help="draw the result")


def _targets(args, n_links):
    if len(args.target) > tol.MAX_TARGETS:
        raise InputError(f"--target: at most {tol.MAX_TARGETS} targets, got {len(args.target)}")
    out = []
    for k, t in enumerate(args.target, start=1):
        want = "X Y PHI" if n_links >= 3 else "X Y"
        if len(t) not in (2, 3) or (n_links < 3 and len(t) == 3 and t[2] != 0):
            raise InputError(f"--target #{k}: expected {want}, got {len(t)} numbers")
        if not all(math.isfinite(v) for v in t):
            raise InputError(f"--target #{k}: values must be finite, got {t}")
        x, y = t[0], t[1]
        phi = math.radians(t[2]) if len(t) == 3 else 0.0
        out.append((x, y, phi))
    return out


def run(args) -> int:
    from flexarm import arms as shipped
    shipped.read(args.arm)                 # a missing file is said before SymPy is imported
    from flexarm.derive.armfile import load_arm

    arm = load_arm(args.arm).with_statics(args.statics)
    from flexarm.sim.plant import check_term_columns
    inputs = _inputs(args.input)
    check_term_columns(arm.terms, set(inputs), "the simulation (give it with --input NAME=VALUE)", args.arm)
    if args.payload is not None and not (math.isfinite(args.payload) and args.payload >= 0):
        raise InputError(f"--payload: must be a finite number >= 0, got {args.payload}")
    if not 1 <= args.steps <= tol.MAX_PATH_STEPS:
        raise InputError(f"--steps: must be between 1 and {tol.MAX_PATH_STEPS}, got {args.steps}")
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise InputError(f"--duration: must be a finite number of seconds > 0, got {args.duration}")
    targets = _targets(args, len(arm.links))
    if args.mode == "path" and args.steps * max(1, len(targets) - 1) > tol.MAX_PATH_POINTS:
        raise InputError(f"--steps {args.steps} times {len(targets) - 1} segment(s) of --target: at most "
                         f"{tol.MAX_PATH_POINTS} path points in all")
    reach = sum(arm.lengths)
    if args.tolerance is not None and not (math.isfinite(args.tolerance) and 0 < args.tolerance < reach):
        raise InputError(f"--tolerance: must be a length above 0 and below the arm's reach ({reach:g}), "
                         f"got {args.tolerance}")
    for i, link in enumerate(arm.links):       # the loop turns two strains per link into deflections
        if not link.gauges and link.Z is None:
            raise InputError(f"{args.arm}: links[{i}].gauges: missing: the compensation loop reads "
                             "two strain gauges per link (or identified Z constants)")
    if args.plot:
        outpaths.check_file("--plot", args.plot, suffixes=outpaths.PLOT_SUFFIXES, inputs=(args.arm,))
    # Out-of-range input (a payload of 1e300) overflows inside the plant: the results are then
    # not finite and refused (jsonout), which says more than numpy's warnings would.
    with np.errstate(all="ignore"):
        return _run(args, arm, targets, inputs)


def _inputs(items) -> dict:
    out = {}
    for k, item in enumerate(items, start=1):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name.isidentifier():
            raise InputError(f"--input #{k}: expected NAME=VALUE, got {item!r}")
        try:
            v = parse_decimal(value.strip())
        except ValueError:
            raise InputError(f"--input {name}: expected a plain decimal number, got {value!r}") from None
        if not math.isfinite(v):
            raise InputError(f"--input {name}: must be finite, got {value!r}")
        if name in out:
            raise InputError(f"--input {name}: given twice")
        out[name] = v
    return out


def _run(args, arm, targets, inputs) -> int:
    from flexarm.sim import experiment as ex
    try:
        setup = ex.Setup.of(arm, branch=args.branch, inputs=inputs)
    except ModuleNotFoundError as exc:
        raise InputError(f"{args.arm}: {exc}") from None
    payload = arm.payload if args.payload is None else args.payload
    # Said before the numbers: what of the arm file the controller cannot compensate (the
    # compensated error shows it); on stderr, so that --json stays one document.
    for what in setup.not_modelled():
        print(f"note: the controller does not model {what}; the compensated error shows it", file=sys.stderr)
    if args.mode == "path":
        return _path(args, setup, targets, payload)
    results = []
    for k, t in enumerate(targets, start=1):
        try:
            results.append(ex.point_to_point(setup, t, payload, predictive=args.predictive, **_tolerance(args)))
        except Unreachable:
            raise InputError(f"--target #{k} ({t[0]:g}, {t[1]:g}): outside the workspace of {arm.name}") from None
    data = [r.as_dict() for r in results]
    jsonout.check_finite(data, f"{args.arm} (payload {payload:g})")
    if args.plot:
        from flexarm.sim.figures import arm_figure
        outpaths.write_file("--plot", args.plot, lambda p: arm_figure(
            setup.plant, results, payload, p, title=f"{arm.name}, payload {payload:g}"))
    if args.json:
        jsonout.emit(data[0] if len(data) == 1 else data, args.arm)
    else:
        digits = decimals(sum(arm.lengths))
        for r in results:
            _print_point(r, setup.kin.orientation, digits, _unit(arm))
    return 0 if all(r.status.name == "CONVERGED" for r in results) else 1


def decimals(reach: float) -> int:
    """Decimals that resolve PRINT_REL of the reach: 4 for feng3 (55 in), 5 for 1.85 m, 2 for 1850 mm."""
    return max(0, math.ceil(-math.log10(tol.PRINT_REL * reach)))


def _unit(arm) -> str:
    return arm.units.get("length", "")


def _tolerance(args) -> dict:
    return {} if args.tolerance is None else {"tolerance": args.tolerance}


def _print_point(r, orientation, digits, unit):
    d = r.as_dict()
    w = digits + 6
    ph = (lambda v: f" phi {v:8.3f} deg") if orientation else (lambda v: "")
    t, a, c = d["target"], d["rigid"], d["compensated"]
    reach = r.reach
    print(f"target      x {t[0]:{w}.{digits}f}  y {t[1]:{w}.{digits}f}" + ph(t[2]))
    print(f"rigid       x {a['x']:{w}.{digits}f}  y {a['y']:{w}.{digits}f}" + ph(a["phi_deg"]) +
          "   q_deg " + " ".join(f"{v:8.3f}" for v in a["q_deg"]) +
          f"   error {r.rigid_error:.2e} {unit} ({r.rigid_error / reach:.1e} of the reach)".replace("  (", " ("))
    print(f"compensated x {c['x']:{w}.{digits}f}  y {c['y']:{w}.{digits}f}" + ph(c["phi_deg"]) +
          "   q_deg " + " ".join(f"{v:8.3f}" for v in c["q_deg"]) +
          f"   iterations {c['iterations']}  {c['status']}: " + _errors(r, c, unit, reach))


def _errors(r, c, unit, reach) -> str:
    """What the controller believes (its last pose error, from its own model of the strains) and
    what the plant shows: they differ where the plant's statics are not the controller's."""
    believed = r.history[-1].error if r.history else float("nan")
    return (f"the controller's pose error {believed:.2e}, the plant's {c['error']:.2e} {unit} "
            f"({c['error'] / reach:.1e} of the reach)").replace(" (", " (", 1).replace("  (", " (")


def _path(args, setup, targets, payload):
    from flexarm.sim import experiment as ex
    if len(targets) < 2:
        raise InputError("--mode path needs at least two --target corners")
    parts = []
    try:
        for a, b in zip(targets[:-1], targets[1:]):
            parts.append(ex.path(setup, a, b, args.duration, args.steps, payload, args.predictive,
                                 tolerance=args.tolerance))
    except Unreachable:
        raise InputError("--mode path: the path leaves the workspace") from None
    res = _join(parts, args.duration)
    deg = np.degrees
    rows = {"t": res.t.tolist(), "target": _poses(res.targets), "rigid_arm": _poses(res.rigid_arm),
            "flexible": _poses(res.flexible), "compensated": _poses(res.compensated),
            "iterations": res.iterations.tolist(), "status": [s.name.lower() for s in res.status]}
    jsonout.check_finite(rows, args.arm)
    if args.plot:
        from flexarm.sim.figures import path_figure
        outpaths.write_file("--plot", args.plot, lambda p: path_figure(
            res, p, title=f"{setup.arm.name}: path mode, payload {payload:g}"))
    if args.json:
        jsonout.emit(rows, args.arm)
    else:
        dg = decimals(sum(setup.arm.lengths))
        w = dg + 6
        print(f"{'t':>6} {'x_des':>{w}} {'y_des':>{w}} {'phi_des':>8} | {'x_flex':>{w}} {'y_flex':>{w}} {'phi_flex':>8} | "
              f"{'x_comp':>{w}} {'y_comp':>{w}} {'phi_comp':>8} | it")
        for k in range(len(res.t)):
            a, f, c = res.targets[k], res.flexible[k], res.compensated[k]
            print(f"{res.t[k]:6.2f} {a[0]:{w}.{dg}f} {a[1]:{w}.{dg}f} {deg(a[2]):8.3f} | {f[0]:{w}.{dg}f} {f[1]:{w}.{dg}f} "
                  f"{deg(f[2]):8.3f} | {c[0]:{w}.{dg}f} {c[1]:{w}.{dg}f} {deg(c[2]):8.3f} | {res.iterations[k]}")
    return 0 if all(s.name == "CONVERGED" for s in res.status) else 1


def _poses(a):
    return [[float(p[0]), float(p[1]), float(np.degrees(p[2]))] for p in a]


def _join(parts, duration):
    from flexarm.sim.experiment import PathResult
    if len(parts) == 1:
        return parts[0]
    keep = [slice(None)] + [slice(1, None)] * (len(parts) - 1)
    cat = lambda f: np.concatenate([getattr(p, f)[s] for p, s in zip(parts, keep)])
    t = np.concatenate([p.t[s] + k * duration for k, (p, s) in enumerate(zip(parts, keep))])
    status = [x for p, s in zip(parts, keep) for x in p.status[s]]
    return PathResult(t, cat("targets"), cat("rigid_arm"), cat("flexible"), cat("compensated"),
                      cat("iterations"), status)
