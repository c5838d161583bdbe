"""`flexarm simulate` and the two-link experiment on the assumed arm (Tables XVII-XX)."""
import csv
import json
import math
import pathlib

import numpy as np
import pytest

from flexarm import tolerances as tol
from flexarm.cli import main
from flexarm.data import thesis_table
from flexarm.derive.armfile import load_arm
from flexarm.sim.experiment import Setup, point_to_point

ROOT = pathlib.Path(__file__).resolve().parents[1]
FENG3 = str(ROOT / "arms/feng3.yaml")
TWO_LINK = thesis_table("table17_20_experiment_two_link.csv")


def test_json_for_one_target(capsys):
    assert main(["simulate", FENG3, "--target", "40", "20", "0", "--payload", "20", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) == {"target", "rigid", "compensated"}
    assert d["target"] == [40.0, 20.0, 0.0]
    assert set(d["rigid"]) == {"x", "y", "phi_deg", "q_deg"}
    assert {"x", "y", "phi_deg", "q_deg", "iterations"} <= set(d["compensated"])
    assert d["rigid"]["y"] == pytest.approx(18.44, abs=0.01)          # Table XI, point 2
    c = d["compensated"]
    assert math.hypot(c["x"] - 40, c["y"] - 20) <= tol.POSE_TOLERANCE_REL * 55.0     # feng3's reach
    assert c["iterations"] >= 1 and len(c["q_deg"]) == 3


def test_text_several_targets_and_plot(tmp_path, capsys):
    png = tmp_path / "arm.png"
    assert main(["simulate", FENG3, "--target", "20", "20", "0", "--target", "20", "10", "0",
                 "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert out.count("compensated") == 2 and png.stat().st_size > 1000


def test_path_mode_json_and_plot(tmp_path, capsys):
    png = tmp_path / "fig16.png"
    assert main(["simulate", FENG3, "--mode", "path", "--target", "20", "10", "0", "--target", "40", "20", "0",
                 "--steps", "10", "--json", "--plot", str(png)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["t"]) == 11 and all(s == "converged" for s in d["status"])
    assert png.stat().st_size > 1000


@pytest.mark.parametrize("argv, where", [
    (["--target", "90", "0", "0"], "--target #1"),
    (["--target", "1"], "--target #1"),
    (["--target", "20", "20", "0", "--payload", "-3"], "--payload"),
    (["--target", "20", "20", "0", "--mode", "path"], "--mode path"),
])
def test_bad_input_exit_2(capsys, argv, where):
    assert main(["simulate", FENG3, *argv]) == 2
    err = capsys.readouterr()
    assert where in err.err and "Traceback" not in err.err and err.out == ""


def test_arm_without_stiffness_exit_2(capsys):
    assert main(["simulate", str(ROOT / "arms/feng2.yaml"), "--target", "35", "5"]) == 2
    assert "links[0].EI" in capsys.readouterr().err


def test_bad_arm_file_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nlinks:\n  - length: -1\n")
    assert main(["simulate", str(bad), "--target", "1", "1"]) == 2
    assert "bad.yaml:3" in capsys.readouterr().err


@pytest.mark.skipif(not TWO_LINK.exists(), reason="thesis tables not present")
def test_two_link_experiment_on_assumed_arm():
    """arms/feng2_sim.yaml: the rigid commands are the thesis' (its L2 = 27.5 assumption) and the
    loop's joint corrections are those the thesis' controller made (EI2 and payload fitted)."""
    setup = Setup.of(load_arm(ROOT / "arms/feng2_sim.yaml"), branch=-1)
    rows = list(csv.DictReader(TWO_LINK.open()))
    by = {}
    for r in rows:
        by.setdefault(r["point"], {})[r["algorithm"]] = r
    for algs in by.values():
        r, c = algs["rigid"], algs["compensated"]
        res = point_to_point(setup, (float(r["desired_x"]), float(r["desired_y"])))
        th_r = np.array([float(r["theta1_deg"]), float(r["theta2_deg"])])
        th_c = np.array([float(c["theta1_deg"]), float(c["theta2_deg"])])
        np.testing.assert_allclose(np.degrees(res.rigid_q), th_r, atol=0.01)
        np.testing.assert_allclose(np.degrees(res.q - res.rigid_q), th_c - th_r, atol=0.1)
        assert res.status.name == "CONVERGED" and res.error <= setup.params.tolerance
        # the rigid command misses low, as measured
        assert res.rigid_pose[1] < float(r["desired_y"]) - 0.1


def test_arm_file_effects_reach_the_simulation(tmp_path, capsys):
    """An improved model (effects from the diagnosis) is simulated, not ignored."""
    text = (ROOT / "arms/feng3.yaml").read_text() + "effects:\n  - {effect: joint_offset, joint: 1, value: 0.5}\n"
    arm = tmp_path / "feng3.yaml"              # same name: runs on generated/feng3
    arm.write_text(text)
    assert main(["simulate", str(arm), "--target", "40", "20", "0", "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(["simulate", FENG3, "--target", "40", "20", "0", "--json"]) == 0
    b = json.loads(capsys.readouterr().out)
    # in the plant and in the controller derived from the file: the encoder is commanded 0.5 deg
    # short (true angle = encoder + offset), and the arm lands where the nominal one does
    assert a["rigid"]["q_deg"][0] - b["rigid"]["q_deg"][0] == pytest.approx(-0.5, abs=1e-9)
    assert a["rigid"]["phi_deg"] == pytest.approx(b["rigid"]["phi_deg"], abs=1e-6)
    assert a["compensated"]["status"] == "converged" and a["compensated"]["error"] <= 1e-6 * 55.0   # the loop's tolerance
