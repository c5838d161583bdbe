"""Absolute-orientation and history variables of the term grammar (issue 22 items 1-2,
docs/adr/0016): phi1..phin and dir1..dirn in the arm-file reader, the plant, the generated code
(Python vs CasADi vs C, the plant as the oracle) and the controllers.

The arm below has a cable along the arm (a joint-2 term in cos and a harmonic of phi), a
counterweight-like length term in phi1, encoder-side play at joint 1 (a step in dir1) and a
friction hysteresis at joint 3 (a step in dir3 and its product with the own torque). The
acceptance test of item 2: the history terms are compensated in closed loop whichever side the
controller approaches from (Python and C issue the same commands); a controller that does not
know the direction misses by the play.
"""
from __future__ import annotations

import ctypes
import math
import shutil
import subprocess

import numpy as np
import pytest

from flexarm.conventions import absolute_angles_deg, history_directions
from flexarm.derive.armfile import loads_arm
from flexarm.errors import ArmFileError
from flexarm.runtime import kinematics as rk
from flexarm.runtime import params as rp
from flexarm.runtime.controller import Controller, Status, deflections
from tests.support import HistoryArm, c_agrees, cli

GCC = shutil.which("gcc")
SPAN = 55.0
P = 5.0

ARM = """name: {name}
units: {{length: in, force: lbf, angle: deg}}
payload: 5.0
links:
  - length: 30.0
    EI: "10e6*pi*0.5**4/4"
    weight_per_length: "0.0975*pi*0.5**2"
    gauges:
      - {{at: 6.0, offset: 0.5}}
      - {{at: 21.0, offset: 0.5}}
  - length: 20.0
    EI: "10e6*pi*0.5**4/4"
    weight_per_length: "0.0975*pi*0.5**2"
    gauges:
      - {{at: 4.0, offset: 0.5}}
      - {{at: 14.0, offset: 0.5}}
  - length: 5.0
    EI: "10e6*pi*0.5**4/4"
    weight_per_length: "0.0975*pi*0.5**2"
    gauges:
      - {{at: 1.0, offset: 0.5}}
      - {{at: 3.5, offset: 0.5}}
effects:
  - effect: cable_along_arm
    joint: 2
    quantity: joint_angle
    expression: "0.06*cos(pi/180*phi2) + 0.02*sin(2*pi/180*phi3)"
  - effect: encoder_play
    joint: 1
    quantity: joint_angle
    expression: "{play}*dir1"
  - effect: friction_hysteresis
    joint: 3
    quantity: joint_angle
    expression: "-0.03*dir3 - 2.0e-4*dir3*tau3"
  - effect: counterweight
    link: 1
    quantity: link_length
    expression: "0.002*sin(pi/180*phi1)"
"""


def _derive(root, name, play):
    path = root / f"{name}.yaml"
    path.write_text(ARM.format(name=name, play=play))
    res = cli(["derive", path, "--out", root / "g"], root)
    assert res.returncode == 0, res.stderr
    return path, root / "g" / name


@pytest.fixture(scope="module")
def derived(tmp_path_factory):
    """The arm with a lagging play (-0.05 deg * dir1: the link trails the motor, as play and
    friction do)."""
    path, gen = _derive(tmp_path_factory.mktemp("hist"), "hist3", "-0.05")
    from flexarm.derive.armfile import load_arm
    from flexarm.sim.plant import Plant
    arm = load_arm(path)
    return arm, Plant(arm), gen, rk.load(gen)


# ------------------------------------------------------------------------------ grammar

def _one_term(expression, n=2):
    links = "".join("  - {length: 20.0, EI: 3.0e4, weight_per_length: 0.01}\n" for _ in range(n))
    return loads_arm(f"name: t\nlinks:\n{links}effects:\n  - {{effect: e, quantity: joint_angle, joint: 1, "
                     f"expression: \"{expression}\"}}\n", "t.yaml")


def test_grammar_knows_phi_and_dir_and_no_other_arms():
    t = _one_term("0.1*cos(pi/180*phi2) - 0.02*dir1*tau1 + 0.001*temperature").terms[0]
    assert t.variables == ("dir1", "phi2", "tau1", "temperature")
    assert t.columns == ("temperature",) and t.history == ("dir1",)
    for bad in ("phi3", "dir3", "dir0"):
        with pytest.raises(ArmFileError, match=f"{bad}.*phi1..phi2.*dir1..dir2"):
            _one_term(f"0.1*{bad}")


