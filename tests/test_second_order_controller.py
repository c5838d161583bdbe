"""The second-order controller (issue 20 item 3): its link statics against the exact shooting
elastica (tests/elastica.py) and the plant, its final pose error on the second-order plant over
Tables X/XI (<= 1e-4 in at 10 and 20 lbf, where the linear controller leaves 2.8e-3 and 1.0e-2),
the C controller (double and float) against the Python one, statuses, and the generated folder
alone (numpy only)."""
import csv
import json
import math
import pathlib
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from flexarm import tolerances as tol
from flexarm.cli import main
from flexarm.data import THESIS_TABLES
from flexarm.derive.armfile import load_arm, loads_arm
from flexarm.errors import InputError
from flexarm.runtime.controller import Controller, Status
from flexarm.runtime.second_order import LinkStatics, SecondOrderController
from flexarm.sim.experiment import Setup, params_for, point_to_point
from flexarm.sim.plant import Plant
from tests.elastica import ArmElastica

ROOT = pathlib.Path(__file__).resolve().parents[1]
FENG3 = ROOT / "arms/feng3.yaml"
C_DIR = ROOT / "runtime/c"
CC = shutil.which("gcc") or shutil.which("cc")
ACCEPT = 1e-4          # issue 20: final pose error on the second-order plant


def _table_targets():
    with open(THESIS_TABLES / "table10_11_simulation_point_to_point.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [(float(r["payload_lbf"]), int(r["point"]),
             (float(r["desired_x"]), float(r["desired_y"]), math.radians(float(r["desired_phi_deg"]))))
            for r in rows]


TABLE = _table_targets()


@pytest.fixture(scope="module")
def setup():
    return Setup.of(load_arm(FENG3).with_statics("second-order"), branch=-1)


@pytest.fixture(scope="module")
def reference():
    arm = load_arm(FENG3)
    return ArmElastica(arm.links, arm.gravity)


def _believed(ctrl, q, strains):
    """The pose the controller reads from (q, strains): FK on its deflections less the chords' shift."""
    st = ctrl.links.solve(q, strains)
    pose = ctrl.kin.fk(q, st.D, st.dth)
    pose[:2] -= st.shift()
    return st, pose


# --------------------------------------------------------------------------- the link statics

@pytest.mark.parametrize("q_deg, payload", [((30, -40, 10), 20.0), ((80, -100, 45), 20.0),
                                            ((-20, 60, -10), 10.0), ((90, -45, -45), 20.0),
                                            ((0, 0, 0), 0.0)])
def test_pose_from_strains_is_the_exact_elastica(setup, reference, q_deg, payload):
    """What the controller reads from the plant's strains is the shooting elastica's pose (an
    independent solver: world-frame ODE and root finding, no nodes); the linear Z and rigid chords
    are far off. (90, ...): link 1 vertical, its own transverse force zero: the axial force comes
    from the payload the other links read."""
    q = np.radians(q_deg)
    strains = setup.plant.solve(q, payload).strains
    ctrl = setup.controller()
    st, pose = _believed(ctrl, q, strains)
    exact = reference.solve(q, payload)["pose"]
    assert st.converged and st.passes <= 10
    assert np.max(np.abs(pose - exact)) <= 1e-9
    assert st.payload == pytest.approx(payload, abs=1e-9)
    lin = Controller.from_params(setup.kin, setup.params, statics="linear")
    from flexarm.runtime.controller import deflections
    lin_pose = setup.kin.fk(q, *deflections(lin.Z, strains, q, lin.gravity))
    if payload:
        assert math.hypot(*(lin_pose[:2] - exact[:2])) > 1e-3


TAPERED = """name: tapered
links:
  - length: 40.0
    EI: "2.0e5*(1 + l/40)**3"
    weight_per_length: "0.05*(1 + l/80)"
    gauges: [{at: 8.0, offset: 0.5}, {at: 30.0, offset: 0.5}]
  - length: 25.0
    EI: [{until: 10.0, value: 0.8e5}, {until: 25.0, value: 1.6e5}]
    weight_per_length: [{until: 12.0, value: 0.03}, {until: 25.0, value: 0.05}]
    tip_weight: 0.4
    gauges: [{at: 4.0, offset: 0.5}, {at: 18.0, offset: 0.5}]
"""


