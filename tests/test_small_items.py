"""Issue 23 item 6: the small things a new user tripped over, each checked."""
import math

import numpy as np
import pytest

from flexarm.cli import main
from flexarm.derive.armfile import load_arm
from flexarm.diagnose.dictionary import signed_sum
from flexarm.diagnose.plot import axis_label
from flexarm.diagnose.recording import parse_recording
from flexarm.diagnose.report import grade_text
from flexarm.diagnose.result import Entered, NamedFinding
from flexarm.runtime.kinematics import load
from flexarm.sim.experiment import Setup
from flexarm.vocabulary import Place


@pytest.fixture(scope="module")
def setup():
    return Setup.of(load_arm("feng3"))


def test_step_takes_the_strains_flat_as_the_c_controller_does(setup):
    a, b = setup.controller(), setup.controller()
    target = (40.0, 20.0, 0.0)
    q = a.rigid_command(target)
    a.reset(target)
    b.reset(target)
    strains = setup.plant.solve(q, 10.0).strains
    sa, sb = a.step(q, strains), b.step(q, strains.ravel())
    assert sa.status == sb.status and np.array_equal(sa.q_cmd, sb.q_cmd)
    with pytest.raises(ValueError, match="two per link"):
        a.step(q, strains.ravel()[:5])


def test_fk_wraps_phi():
    kin = load("feng3")
    q = np.radians([350.0, 0.0, 20.0])                 # sums to 370 deg: a pose at 10 deg
    phi = kin.fk(q, np.zeros(3), np.zeros(3))[2]
    assert phi == pytest.approx(math.radians(10.0), abs=1e-12)
    many = kin.fk(np.radians([[350.0, 0, 20], [-200.0, 0, 0]]), np.zeros((2, 3)), np.zeros((2, 3)))
    assert np.all((-math.pi <= many[:, 2]) & (many[:, 2] < math.pi))


def test_the_compensated_line_says_what_the_controller_believes_and_the_plant_shows(capsys):
    assert main(["simulate", "feng3", "--target", "40", "20", "0"]) == 0
    line = capsys.readouterr().out.splitlines()[2]
    assert "converged: the controller's pose error" in line and "the plant's" in line


def test_extra_columns_are_noted_once():
    arm = load_arm("feng2")
    text = "q1,q2,x,y,target_x,algorithm\n" + "".join(
        f"{10 + k},{-20 - k},{30 + k},{5 + k},{31 + k},rigid\n" for k in range(8))
    notes = parse_recording(text, arm, path="r.csv").notes
    assert not any("unknown" in n for n in notes), notes
    assert [n for n in notes if "target_x" in n] == ["extra column(s) read as candidate variables: target_x"]
    assert [n for n in notes if "algorithm" in n] == [
        "ignored column(s) that are not a number in every row or not a name a term can use "
        "([a-z][a-z0-9_]*): algorithm"]


def _finding(delta_ebic, strength, graded=None):
    entered = None if graded is None else Entered("x", "", "tau_1", None, graded, (0.0, 0.0), ())
    return NamedFinding("joint_offset", Place(joint=1), 0.1, "deg", 0.01, (), 0.0, delta_ebic, "pose", "",
                        strength, strength not in ("strong", "very strong"), entered=entered)


def test_the_grade_is_printed_with_its_number():
    f = _finding(-22.3, "weak", graded=-1.5)
    assert grade_text(f) == "delta EBIC -1.5 (weak; -22.3 when it entered)"
    assert grade_text(_finding(-17.2, "very strong")) == "delta EBIC -17.2 (very strong)"


def test_expressions_subtract_instead_of_adding_a_negative():
    assert signed_sum(["0.2*q1", "-0.3*q2", "0.1"]) == "0.2*q1 - 0.3*q2 + 0.1"


def test_plot_axes_carry_units():
    u = {"length": "in", "force": "lbf"}
    assert axis_label("q1", u) == "q1 [deg]" and axis_label("payload", u) == "payload [lbf]"
    assert axis_label("tau_2", u) == "tau_2 [lbf*in]" and axis_label("sample", u) == "sample"