def test_absolute_angles_and_directions_by_hand():
    assert np.array_equal(absolute_angles_deg([[10.0, 20.0, -5.0]]), [[10.0, 30.0, 25.0]])
    q = np.array([[0.0, 5.0], [1.0, 5.0], [1.0, 4.0], [0.5, 4.0], [0.5, 4.0 + 1e-9], [2.0, 3.0]])
    want = np.array([[0, 0], [1, 0], [1, -1], [-1, -1], [-1, 1], [1, -1]], dtype=float)
    assert np.array_equal(history_directions(q), want)
    # the first row may be given; below the deadband a change is no move
    given = np.array([[1, -1], [1, -1], [1, -1], [-1, -1], [-1, -1], [1, -1]], dtype=float)
    assert np.array_equal(history_directions(q, initial=[1, -1], deadband=1e-6), given)


def test_directions_match_a_row_by_row_reading():
    """The forward fill against the definition read row by row (random steps, repeats, deadband)."""
    rng = np.random.default_rng(5)
    for t in range(100):
        q = np.round(rng.normal(size=(int(rng.integers(1, 30)), 3)) * 2) / 2
        initial = None if t % 2 else rng.choice([-1.0, 0.0, 1.0], 3)
        deadband = 0.6 if t % 3 == 0 else 0.0
        want = np.zeros(q.shape)
        want[0] = 0.0 if initial is None else initial
        for k in range(1, len(q)):
            for j in range(3):
                change = q[k, j] - q[k - 1, j]
                want[k, j] = (1.0 if change > 0 else -1.0) if abs(change) > deadband else want[k - 1, j]
        assert np.array_equal(history_directions(q, initial, deadband), want), t


# ------------------------------------------------------------------------------ plant

def test_plant_applies_phi_and_dir_terms(derived):
    """The joint-angle terms are what the plant adds to the encoder angles, evaluated by hand."""
    arm, plant, _, _ = derived
    rng = np.random.default_rng(4)
    q = rng.uniform(-1.2, 1.2, (40, 3))
    d = rng.choice([-1.0, 0.0, 1.0], (40, 3))
    st = plant.solve(q, P, {"dir1": d[:, 0], "dir3": d[:, 2]})
    qd = np.degrees(q)
    phi2, phi3 = qd[:, 0] + qd[:, 1], qd.sum(axis=1)
    want2 = 0.06 * np.cos(np.radians(phi2)) + 0.02 * np.sin(2 * np.radians(phi3))
    assert np.max(np.abs(np.degrees(st.q_true - q)[:, 1] - want2)) <= 1e-12
    assert np.max(np.abs(np.degrees(st.q_true - q)[:, 0] + 0.05 * d[:, 0])) <= 1e-12
    want3 = -0.03 * d[:, 2] - 2.0e-4 * d[:, 2] * st.tau[:, 2]
    assert np.max(np.abs(np.degrees(st.q_true - q)[:, 2] - want3)) <= 1e-12
    assert np.max(np.abs(st.lengths[:, 0] - 30.0 - 0.002 * np.sin(np.radians(qd[:, 0])))) <= 1e-12
    # without a dir given, the order of the poses: the direction of each joint's last change
    auto = plant.solve(q, P)
    dirs = history_directions(qd)
    assert np.max(np.abs(np.degrees(auto.q_true - q)[:, 0] + 0.05 * dirs[:, 0])) <= 1e-12


# ------------------------------------------------------------------------------ generated code

def _cases(N, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.5, 1.5, (N, 3))
    q[:, 0] = rng.uniform(-0.5, 1.5, N)
    return q, rng.choice([-1.0, 0.0, 1.0], (N, 3))


def test_generated_code_is_the_plant(derived):
    arm, plant, gen, kin = derived
    assert kin.inputs == ("payload", "dir1", "dir3")
    q, d = _cases(200, 1)
    st = plant.solve(q, P, {"dir1": d[:, 0], "dir3": d[:, 2]})
    par = rp.load(gen)
    ins = {"payload": P, "dir1": d[:, 0], "dir3": d[:, 2]}
    eps = kin.readings(q, st.strains, **ins)
    DT = [deflections(par.Z, eps[k], st.q_true[k], par.gravity) for k in range(len(q))]
    D, T = np.array([a for a, _ in DT]), np.array([b for _, b in DT])
    pose = kin.fk(q, D, T, **ins)
    dp = pose - st.pose
    dp[:, 2] = np.remainder(dp[:, 2] + math.pi, 2 * math.pi) - math.pi
    assert np.max(np.abs(dp[:, :2])) <= 1e-12 * SPAN and np.max(np.abs(dp[:, 2])) <= 1e-12
    q_true, tau = kin.joints(q, D, T, **ins)
    assert np.max(np.abs(q_true - st.q_true)) <= 1e-12
    # FK(IK(x)) = x with the directions given (phi enters the IK's Newton Jacobian)
    for branch in (1, -1):
        qi, status = kin.module.ik_batch(*pose.T, D, T, branch, **ins)
        ok = status == 0
        assert ok.mean() > 0.4
        back = kin.fk(qi[ok], D[ok], T[ok], payload=P, dir1=d[ok, 0], dir3=d[ok, 2])
        db = back - pose[ok]
        db[:, 2] = np.remainder(db[:, 2] + math.pi, 2 * math.pi) - math.pi
        assert np.max(np.abs(db[:, :2])) <= 1e-12 * SPAN and np.max(np.abs(db[:, 2])) <= 1e-12