@pytest.mark.parametrize("q_deg, payload", [((20, -50), 15.0), ((-40, 100), 30.0), ((95, -120), 25.0)])
def test_profiled_links_against_exact_elastica(reference, q_deg, payload):
    """Tapered and stepped EI and weight (a stepped link is padded to the tapered one's nodes),
    a tip weight, large loads: the pose read from the strains is the elastica's, to what 10 nodes
    make of a 1/EI that is no polynomial (up to 1.4e-8 in, 2e-10 rad)."""
    arm = loads_arm(TAPERED, "tapered.yaml")
    params = params_for(arm)
    assert params.second_order["nodes"] > tol.CONTROLLER_SECOND_ORDER_NODES      # 3 pieces: padded
    links = LinkStatics.from_params(params)
    q = np.radians(q_deg)
    strains = Plant(arm, statics="second-order").solve(q, payload).strains
    st = links.solve(q, strains)
    x = np.sum((np.array(arm.lengths) - st.shortening) * np.cos(st.phi) + st.D * np.sin(st.phi))
    y = np.sum((np.array(arm.lengths) - st.shortening) * np.sin(st.phi) - st.D * np.cos(st.phi))
    exact = ArmElastica(arm.links, arm.gravity).solve(q, payload)["pose"]
    assert st.converged
    assert abs(x - exact[0]) <= 1e-7 and abs(y - exact[1]) <= 1e-7
    assert abs(st.phi[-1] - st.dth[-1] - exact[2]) <= 1e-9


# --------------------------------------------------------------------------- the acceptance

@pytest.mark.parametrize("payload, point, target", TABLE, ids=[f"{p:g}lbf-pt{k}" for p, k, _ in TABLE])
def test_tables_x_xi_on_the_second_order_plant(setup, payload, point, target):
    """Issue 20 item 3: final pose error (eq. 5.1, of the pose the plant reaches) <= 1e-4 in at 10
    and 20 lbf; the controller's own pose is the plant's (its model is exact, the loop's tolerance
    is all that is left)."""
    res = point_to_point(setup, target, payload)
    assert res.status == Status.CONVERGED
    assert res.error <= ACCEPT
    believed = res.history[-1].pose
    assert np.max(np.abs(believed - res.pose)) <= 1e-9


def test_linear_controller_leaves_what_the_issue_says(setup):
    """The linear controller on the same plant: 2.8e-3 in at 10 lbf, 1.0e-2 in at 20 lbf."""
    worst = {}
    for payload, _, target in TABLE:
        lin = Controller.from_params(setup.kin, setup.params, statics="linear", branch=-1)
        res = point_to_point(setup, target, payload, controller=lin)
        worst[payload] = max(worst.get(payload, 0.0), res.error)
    assert worst[10.0] == pytest.approx(2.8e-3, rel=0.05) and worst[20.0] == pytest.approx(1.0e-2, rel=0.05)


