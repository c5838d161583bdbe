"""`flexarm demo` (`make demo`): Tables X and XI beside the thesis' printed values, Fig. 16
(path mode) as a PNG, and the two-link experiment (Tables XVII-XX) on the assumed
arms/feng2_sim.yaml. Reads only what the package ships, so it runs from any folder.

    flexarm demo --out build/demo [--statics linear|second-order]

`--statics` picks the plant's statics for the whole demo (default linear: the thesis' model) and
the controller that goes with it: with `second-order` the second-order controller
(flexarm.runtime.second_order, docs/adr/0012), whose final pose error the tables print; a
section beside them shows what the linear Z constants and rigid-length chords leave on that
plant, under either statics.
"""
from __future__ import annotations

import csv
import json
import math
import pathlib
import sys

import numpy as np

from flexarm.arms import HERE as ARMS
from flexarm.data import THESIS_TABLES
from flexarm.conventions import PLANT_STATICS

TABLES = THESIS_TABLES
FIG16_PATH = ((20.0, 10.0, 0.0), (40.0, 20.0, 0.0))    # our choice: the thesis does not give it
FIG16_SECONDS, FIG16_STEPS, FIG16_PAYLOAD = 20.0, 40, 10.0


def _rows(name):
    with open(TABLES / name, newline="") as fh:
        return list(csv.DictReader(fh))


def tables_x_xi(out, statics="linear"):
    from flexarm.derive.armfile import load_arm
    from flexarm.sim.experiment import Setup, point_to_point
    setup = Setup.of(load_arm(ARMS / "feng3.yaml").with_statics(statics), branch=-1)
    lines, data = [], []
    lines.append("Tables X and XI: 3-link Al arm of Table IX, own weight, branch q2 < 0 "
                 f"(thesis value / this simulation), {statics} plant"
                 + (", second-order controller (link statics from the strains, docs/adr/0012)"
                    if statics == "second-order" else ""))
    head = (f"{'P':>3} {'pt':>2} | {'x uncomp':>15} {'y uncomp':>15} {'phi uncomp':>15} | "
            f"{'x comp':>13} {'y comp':>13} {'phi comp':>13} | it  it_pred | final error")
    lines.append(head)
    for r in _rows("table10_11_simulation_point_to_point.csv"):
        P = float(r["payload_lbf"])
        target = (float(r["desired_x"]), float(r["desired_y"]), math.radians(float(r["desired_phi_deg"])))
        res = point_to_point(setup, target, P)
        # the predictive variant models linear statics only: no second-order one to compare
        pred = point_to_point(setup, target, P, predictive=True) if statics == "linear" else None
        it_pred = f"{pred.iterations:2d}" if pred else " -"
        u, c = res.rigid_pose, res.pose
        f = lambda th, v: f"{float(th):6.2f} / {v:6.2f}"
        lines.append(f"{P:3.0f} {r['point']:>2} | {f(r['uncompensated_x'], u[0]):>15} {f(r['uncompensated_y'], u[1]):>15} "
                     f"{f(r['uncompensated_phi_deg'], math.degrees(u[2])):>15} | "
                     f"{f(r['compensated_x'], c[0]):>13} {f(r['compensated_y'], c[1]):>13} "
                     f"{f(r['compensated_phi_deg'], math.degrees(c[2]) + 0.0):>13} | {res.iterations:2d}  {it_pred}"
                     f"      | {res.error:.1e}")
        d = res.as_dict()
        d.update(payload=P, point=int(r["point"]), thesis=r, controller=statics,
                 predictive_iterations=pred.iterations if pred else None,
                 predictive_error=pred.error if pred else None)
        data.append(d)
    ctl = setup.controller(False)
    lines.append("it: commands of the Fig. 13 loop after the rigid one, to eq. (5.1) with the orientation "
                 f"as its arc at the reach, <= {ctl.tolerance:.1e} ({ctl.tolerance / ctl.reach:.0e} of the reach); "
                 "it_pred: the predictive variant on the same targets"
                 + (" (it models linear statics only: -)" if statics != "linear" else "")
                 + "; final error: eq. (5.1) of "
                 "the pose the plant reaches")
    lines += linear_z_cost(setup, rows=_rows("table10_11_simulation_point_to_point.csv"))
    return lines, data, setup