def test_casadi_and_c_agree(derived, tmp_path):
    casadi = pytest.importorskip("casadi")
    _, _, gen, kin = derived
    rng = np.random.default_rng(7)
    q, d = _cases(60, 2)
    D, T = rng.uniform(-0.05, 0.05, (60, 3)), rng.uniform(-3e-3, 3e-3, (60, 3))
    ins = {"payload": P, "dir1": d[:, 0], "dir3": d[:, 2]}
    pose = kin.fk(q, D, T, **ins)
    qi, status = kin.module.ik_batch(*pose.T, D, T, 1, **ins)
    fk = casadi.Function.load(str(gen / "fk.casadi"))
    lib = None
    if GCC is not None:
        so = tmp_path / "libh.so"
        subprocess.run([GCC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-fPIC", "-shared",
                        str(gen / "hist3.c"), "-o", str(so), "-lm"], check=True, capture_output=True, text=True)
        lib = ctypes.CDLL(str(so))
    ptr = ctypes.POINTER(ctypes.c_double)
    for k in range(60):
        inp = np.array([P, d[k, 0], d[k, 2]])
        got = np.array(fk(q[k], D[k], T[k], inp)[0]).ravel()
        assert np.all(np.abs(got - pose[k]) <= 1e-12 * np.maximum(1, np.abs(pose[k])))
        if lib is None:
            continue
        bufs = [np.ascontiguousarray(a, float) for a in (q[k], D[k], T[k], inp)]
        out = np.zeros(3)
        assert lib.hist3_fk(*(b.ctypes.data_as(ptr) for b in bufs), out.ctypes.data_as(ptr)) == 0
        assert np.array_equal(out, pose[k])
        bufs = [np.ascontiguousarray(a, float) for a in (pose[k], D[k], T[k], inp)]
        st = lib.hist3_ik(*(b.ctypes.data_as(ptr) for b in bufs), 1, out.ctypes.data_as(ptr))
        assert st == status[k] and (st != 0 or c_agrees(out, qi[k]))


def test_header_lists_the_history_inputs(derived):
    _, _, gen, _ = derived
    h = (gen / "hist3.h").read_text()
    assert "#define HIST3_IN_DIR1 1" in h and "#define HIST3_IN_DIR3 2" in h
    assert "#define HIST3_IN_HISTORY {1, -1, 2}" in h


# ------------------------------------------------------------------------------ closed loop

def _controllers(gen, name):
    ctrl = Controller.from_generated(str(gen))
    if GCC is None:
        return ctrl, None
    from flexarm.runtime.cbinding import CController, build
    p = rp.load(gen)
    c = CController(build(str(gen), gen.parent / f"ctl_{name}"), name, 3, p.require_Z(), p.gravity, -1,
                    reach=p.reach, tolerance=p.tolerance, inputs=ctrl.inputs, input_values={"payload": p.payload})
    return ctrl, c


def test_history_terms_are_compensated_from_either_side(derived):
    """Issue 22's acceptance: the targets reached within the loop's tolerance approaching from
    below and from above (every joint), Python and C alike; blind to the direction, the same
    controller misses by the play."""
    arm, plant, gen, _ = derived
    ctrl, cctl = _controllers(gen, "hist3")
    blind = Controller.from_generated(str(gen))
    blind.history = ()           # the same model, blind to the direction: dir 0 in its kinematics
    tolerance = rp.load(gen).tolerance
    rng = np.random.default_rng(11)
    misses = []
    for _ in range(4):
        qt = np.array([rng.uniform(0, 1.2), rng.uniform(-1.5, -0.3), rng.uniform(-1, 1)])
        target = plant.solve(qt, 0.0, {"dir1": 1.0, "dir3": 1.0}).pose
        for side in (1.0, -1.0):
            q0 = qt + side * rng.uniform(0.002, 0.1, 3)
            results = []
            for c in filter(None, (ctrl, cctl)):
                a = HistoryArm(plant, q0, [side] * 3, P)
                res = c.run(target, a.sense, q0, payload=P, dir1=side, dir3=side)
                assert res.status == Status.CONVERGED
                reached = plant.solve(res.q, P, a.variables()).pose
                assert math.hypot(*(reached - target)[:2]) <= tolerance
                results.append(res)
            if cctl is not None:
                assert results[0].iterations == results[1].iterations
                assert np.array_equal(results[0].q, results[1].q)
            a = HistoryArm(plant, q0, [side] * 3, P)
            res = blind.run(target, a.sense, q0, payload=P)
            misses.append(math.hypot(*(plant.solve(res.q, P, a.variables()).pose - target)[:2]))
    # 0.05 deg of joint 1 at ~55 in of reach is ~0.05 in; the blind controller is off by about it
    assert np.median(misses) > 20 * tolerance


