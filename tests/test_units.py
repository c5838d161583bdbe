"""Metric arms are compensated as inch arms are (issue 23): every tolerance relative to the reach.

The ROS rrbot two-link arm (links 0.9 m and 0.95 m between its joint axes and to the tool) in
metres, and the same arm rescaled to millimetres and to inches (lengths, EI, weights, gauges,
payload), derived into a scratch folder each and driven on the plant by the Python and the C
controller: the relative pose error is the same in every unit and at most 1e-6 of the reach, as
on the thesis' feng3.
"""
import math
import pathlib
import shutil

import numpy as np
import pytest

from flexarm import tolerances as tol
from flexarm.cli import main
from flexarm.derive.armfile import load_arm
from flexarm.runtime.cbinding import CController, build
from flexarm.sim.experiment import Setup, params_for, point_to_point

IN = 0.0254
LBF = 4.4482216152605
# unit name -> (length per m, force per N)
UNITS = {"m": (1.0, 1.0), "mm": (1000.0, 1.0), "in": (1 / IN, 1 / LBF)}
FORCE = {"m": "N", "mm": "N", "in": "lbf"}
PAYLOAD_N = 20.0
TARGETS_M = [(1.2, 0.8), (0.9, -0.6), (0.4, 1.3)]


def rrbot_yaml(unit: str) -> str:
    """rrbot (gazebo_ros_demos) as a flexible arm: aluminium 0.1 m square links (EI = E b^4/12
    with E = 70 GPa, scaled down by 1e3 so that 20 N bends them visibly), 2.7 kg/m."""
    m, f = UNITS[unit]
    ei = 70e9 * 0.1 ** 4 / 12 / 1e3 * f * m * m        # N m^2 -> force * length^2
    g = 0.1 * 0.1 * 2700 * 9.80665 / 100 * f / m         # N/m -> force / length
    links = []
    for L in (0.9, 0.95):
        links.append(f"""  - length: {L * m!r}
    EI: {ei!r}
    weight_per_length: {g!r}
    gauges:
      - {{at: {0.2 * L * m!r}, offset: {0.05 * m!r}}}
      - {{at: {0.7 * L * m!r}, offset: {0.05 * m!r}}}""")
    return (f"name: rrbot_{unit}\nunits: {{length: {unit}, force: {FORCE[unit]}, angle: deg}}\n"
            f"payload: {PAYLOAD_N * f!r}\nlinks:\n" + "\n".join(links) + "\n")


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    """unit -> (Setup, the derived folder), derived where a user would: ./generated/."""
    root = tmp_path_factory.mktemp("units")
    out = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        for unit in UNITS:
            src = root / f"rrbot_{unit}.yaml"
            src.write_text(rrbot_yaml(unit))
            assert main(["derive", str(src)]) == 0
            out[unit] = (Setup.of(load_arm(src)), root / "generated" / f"rrbot_{unit}")
    return out


def _run(setup, unit, controller=None):
    m, f = UNITS[unit]
    errs = []
    for x, y in TARGETS_M:
        res = point_to_point(setup, (x * m, y * m), PAYLOAD_N * f, controller=controller)
        assert res.status.name == "CONVERGED" and res.iterations >= 1
        errs.append((res.error / res.reach, res.rigid_error / res.reach))
    return np.array(errs)


def test_the_tolerance_is_relative_to_the_reach(arms):
    for unit, (setup, _) in arms.items():
        reach = sum(setup.arm.lengths)
        assert setup.params.reach == pytest.approx(1.85 * UNITS[unit][0], rel=1e-12)
        assert setup.controller().tolerance == pytest.approx(tol.POSE_TOLERANCE_REL * reach, rel=1e-12)


def test_compensated_alike_in_m_mm_and_in_in_python(arms):
    rel = {unit: _run(setup, unit) for unit, (setup, _) in arms.items()}
    for unit, e in rel.items():
        assert np.all(e[:, 1] > 1e-5), unit                  # the rigid command misses visibly ...
        assert np.all(e[:, 0] <= tol.POSE_TOLERANCE_REL), unit   # ... the loop does not
    # the same arm in three units: the same relative errors (rounding apart)
    np.testing.assert_allclose(rel["mm"], rel["m"], rtol=1e-3, atol=1e-12)
    np.testing.assert_allclose(rel["in"], rel["m"], rtol=1e-3, atol=1e-12)


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")
def test_compensated_alike_in_c(arms, tmp_path):
    for unit, (setup, folder) in arms.items():
        p = setup.params
        c = CController(build(folder, tmp_path / unit), folder.name, 2, p.require_Z(), p.gravity, -1,
                        reach=p.reach, tolerance=p.tolerance)
        py = _run(setup, unit)
        e = _run(setup, unit, controller=c)
        assert np.all(e[:, 0] <= tol.POSE_TOLERANCE_REL), unit
        np.testing.assert_allclose(e, py, rtol=1e-6, atol=1e-13)


def test_an_explicit_tolerance_wins(arms, tmp_path, capsys):
    """`controller: {tolerance}` in the file, and `simulate --tolerance`, in the file's unit."""
    src = tmp_path / "rrbot_m.yaml"
    src.write_text(rrbot_yaml("m") + "controller: {tolerance: 0.001}\n")
    arm = load_arm(src)
    assert arm.tolerance == 0.001
    setup = Setup(arm, arms["m"][0].plant, arms["m"][0].kin, params_for(arm))
    assert setup.controller().tolerance == 0.001
    assert setup.controller(tolerance=2e-3).tolerance == 2e-3


def test_simulate_prints_to_the_reach(arms, capsys, monkeypatch):
    """1.85 m: five decimals (1e-5 of the reach), so the rigid miss and the fix both show."""
    setup, folder = arms["m"]
    monkeypatch.chdir(folder.parent.parent)
    assert main(["simulate", setup.arm.path, "--target", "1.2", "0.8"]) == 0
    out = capsys.readouterr().out
    target, rigid, comp = (ln.split() for ln in out.splitlines()[:3])
    assert target[1:5] == ["x", "1.20000", "y", "0.80000"]
    assert comp[1:5] == ["x", "1.20000", "y", "0.80000"] and rigid[2:5:2] != comp[2:5:2]
    assert "converged:" in comp and "of the reach)" in out