def linear_z_cost(setup, rows):
    """The compensation on a second-order plant with the linear Z constants and rigid-length
    kinematics: its final pose error, split into the bent chords' foreshortening (which the
    generated kinematics do not carry) and the error of the Z constants' deflections."""
    from flexarm.runtime.controller import deflections
    from flexarm.sim.experiment import point_to_point
    plant = setup.plant.with_statics("second-order")
    so = type(setup)(setup.arm, plant, setup.kin, setup.params, setup.branch)
    worst = {}
    for r in rows:
        P = float(r["payload_lbf"])
        target = (float(r["desired_x"]), float(r["desired_y"]), math.radians(float(r["desired_phi_deg"])))
        res = point_to_point(so, target, P, controller=so.controller(statics="linear"))
        st = plant.solve(res.q, P)
        sec = point_to_point(so, target, P, controller=so.controller(statics="second-order"))
        rigid_len = setup.kin.fk(st.q_true, st.D, st.dth)          # the true deflections, chords of length L
        believed = setup.kin.fk(res.q, *deflections(setup.Z, st.strains, res.q, setup.arm.gravity))
        w = worst.setdefault(P, [0.0, 0.0, 0.0, 0, 0.0, 0])
        w[0] = max(w[0], res.error)
        w[1] = max(w[1], math.hypot(*(st.pose[:2] - rigid_len[:2])))
        w[2] = max(w[2], math.hypot(*(rigid_len[:2] - believed[:2])))
        w[3] = max(w[3], res.iterations)
        w[4] = max(w[4], sec.error)
        w[5] = max(w[5], sec.iterations)
    out = ["Second-order plant, controller with the linear Z and rigid-length kinematics (largest over "
           "the points): final pose error (eq. 5.1) / foreshortened chords / Z deflection error; "
           "then the second-order controller's final pose error"]
    for P, (e, ch, z, it, e2, it2) in sorted(worst.items()):
        out.append(f"  P {P:3.0f} lbf: {e:.1e} / {ch:.1e} in / {z:.1e} in  (up to {it} iterations); "
                   f"second-order controller {e2:.1e} (up to {it2} iterations)")
    return out


EFFECTS_ARM = "feng3_effects.yaml"       # feng3 with every effect the kinematics carry, and terms
EFFECTS_INPUTS = {"temperature": 30.0}   # the value of its column term's recording column


def effects_arm(rows, statics="linear"):
    """An arm file with effects (arms/feng3_effects.yaml) on its own plant, compensated by the
    nominal feng3 controller and by the controller derived from the file itself (what simulate
    uses): the effects the controller models go, what it cannot model it says, and it stays."""
    import dataclasses
    from flexarm.derive.armfile import load_arm
    from flexarm.sim.experiment import Setup, point_to_point
    arm = load_arm(ARMS / EFFECTS_ARM).with_statics(statics)
    own = Setup.of(arm, inputs=EFFECTS_INPUTS)
    nominal = dataclasses.replace(Setup.of(load_arm(ARMS / "feng3.yaml").with_statics(statics)), plant=own.plant,
                                  inputs=EFFECTS_INPUTS)
    given = ", ".join(f"{k} {v:g}" for k, v in EFFECTS_INPUTS.items())
    lines = [f"Arm file with effects ({EFFECTS_ARM}: {len(arm.effects)} named effects, {len(arm.terms)} terms; "
             f"{given}): final pose error (eq. 5.1) on its plant, controller of feng3 / of its own derivation"]
    for what in own.not_modelled():
        lines.append(f"  the controller does not model {what}; its own column shows it (sample 1 here)")
    data = []
    for r in rows:
        P = float(r["payload_lbf"])
        target = (float(r["desired_x"]), float(r["desired_y"]), math.radians(float(r["desired_phi_deg"])))
        a, b = point_to_point(nominal, target, P), point_to_point(own, target, P)
        lines.append(f"  P {P:3.0f} pt {r['point']:>2}: {a.error:.1e} / {b.error:.1e}  ({b.iterations} iterations, "
                     f"{b.status.name.lower()})")
        data.append({"payload": P, "point": int(r["point"]), "nominal_error": a.error, "own_error": b.error,
                     "own_status": b.status.name.lower()})
    return lines, data