def test_simulate_cli_uses_the_second_order_controller(capsys):
    assert main(["simulate", str(FENG3), "--target", "40", "20", "0", "--payload", "20",
                 "--statics", "second-order", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    comp = out[0]["compensated"] if isinstance(out, list) else out["compensated"]
    assert comp["status"] == "converged" and comp["error"] <= ACCEPT


def test_arm_file_statics_makes_from_generated_second_order(tmp_path):
    """`statics: second-order` in the arm file: the derived folder's controller is the
    second-order one, built in a fresh interpreter with numpy alone (no sympy, casadi, scipy,
    derive, sim, diagnose), and it reaches the target on the plant's strains."""
    text = FENG3.read_text().replace("name: feng3", "name: feng3so") + "\nstatics: second-order\n"
    arm_file = tmp_path / "feng3so.yaml"
    arm_file.write_text(text)
    assert main(["derive", str(arm_file), "--out", str(tmp_path / "gen")]) == 0
    arm = load_arm(arm_file)
    q0 = np.radians([30.0, -40.0, 10.0])
    strains = Plant(arm).solve(q0, 20.0).strains
    code = f"""
import sys
import numpy as np
from flexarm.runtime.controller import Controller
c = Controller.from_generated({str(tmp_path / 'gen' / 'feng3so')!r}, branch=-1)
assert type(c).__name__ == "SecondOrderController", type(c)
c.reset((40.0, 20.0, 0.0))
s = c.step(np.array({q0.tolist()!r}), np.array({strains.tolist()!r}))
assert s.status.name == "MOVE", s.status
print(repr(c.last.payload))
bad = sorted(m for m in sys.modules if any(m == f or m.startswith(f + ".") for f in
             ("sympy", "casadi", "scipy", "flexarm.derive", "flexarm.sim", "flexarm.diagnose")))
print(bad)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    payload, bad = out.stdout.strip().splitlines()
    assert float(payload) == pytest.approx(20.0, abs=1e-9) and bad == "[]"


# --------------------------------------------------------------------------- refusals, statuses

def test_refusals_say_why(setup):
    feng2 = params_for(load_arm(ROOT / "arms/feng2.yaml"))
    with pytest.raises(InputError, match="link 1 has no EI"):
        LinkStatics.from_params(feng2)
    with pytest.raises(InputError, match="predictive"):
        setup.controller(predictive=True)


def test_statuses(setup):
    ctrl = setup.controller()
    ctrl.reset((40.0, 20.0, 0.0))
    q = ctrl.rigid_command((40.0, 20.0, 0.0))
    s = setup.plant.solve(q, 10.0).strains.copy()
    s[1, 0] = np.nan
    assert ctrl.step(q, s).status == Status.NONFINITE
    # strains far beyond what any equilibrium of the links gives (a moment of ~1e6 lbf in)
    assert ctrl.step(q, np.full((3, 2), 2.0)).status in (Status.NO_CONVERGENCE, Status.NONFINITE)
    far = (60.0, 10.0, 0.0)
    ctrl.reset(far)
    assert ctrl.step(q, setup.plant.solve(q, 10.0).strains).status == Status.UNREACHABLE


# --------------------------------------------------------------------------- C

@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if CC is None:
        pytest.skip("no C compiler")
    from flexarm.runtime.cbinding import build
    return build("feng3", tmp_path_factory.mktemp("so"))


@pytest.mark.parametrize("payload, point, target", TABLE, ids=[f"{p:g}lbf-pt{k}" for p, k, _ in TABLE])
def test_c_same_commands_and_iterations(lib, setup, payload, point, target):
    from flexarm.runtime.cbinding import CSecondOrderController
    c = CSecondOrderController(lib, "feng3", setup.params, branch=-1)
    a = point_to_point(setup, target, payload)
    b = point_to_point(setup, target, payload, controller=c)
    assert a.status == b.status == Status.CONVERGED and b.error <= ACCEPT
    assert a.iterations == b.iterations and len(a.history) == len(b.history)
    for sa, sb in zip(a.history, b.history):
        np.testing.assert_allclose(sb.q_cmd, sa.q_cmd, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sb.pose, sa.pose, rtol=0, atol=1e-12)
    assert c.payload == pytest.approx(payload, abs=1e-9)


FLOAT_MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
#include "second_order.h"
#include "feng3.h"
#include "feng3_constants.h"
#ifdef FA_FLOAT
#define KIN_FK feng3_fk_f
#define KIN_IK feng3_ik_f
static const feng3_params_f p = FENG3_PARAMS_F_DEFAULTS;
static const feng3_second_order_f so = FENG3_SECOND_ORDER_F_DEFAULTS;
#else
#define KIN_FK feng3_fk
#define KIN_IK feng3_ik
static const feng3_params p = FENG3_PARAMS_DEFAULTS;
static const feng3_second_order so = FENG3_SECOND_ORDER_DEFAULTS;
#endif
/* stdin: target[3] q[3] strains[6] per line; stdout: status passes q_cmd[3] D[3] T[3] short[3] */
int main(void)
{
    FA_NAME(fa_so_model) m = {FENG3_SO_NODES, &so.Q[0][0][0], &so.tail_G[0][0][0], &so.beyond[0][0],
                              &so.flexibility[0][0], &so.s[0][0], &so.gauge[0][0][0], so.length};
    FA_NAME(fa_so_controller) c;
    FA_NAME(fa_so_model) bad = m;
    double v[12];
    fa_real t[3], q[3], e[6], qc[3];
    int i, st;
    bad.nodes = FA_SO_MAX_NODES + 1;
    printf("%d", FA_NAME(fa_so_control_init)(&c, 3, &bad, p.weight, p.tip_weight, p.payload, p.gravity,
                                            KIN_FK, KIN_IK, -1, p.reach, p.tolerance, 50));
    bad.nodes = FENG3_SO_NODES;
    bad.Q = 0;
    printf(" %d\n", FA_NAME(fa_so_control_init)(&c, 3, &bad, p.weight, p.tip_weight, p.payload, p.gravity,
                                               KIN_FK, KIN_IK, -1, p.reach, p.tolerance, 50));
    st = FA_NAME(fa_so_control_init)(&c, 3, &m, p.weight, p.tip_weight, p.payload, p.gravity,
                                     KIN_FK, KIN_IK, -1, p.reach, p.tolerance, 50);
    if (st != FA_CONVERGED) {
        return 1;
    }
    while (scanf("%lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf", v, v + 1, v + 2, v + 3, v + 4, v + 5,
                 v + 6, v + 7, v + 8, v + 9, v + 10, v + 11) == 12) {
        for (i = 0; i < 3; ++i) {
            t[i] = (fa_real)v[i];
            q[i] = (fa_real)v[3 + i];
        }
        for (i = 0; i < 6; ++i) {
            e[i] = (fa_real)v[6 + i];
        }
        fa_control_reset_NAME(&c.base, t);
        st = FA_NAME(fa_so_control_step)(&c, q, e, qc);
        printf("%d %d", st, c.passes);
        for (i = 0; i < 3; ++i) printf(" %.17g", (double)qc[i]);
        for (i = 0; i < 3; ++i) printf(" %.17g", (double)c.base.D[i]);
        for (i = 0; i < 3; ++i) printf(" %.17g", (double)c.base.T[i]);
        for (i = 0; i < 3; ++i) printf(" %.17g", (double)c.shortening[i]);
        printf("\n");
    }
    return 0;
}
""".replace("fa_control_reset_NAME", "FA_NAME(fa_control_reset)")


@pytest.mark.parametrize("precision", ["double", "float"])
def test_c_double_and_float_strict_build_against_python(tmp_path, setup, precision):
    """The header's constants handed over as the header's comment says, built with the brief's
    flags in both precisions; bad model arguments are BAD_ARGUMENT; one step per case against the
    Python controller (float: to float rounding)."""
    if CC is None:
        pytest.skip("no C compiler")
    src = tmp_path / "main.c"
    src.write_text(FLOAT_MAIN)
    gen = ROOT / "generated/feng3"
    exe = tmp_path / f"so_{precision}"
    flags = ["-DFA_FLOAT", "-Wdouble-promotion"] if precision == "float" else []
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", *flags, f"-I{C_DIR}",
                    f"-I{gen}", str(src), str(C_DIR / "controller.c"), str(C_DIR / "second_order.c"),
                    str(gen / "feng3.c"), "-o", str(exe), "-lm"], check=True, capture_output=True, text=True)
    cases = []
    for payload, _, target in TABLE:
        ctrl = setup.controller()
        q = ctrl.rigid_command(target)
        cases.append((target, q, setup.plant.solve(q, payload).strains))
    lines = [" ".join(repr(float(v)) for v in (*t, *q, *s.ravel())) for t, q, s in cases]
    out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out[0] == "5 5"
    limit = 1e-12 if precision == "double" else 2e-5
    for (t, q, s), line in zip(cases, out[1:]):
        got = [float(v) for v in line.split()]
        ctrl = setup.controller()
        ctrl.reset(t)
        step = ctrl.step(q, s)
        assert int(got[0]) == step.status == Status.MOVE
        want = [*step.q_cmd, *step.D, *step.dth, *ctrl.last.shortening]
        scale = np.maximum(1.0, np.abs(want)) if precision == "float" else 1.0
        assert np.max(np.abs(np.array(got[2:]) - want) / scale) <= limit


