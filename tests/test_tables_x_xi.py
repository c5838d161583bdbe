"""Thesis Tables X and XI: the rigid command on the flexible plant, and the Fig. 13 loop."""
import csv
import math
import pathlib

import pytest

from flexarm import tolerances as tol
from flexarm.data import thesis_table
from flexarm.derive.armfile import load_arm
from flexarm.sim.experiment import Setup, point_to_point

TABLE = thesis_table("table10_11_simulation_point_to_point.csv")
ROWS = list(csv.DictReader(TABLE.open()))
PRINTED_IN, PRINTED_DEG = 0.01, 0.01          # the acceptance: the tables' printed precision


@pytest.fixture(scope="module")
def setup():
    return Setup.of(load_arm(pathlib.Path(__file__).resolve().parents[1] / "arms/feng3.yaml"), branch=-1)


@pytest.mark.parametrize("row", ROWS, ids=lambda r: f"P{r['payload_lbf']}-pt{r['point']}")
def test_rigid_and_compensated(setup, row):
    target = (float(row["desired_x"]), float(row["desired_y"]), math.radians(float(row["desired_phi_deg"])))
    res = point_to_point(setup, target, float(row["payload_lbf"]))
    x, y, phi = res.rigid_pose
    assert abs(x - float(row["uncompensated_x"])) <= PRINTED_IN
    assert abs(y - float(row["uncompensated_y"])) <= PRINTED_IN
    assert abs(math.degrees(phi) - float(row["uncompensated_phi_deg"])) <= PRINTED_DEG
    assert res.status.name == "CONVERGED"
    assert 1 <= res.iterations <= 5
    assert res.error <= setup.params.tolerance          # the pose the plant really reaches
    assert abs(res.pose[0] - float(row["compensated_x"])) <= PRINTED_IN
    assert abs(res.pose[1] - float(row["compensated_y"])) <= PRINTED_IN
    # the rigid command is the rigid IK: q2 < 0 (the thesis' branch)
    assert res.rigid_q[1] < 0


@pytest.mark.parametrize("row", ROWS, ids=lambda r: f"P{r['payload_lbf']}-pt{r['point']}")
def test_predictive_needs_no_more_iterations(setup, row):
    target = (float(row["desired_x"]), float(row["desired_y"]), 0.0)
    base = point_to_point(setup, target, float(row["payload_lbf"]))
    pred = point_to_point(setup, target, float(row["payload_lbf"]), predictive=True)
    assert pred.status.name == "CONVERGED" and pred.error <= setup.params.tolerance
    assert pred.iterations <= base.iterations


def test_undeflected_geometry_misses_table_xi(setup):
    """One pass of the fixed point = loads on the undeflected geometry: misses Table XI beyond its
    printed precision (thesis README), so the deflected-geometry equilibrium is what matters."""
    from flexarm.runtime.statics import equilibrium
    worst = 0.0
    for row in ROWS:
        target = (float(row["desired_x"]), float(row["desired_y"]), 0.0)
        q = setup.controller().rigid_command(target)
        eq = equilibrium(setup.plant.model, q, float(row["payload_lbf"]), max_iter=1)
        worst = max(worst, abs(math.degrees(eq.pose[2]) - float(row["uncompensated_phi_deg"])))
    assert worst > 3 * PRINTED_DEG