def figure_16(setup, out):
    from flexarm.sim.experiment import path
    from flexarm.sim.figures import path_figure
    res = path(setup, FIG16_PATH[0], FIG16_PATH[1], FIG16_SECONDS, FIG16_STEPS, FIG16_PAYLOAD)
    png = out / "fig16_path_mode.png"
    _written(png, path_figure, res, title=f"Fig. 16: path mode, {FIG16_PATH[0][:2]} -> {FIG16_PATH[1][:2]}, "
                                f"{FIG16_PAYLOAD:g} lbf payload")
    lines = [f"Fig. 16 ({png}): straight line {FIG16_PATH[0][:2]} -> {FIG16_PATH[1][:2]} in "
             f"{FIG16_SECONDS:g} s, {FIG16_STEPS} steps; compensated commands per path point: "
             f"{sorted(set(res.iterations.tolist()))} (the rigid arm needs 1); largest pose error "
             f"flexible {np.max(np.hypot(*(res.flexible - res.targets)[:, :2].T)):.3f} in, compensated "
             f"{np.max(np.hypot(*(res.compensated - res.targets)[:, :2].T)):.2e} in"]
    return lines, png


def two_link(out, statics="linear"):
    from flexarm.derive.armfile import load_arm
    from flexarm.sim.experiment import Setup, point_to_point
    arm_path = ARMS / "feng2_sim.yaml"
    arm = load_arm(arm_path).with_statics(statics)
    setup = Setup.of(arm, branch=-1)
    assumptions = [ln[2:] for ln in arm_path.read_text().splitlines() if ln.startswith("#")]
    lines = ["Two-link experiment (Tables XVII-XX) on arms/feng2_sim.yaml, payload "
             f"{arm.payload:g} lbf. Assumptions:"] + ["  " + a for a in assumptions]
    lines.append(f"{'pt':>2} {'algorithm':>11} | {'x thesis':>8} {'x sim':>7} {'y thesis':>8} {'y sim':>7} | "
                 f"{'th1 thesis':>10} {'th1 sim':>7} {'th2 thesis':>10} {'th2 sim':>7} | it")
    by = {}
    for r in _rows("table17_20_experiment_two_link.csv"):
        by.setdefault(r["point"], {})[r["algorithm"]] = r
    data = []
    for pt, algs in sorted(by.items()):
        r = algs["rigid"]
        res = point_to_point(setup, (float(r["desired_x"]), float(r["desired_y"])), arm.payload)
        for alg, pose, q, it in (("rigid", res.rigid_pose, res.rigid_q, 0),
                                 ("compensated", res.pose, res.q, res.iterations)):
            t = algs[alg]
            qd = np.degrees(q)
            lines.append(f"{pt:>2} {alg:>11} | {float(t['measured_x']):8.2f} {pose[0]:7.2f} "
                         f"{float(t['measured_y']):8.2f} {pose[1]:7.2f} | {float(t['theta1_deg']):10.2f} "
                         f"{qd[0]:7.2f} {float(t['theta2_deg']):10.2f} {qd[1]:7.2f} | {it}")
        data.append(dict(res.as_dict(), point=int(pt), thesis=algs))
    lines.append("x, y thesis: measured by the X-Y system (its calibration errors included); sim: the plant")
    lines += _thesis_z(setup, by)
    lines += _two_link_motion(setup, arm, by["1"]["rigid"], out)
    return lines, data