def test_a_leading_step_is_approached_from_beyond_or_said(tmp_path):
    """A step in dir that leads the move (+0.3 deg * dir1; play and friction lag) leaves a band
    no command reaches directly: the controller retreats beyond it and approaches again. Python
    and C issue the same commands, and a CONVERGED pose is within the tolerance (else a status)."""
    from flexarm.derive.armfile import load_arm
    from flexarm.sim.plant import Plant
    path, gen = _derive(tmp_path, "lead3", "0.3")
    plant = Plant(load_arm(path))
    ctrl, cctl = _controllers(gen, "lead3")
    tolerance = rp.load(gen).tolerance
    rng = np.random.default_rng(1)
    converged = 0
    for _ in range(3):
        qt = np.array([rng.uniform(0, 1.2), rng.uniform(-1.5, -0.3), rng.uniform(-1, 1)])
        target = plant.solve(qt, 0.0, {"dir1": 1.0, "dir3": 1.0}).pose
        for side in (1.0, -1.0):
            q0 = qt + side * rng.uniform(0.001, 0.1, 3)
            results = []
            for c in filter(None, (ctrl, cctl)):
                a = HistoryArm(plant, q0, [side] * 3, P)
                res = c.run(target, a.sense, q0, payload=P, dir1=side, dir3=side)
                assert res.status in (Status.CONVERGED, Status.NO_CONVERGENCE)
                if res.status == Status.CONVERGED:
                    assert math.hypot(*(plant.solve(res.q, P, a.variables()).pose - target)[:2]) <= tolerance
                results.append(res)
            converged += results[0].status == Status.CONVERGED
            if cctl is not None:
                assert results[0].status == results[1].status and np.array_equal(results[0].q, results[1].q)
    assert converged >= 3


# ------------------------------------------------------------------------------ recordings

_CSV = """sample,q1,q2,q3,x,y{extra}
{rows}"""


def _recording(rows, extra=""):
    from flexarm.derive.armfile import load_arm
    from flexarm.diagnose.recording import parse_recording
    arm = load_arm("feng3")
    body = "\n".join(rows)
    return parse_recording(_CSV.format(extra=extra, rows=body), arm, path="r.csv", min_rows=3)


def test_a_recording_carries_its_history_in_its_order():
    """dir of a row: the sign of the joint's last change in the order of `sample` (rows may come
    in another order), of the commands where the recording has them; a dir column gives it."""
    rows = ["3,12,5,1,40,10", "1,10,5,0,41,10", "2,11,6,0,42,10", "4,11,4,1,43,10"]
    rec = _recording(rows)
    # in sample order: (10,5,0) (11,6,0) (12,5,1) (11,4,1); rows as in the file: 3, 1, 2, 4
    assert rec.directions.tolist() == [[1, -1, 1], [0, 0, 0], [1, 1, 0], [-1, -1, 1]]
    assert rec.subset([3, 0]).history["dir2"].tolist() == [-1, -1]
    cmd = ["3,12,5,1,40,10,12,5,1", "1,10,5,0,41,10,10,5,0", "2,11,6,0,42,10,11,6,2", "4,11,4,1,43,10,11,4,1"]
    rec = _recording(cmd, ",q1_cmd,q2_cmd,q3_cmd")
    assert rec.directions[:, 2].tolist() == [-1, 0, 1, -1]        # the commands' 0 -> 2 -> 1 -> 1
    rec = _recording([r + ",1" for r in rows], ",dir2")
    assert rec.directions[:, 1].tolist() == [1, 1, 1, 1]
    from flexarm.diagnose.recording import RecordingError
    with pytest.raises(RecordingError, match="dir2.*-1, 0 or 1"):
        _recording([r + ",0.5" for r in rows], ",dir2")
    with pytest.raises(RecordingError, match="dir4.*3 joint"):
        _recording([r + ",1" for r in rows], ",dir4")
    with pytest.raises(RecordingError, match="phi2.*term grammar"):
        _recording([r + ",1" for r in rows], ",phi2")