def test_c_limits_are_the_tolerances():
    """second_order.h's limits are flexarm/tolerances.py's (one set of numbers, two languages)."""
    h = (C_DIR / "second_order.h").read_text()
    defs = dict(re.findall(r"#define (FA_SO_\w+) ([^\s]+)", h))
    assert int(defs["FA_SO_MAX_NODES"]) == tol.SECOND_ORDER_MAX_NODES
    assert int(defs["FA_SO_MAX_PASSES"]) == tol.SECOND_ORDER_LINK_MAX_PASSES
    tols = re.findall(r"#define FA_SO_TOLERANCE ([^\s]+)", h)
    assert [float(v.rstrip("f")) for v in tols] == [tol.SECOND_ORDER_LINK_TOLERANCE_FLOAT,
                                                   tol.SECOND_ORDER_LINK_TOLERANCE]
    for name, value in (("PAYLOAD_MIN_C2", tol.SECOND_ORDER_PAYLOAD_MIN_C2),
                        ("MAX_ROTATION", tol.SECOND_ORDER_MAX_ROTATION)):
        both = re.findall(rf"#define FA_SO_{name} ([^\s]+)", h)
        assert len(both) == 2 and {float(v.rstrip("f")) for v in both} == {value}, name
    from flexarm.runtime import cbinding
    assert cbinding.SO_MAX_NODES == tol.SECOND_ORDER_MAX_NODES


