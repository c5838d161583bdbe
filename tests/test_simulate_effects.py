"""`flexarm simulate` on an arm file with effects and terms: the controller is the one derived from
that very file (flexarm.sim.derived), so it compensates what the plant does; what it cannot model
it says, and the compensated error shows it."""
import json
import math

import numpy as np
import pytest
import yaml

from flexarm import tolerances as tol
from flexarm.derive.armfile import load_arm
from flexarm.runtime.controller import pose_error
from flexarm.sim import experiment as ex
from flexarm.sim.plant import Plant
from tests.support import cli

TARGET = (40.0, 20.0, 0.0)
REACH = 55.0                                 # feng3's
TOLERANCE = tol.POSE_TOLERANCE_REL * REACH   # the loop's default


def _arm_file(tmp_path, effects, name="arm.yaml"):
    data = yaml.safe_load(load_arm("feng3").source_bytes)
    data["effects"] = effects
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _simulate(path, *extra, cwd):
    return cli(["simulate", path, "--target", *TARGET, "--payload", "10", "--json", *extra], cwd)


def test_a_joint_offset_in_the_arm_file_is_compensated(tmp_path):
    path = _arm_file(tmp_path, [{"effect": "joint_offset", "joint": 2, "value": 0.2}])
    out = _simulate(path, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "does not model" not in out.stderr
    got = json.loads(out.stdout)["compensated"]
    assert got["status"] == "converged" and got["error"] <= TOLERANCE
    # the nominal controller on the same plant misses by what 0.2 deg at joint 2 moves the tool
    arm = load_arm(path)
    nominal = ex.Setup.of(load_arm("feng3"), plant=Plant(arm))
    res = ex.point_to_point(nominal, TARGET, 10.0)
    z = np.zeros(3)
    moved = pose_error(nominal.kin.fk(res.q + [0, math.radians(0.2), 0], z, z), nominal.kin.fk(res.q, z, z),
                       True, REACH)
    assert res.error == pytest.approx(moved, rel=0.05) and res.error > 100 * TOLERANCE


def test_a_column_term_needs_its_input_and_is_compensated_with_it(tmp_path):
    path = _arm_file(tmp_path, [{"effect": "thermal_expansion", "link": 2, "quantity": "link_length",
                                 "expression": "0.002*(temperature - 20)"}])
    out = _simulate(path, cwd=tmp_path)
    assert out.returncode == 2 and "temperature" in out.stderr and "--input" in out.stderr
    assert "Traceback" not in out.stderr
    out = _simulate(path, "--input", "temperature=45", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["compensated"]["error"] <= TOLERANCE


def test_what_the_controller_cannot_model_is_said_and_shows(tmp_path):
    path = _arm_file(tmp_path, [{"effect": "drift", "joint": 1, "quantity": "joint_angle",
                                 "expression": "0.001*(sample - 50)"}])
    out = _simulate(path, "--input", "sample=200", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "does not model drift" in out.stderr and "sample" in out.stderr
    # 0.15 deg at joint 1 that no controller knows of: the compensated pose misses by it
    assert json.loads(out.stdout)["compensated"]["error"] > 100 * TOLERANCE


@pytest.mark.parametrize("bad", ["temperature", "=3", "temperature=abc", "temperature=nan"])
def test_bad_inputs_exit_2(tmp_path, bad):
    path = _arm_file(tmp_path, [{"effect": "joint_offset", "joint": 2, "value": 0.2}])
    out = _simulate(path, "--input", bad, cwd=tmp_path)
    assert out.returncode == 2 and "--input" in out.stderr and "Traceback" not in out.stderr, out.stderr