# ------------------------------------------------------------------------------ found, then compensated

def _found_case(family, seed=1993):
    """The first case of `family` on feng3 in the open-world proof's generator (its A recording)."""
    from flexarm.diagnose.proofs import generate_open as GO
    arms = GO.arms()
    for index in range(40):
        case = GO.make_case(index, seed, family, declared=True, arm_set=arms)
        if case.arm_name == "feng3":
            return arms["feng3"], case
    raise AssertionError("no feng3 case")


def test_a_history_term_found_on_a_recording_is_compensated_from_either_side(tmp_path):
    """Issue 22's acceptance: a recording of feng3 with encoder-side play concealed (the link
    trails the motor by h at one joint); the diagnosis finds the term in dir; the --improved
    file, derived, gives a controller that reaches targets on the true plant approaching from
    below and from above, removing most of what the nominal controller leaves."""
    from flexarm.derive.armfile import load_arm
    from flexarm.diagnose.diagnosis import diagnose
    from flexarm.diagnose.improved import write_improved
    from flexarm.diagnose.proofs import generate_open as GO
    from flexarm.diagnose.recording import parse_recording
    from flexarm.sim.plant import Plant
    arm, case = _found_case("hysteresis")
    j = case.place["joint"]
    res = diagnose(arm, parse_recording(case.a.csv, arm, path="a.csv"))
    found = [f for f in res.findings if f.place.joint == j and f"dir{j}" in f.depends_on]
    assert found and found[0].effect == "encoder_play" and not found[0].tentative, res.findings
    improved = tmp_path / "improved.yaml"
    write_improved(arm, res, improved)
    gen = tmp_path / "g"
    out = cli(["derive", improved, "--out", gen], tmp_path)
    assert out.returncode == 0, out.stderr
    ctrl = Controller.from_generated(str(gen / arm.name))
    assert f"dir{j}" in ctrl.inputs
    nominal = Controller.from_generated("feng3")
    truth = Plant(GO.with_terms(arm, [case.term]))
    tolerance = rp.load(gen / arm.name).tolerance
    rng = np.random.default_rng(3)
    errors = {"improved": [], "nominal": []}
    for _ in range(4):
        qt = np.radians([rng.uniform(10, 80), rng.uniform(-120, -30), rng.uniform(-60, 60)])
        target = truth.solve(qt, 0.0, {f"dir{k}": 1.0 for k in (1, 2, 3)}).pose
        for side in (1.0, -1.0):
            q0 = qt + side * rng.uniform(0.005, 0.1, 3)
            for name, c in (("improved", ctrl), ("nominal", nominal)):
                a = HistoryArm(truth, q0, [side] * 3, P)
                kw = {k: v for k, v in (("payload", P), (f"dir{j}", side)) if k in c.inputs}
                r = c.run(target, a.sense, q0, **kw)
                assert r.status == Status.CONVERGED
                errors[name].append(math.hypot(*(truth.solve(r.q, P, a.variables()).pose - target)[:2]))
    imp, nom = np.array(errors["improved"]), np.array(errors["nominal"])
    # the play is 3-10x the pose noise at the tool: the nominal loop keeps it, the improved one
    # keeps only what the fit missed (a few per cent of the step)
    assert np.median(nom) > 10 * tolerance
    assert np.all(imp <= tolerance + 0.2 * (nom - tolerance)), (imp, nom)


def test_simulate_carries_the_arm_history(derived):
    """`flexarm simulate`'s point-to-point run: the plant moves with the commands' history from
    target to target, the controller of the arm's own derivation reaches each target."""
    from flexarm.sim.experiment import Setup, point_to_point
    arm, _, _, _ = derived
    setup = Setup.of(arm)
    assert setup.has_history
    for target in ((40.0, 20.0, 0.0), (45.0, 10.0, 0.0), (40.0, 20.0, 0.0)):
        res = point_to_point(setup, target, P)
        assert res.status == Status.CONVERGED and res.error <= rp.load(setup.folder).tolerance
        assert np.array_equal(setup.arm_state["q"], res.q)
    # the side matters: the same command, had joint 1 come from the other side, misses
    d = setup.directions()
    assert d["dir1"] in (-1.0, 1.0)
    other = setup.plant.solve(res.q, P, {**d, "dir1": -d["dir1"]}).pose
    assert math.hypot(*(other - res.target)[:2]) > 20 * rp.load(setup.folder).tolerance