def _thesis_z(setup, by):
    """The same plant, but the controller uses Tables XII-XIII's identified Z (arms/feng2.yaml)
    instead of the Z of the assumed geometry: what a Z mismatch leaves after compensation."""
    from flexarm.derive.armfile import load_arm
    from flexarm.sim.experiment import Setup, params_for, point_to_point
    thesis = params_for(load_arm(ARMS / "feng2.yaml"))     # generated/feng2/params.py
    other = Setup(setup.arm, setup.plant, setup.kin, thesis, setup.branch)
    out = ["Controller with the thesis' Z (Tables XII-XIII) on the same plant:"]
    for pt, algs in sorted(by.items()):
        r = algs["rigid"]
        res = point_to_point(other, (float(r["desired_x"]), float(r["desired_y"])), setup.arm.payload,
                             controller=other.controller(statics="linear"))   # identified Z: linear only
        out.append(f"{pt:>2} compensated x {res.pose[0]:6.2f} y {res.pose[1]:6.2f}  th1 {np.degrees(res.q[0]):6.2f} "
                   f"th2 {np.degrees(res.q[1]):6.2f}  iterations {res.iterations} ({res.status.name.lower()})")
    return out


def _two_link_motion(setup, arm, row, out):
    """Point 1 driven as in VI.5: from rest, cubic joint moves at 5 deg/s on average to the
    rigid command, then to each compensated command; 100 Hz samples, quasi-static plant."""
    from flexarm.sim.experiment import joint_motion, point_to_point
    from flexarm.sim.figures import motion_figure
    target = (float(row["desired_x"]), float(row["desired_y"]), 0.0)
    res = point_to_point(setup, target, arm.payload)
    cmds = [np.zeros(setup.kin.n), res.rigid_q] + [s.q_cmd for s in res.history if s.status.name == "MOVE"]
    t, q = joint_motion(cmds, math.radians(5.0), 100.0)
    poses = setup.plant.solve(q, arm.payload).pose
    png = out / "two_link_motion.png"
    _written(png, motion_figure, t, q, poses, target, title=f"Two-link point 1: cubic joint moves (eqs. 6.5-6.10), "
                                          f"rest -> rigid -> compensated")
    err = np.hypot(*(poses[-1, :2] - np.array(target[:2])))
    return [f"Motion of point 1 ({png}): {len(cmds) - 1} cubic moves in {t[-1]:.1f} s (5 deg/s average, "
            f"100 Hz); end-effector error after the rigid move {np.hypot(*(res.rigid_pose[:2] - target[:2])):.3f} in, "
            f"at the end {err:.1e} in"]


OUTPUTS = ("tables.txt", "tables.json", "fig16_path_mode.png", "two_link_motion.png")


def _written(png, figure, *args, **kw):
    """A figure written whole under a temporary name (a link in --out is replaced, never followed)."""
    from flexarm import outpaths
    outpaths.write_file("--out", png, lambda p: figure(*args, p, **kw))


def add_arguments(ap):
    ap.add_argument("--out", default="build/demo", help="folder for tables.txt, tables.json and the figures")
    ap.add_argument("--statics", choices=PLANT_STATICS, default="linear",
                    help="the plant's statics for the whole demo, and the controller for them")


def main(argv=None) -> int:
    """`python -m flexarm.sim.demo`, the same as `flexarm demo`."""
    from flexarm.cli import main as cli
    return cli(["demo", *(sys.argv[1:] if argv is None else argv)])


def run(args) -> int:
    from flexarm import outpaths
    out = pathlib.Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from flexarm.errors import InputError
        raise InputError(f"--out {out}: cannot create the folder: {exc.strerror}") from None
    for name in OUTPUTS:        # before the work: a directory or an unwritable place in the way
        outpaths.check_file("--out", out / name)
    l1, d1, setup = tables_x_xi(out, args.statics)
    l2, png = figure_16(setup, out)
    l3, d3 = two_link(out, args.statics)
    l4, d4 = effects_arm(_rows("table10_11_simulation_point_to_point.csv"), args.statics)
    text = "\n".join(l1 + [""] + l2 + [""] + l3 + [""] + l4) + "\n"
    sys.stdout.write(text)
    js = json.dumps({"tables_x_xi": d1, "two_link": d3, "effects_arm": d4}, indent=1, default=str)
    for name, content in (("tables.txt", text), ("tables.json", js)):
        outpaths.write_file("--out", out / name, lambda p, c=content: pathlib.Path(p).write_text(c))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
