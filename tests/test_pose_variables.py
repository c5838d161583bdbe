"""The one table of per-pose variables (flexarm/pose_variables.py): names, order, values by hand."""
from types import SimpleNamespace

import numpy as np

from flexarm.derive.armfile import load_arm
from flexarm.diagnose import open_search as OS
from flexarm.diagnose.model import RecordingModel
from flexarm.diagnose.recording import parse_recording
from flexarm.pose_variables import joint_angles, pose_variables
from flexarm.vocabulary import shown
from tests.support import feng3_recording


def test_the_table_in_the_grammars_order_with_values_by_hand():
    q = np.array([[10.0, -40.0, 20.0], [12.0, -30.0, 25.0], [11.0, -30.0, 30.0]])
    tau = np.arange(9.0).reshape(3, 3)
    t = pose_variables(q, tau=tau, history={"dir1": [0, 1, -1], "dir2": [0, 1, 0], "dir3": [0, 1, 1]},
                       payload=5.0, sample=[1, 2, 3], columns={"temperature": [20.0, 21.0, 22.0]})
    assert list(t) == ["q1", "q2", "q3", "tau1", "tau2", "tau3", "phi1", "phi2", "phi3",
                       "dir1", "dir2", "dir3", "payload", "sample", "temperature"]
    assert np.array_equal(t["phi3"], [10 - 40 + 20, 12 - 30 + 25, 11 - 30 + 30])    # q1 + q2 + q3
    assert np.array_equal(t["phi1"], q[:, 0]) and np.array_equal(t["tau2"], [1.0, 4.0, 7.0])
    assert np.array_equal(t["payload"], [5.0, 5.0, 5.0]) and np.array_equal(t["dir1"], [0.0, 1.0, -1.0])
    assert joint_angles(t) == ["q1", "q2", "q3"]


def test_a_column_replaces_a_variable_of_its_name_and_a_single_pose_broadcasts():
    t = pose_variables(np.array([10.0, -40.0]), phi=False, payload=2.0, sample=1.0, columns={"sample": 7.0})
    assert list(t) == ["q1", "q2", "payload", "sample"]
    assert t["sample"].shape == () and float(t["sample"]) == 7.0 and float(t["payload"]) == 2.0


def test_reports_print_a_torque_as_conventions_do():
    assert [shown(v) for v in ("tau2", "q1", "phi3", "dir1", "temperature", "tau_2")] == \
        ["tau_2", "q1", "phi3", "dir1", "temperature", "tau_2"]


def test_the_structure_test_smooths_over_the_tables_variables_in_its_order():
    """The smoother test keeps the first of equal shares: its variables' order is part of its
    result (angles, torques, payload, order, extra columns; no phi, no dir: docs/adr/0016)."""
    arm = load_arm("feng3")
    model = RecordingModel(arm, parse_recording(feng3_recording(arm, 2, N=40), arm, path="r.csv"))
    v = OS.test_variables(model, SimpleNamespace(physics=model.base))     # a fit: what its physics gives
    assert list(v) == ["q1", "q2", "q3", "tau1", "tau2", "tau3", "payload", "sample", "temperature"]
    assert np.allclose(v["q2"], np.degrees(model.rec.q[:, 1]))
    assert np.allclose(v["tau3"], model.state(model.base).tau[:, 2])
    assert list(model.variables())[:6] == ["q1", "q2", "q3", "tau_1", "tau_2", "tau_3"]