def test_demo_tables_use_the_second_order_controller(tmp_path):
    """`make demo STATICS=second-order`: Tables X/XI with the second-order controller, their final
    errors printed and <= 1e-4, beside what the linear controller leaves on the same plant."""
    from flexarm.sim.demo import tables_x_xi
    lines, data, setup = tables_x_xi(tmp_path, "second-order")
    assert isinstance(setup.controller(), SecondOrderController)
    assert "second-order controller" in lines[0]
    assert len(data) == len(TABLE) and all(d["controller"] == "second-order" for d in data)
    errors = [d["compensated"]["error"] for d in data]
    assert max(errors) <= ACCEPT
    printed = [float(ln.rsplit("|", 1)[1]) for ln in lines[2:2 + len(TABLE)]]
    assert printed == [float(f"{e:.1e}") for e in errors]
    cost = [ln for ln in lines if ln.startswith("  P ") and " lbf: " in ln]
    assert [float(re.search(r"second-order controller ([0-9.e+-]+)", ln).group(1)) for ln in cost] == \
        [float(f"{max(e for d, e in zip(data, errors) if d['payload'] == P):.1e}") for P in (10.0, 20.0)]
    assert float(cost[1].split(":")[1].split("/")[0]) == pytest.approx(1.0e-2, rel=0.05)


# --------------------------------------------------------------------------- with effects

EFFECTS = """
effects:
  - {effect: joint_offset, joint: 2, value: 0.2}
  - {effect: gauge_gain, link: 1, gauge: 2, value: 0.03}
  - {effect: joint_compliance, joint: 1, value: 0.0002}
  - {effect: link_length, link: 2, value: 0.05}
  - {effect: transmission_error, joint: 1, quantity: joint_angle, expression: "0.05*sin(2*pi/180*q1)"}
"""


@pytest.fixture(scope="module")
def effects_arm(tmp_path_factory):
    """feng3 as an elastica with what a diagnosis writes into --improved (named effects and a
    term), derived: the folder, the arm and its second-order plant with those effects."""
    tmp = tmp_path_factory.mktemp("so_fx")
    text = FENG3.read_text().replace("name: feng3", "name: feng3sofx") + "\nstatics: second-order\n" + EFFECTS
    arm_file = tmp / "feng3sofx.yaml"
    arm_file.write_text(text)
    assert main(["derive", str(arm_file), "--out", str(tmp / "gen")]) == 0
    arm = load_arm(arm_file)
    return tmp / "gen" / "feng3sofx", arm, Plant(arm)


def _effects_loop(ctrl, plant, target, payload):
    sense = lambda q: (q, plant.solve(q, payload).strains)  # noqa: E731
    res = ctrl.run(target, sense, ctrl.rigid_command(target, payload=payload), payload=payload)
    return res, plant.solve(res.q, payload).pose


@pytest.mark.parametrize("payload, point, target", TABLE, ids=[f"{p:g}lbf-pt{k}" for p, k, _ in TABLE])
def test_second_order_controller_with_effects_reaches_tables_x_xi(effects_arm, payload, point, target):
    """An elastica arm whose file carries effects and a term: its own second-order controller
    (the readings' gains off the strains, the links hung at the true joint angles) reaches the
    Tables X/XI targets on the plant with the same physics within 1e-4 in, in Python and C (same
    commands and iterations); the second-order controller of the nominal arm misses by the effects."""
    folder, arm, plant = effects_arm
    ctrl = Controller.from_generated(str(folder))
    assert type(ctrl).__name__ == "SecondOrderController" and ctrl.inputs == ("payload",)
    res, pose = _effects_loop(ctrl, plant, np.array(target), payload)
    err = math.hypot(*(pose - np.array(target))[:2]) + sum(arm.lengths) * abs(pose[2] - target[2])
    assert res.status == Status.CONVERGED and err <= ACCEPT, err
    nominal = Controller.from_generated("feng3", statics="second-order")
    sense = lambda q: (q, plant.solve(q, payload).strains)  # noqa: E731
    off = nominal.run(np.array(target), sense, nominal.rigid_command(np.array(target)))
    assert math.hypot(*(plant.solve(off.q, payload).pose - np.array(target))[:2]) > 1e-2
    if CC is None:
        return
    from flexarm.runtime import params as rp
    from flexarm.runtime.cbinding import CSecondOrderController, build
    lib = _effects_lib(folder)
    c = CSecondOrderController(lib, "feng3sofx", rp.load(str(folder)), branch=-1, inputs=ctrl.inputs,
                               input_values={"payload": payload})
    cres, _ = _effects_loop(c, plant, np.array(target), payload)
    assert cres.status == res.status and cres.iterations == res.iterations
    np.testing.assert_allclose(cres.q, res.q, rtol=0, atol=1e-12)


_LIBS = {}


def _effects_lib(folder):
    from flexarm.runtime.cbinding import build
    if folder not in _LIBS:
        _LIBS[folder] = build(str(folder), folder.parent / "lib")
    return _LIBS[folder]
