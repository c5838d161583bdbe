"""URDFs as robots ship them (issue 23 item 3), each on a small file of the same shape in
tests/urdf/: Drake's acrobot (a default namespace, an undeclared `world`, a chain ending in a
revolute joint: --tool-offset), rrbot (a camera and a laser on the last link: --tool), a
horizontal arm (gravity: none, and nothing bends it). The base frame written into the arm file
maps the arm's poses back onto the URDF's, checked against yourdfpy's forward kinematics."""
from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm import conventions as cv
from flexarm.derive import urdf_import as U
from flexarm.derive.armfile import loads_arm
from flexarm.errors import InputError
from tests.support import URDFS, import_urdf_cli


def test_a_namespaced_root_and_an_implicit_world(capsys):
    text, links, notes = U.import_urdf(URDFS / "acrobot_drake.urdf", units="m", EI=1e3, tool_offset=(0, 0, -2))
    arm = loads_arm(text)
    assert arm.name == "acrobot" and arm.lengths == pytest.approx((1.0, 2.0), abs=1e-15)
    # 1 kg each, centres at the middles: uniform weights, no tip weight
    assert [float(k.weight.segments[0].expr) * k.length for k in arm.links] == pytest.approx([9.80665] * 2)
    assert all(k.tip_weight == 0 for k in arm.links)
    assert any("'world' is not declared" in n for n in notes)
    assert arm.base_frame["origin"] == pytest.approx((0.0, 0.15, 2.0))
    # without the tool offset the chain has no tool point: the message says what to give
    res = import_urdf_cli(capsys, URDFS / "acrobot_drake.urdf")
    assert res.returncode == 2 and "lower_link" in res.stderr and "tool" in res.stderr


def test_rrbot_names_its_tool(capsys):
    res = import_urdf_cli(capsys, URDFS / "rrbot.urdf", "--units", "m")
    assert res.returncode == 2 and "joint 'camera_joint'" in res.stderr and "--tool LINK" in res.stderr
    arm = loads_arm(U.import_urdf(URDFS / "rrbot.urdf", "m", 1e3, tool="hokuyo_link")[0])
    assert arm.lengths == pytest.approx((0.9, 0.975), abs=1e-15)
    arm = loads_arm(U.import_urdf(URDFS / "rrbot.urdf", "m", 1e3, tool="link3", tool_offset=(0, 0, 0.95))[0])
    assert arm.lengths == pytest.approx((0.9, 0.95), abs=1e-15)
    # the base frame: joint 1 1.95 m up, flexarm x = -URDF x, y = URDF z
    bf = arm.base_frame
    assert bf["origin"] == pytest.approx((0.0, 0.1, 1.95)) and bf["urdf_link"] == "world"
    assert bf["x"] == pytest.approx((-1, 0, 0)) and bf["y"] == pytest.approx((0, 0, 1))
    for tool, words in (("link1", "moves below the tool link"), ("nowhere", "no link named 'nowhere'")):
        with pytest.raises(InputError, match=words):
            U.import_urdf(URDFS / "rrbot.urdf", "m", 1e3, tool=tool)
    res = import_urdf_cli(capsys, URDFS / "rrbot.urdf", "--tool", "nowhere")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1


def test_tip_weights_say_where_they_came_from():
    text, links, notes = U.import_urdf(URDFS / "rrbot.urdf", "m", 1e3, tool="hokuyo_link")
    assert "# Tip weights: lumped where a body's centre of mass is off its link's middle" in text
    assert any("kg lumped at the root" in n for n in links[1].notes)
    assert text.endswith("\n") and not text.endswith("\n\n")


def test_the_base_frame_maps_poses_back_onto_the_urdf():
    """origin + x X + y Y (m) is the tool point yourdfpy's scene graph gives at random angles."""
    import yourdfpy
    text, mapped, _ = U.import_urdf(URDFS / "rrbot.urdf", "m", 1e3, tool="hokuyo_link")
    arm = loads_arm(text)
    bf = {k: np.array(v) for k, v in arm.base_frame.items() if k != "urdf_link"}
    model = yourdfpy.URDF.load(str(URDFS / "rrbot.urdf"), build_scene_graph=True, load_meshes=False)
    rng = np.random.default_rng(23)
    for _ in range(10):
        q = rng.uniform(-3, 3, 2)
        model.update_cfg({"joint1": q[0], "joint2": q[1]})
        want = model.get_transform("hokuyo_link", "world")[:3, 3]
        qf = [k.sign * qi + k.offset for k, qi in zip(mapped, q)]
        x, y, _ = cv.forward(qf, np.zeros(2), np.zeros(2), arm.lengths)
        got = bf["origin"] + x * bf["x"] + y * bf["y"]
        # joint 2 sits 0.1 m beside joint 1 along the axis: the plane's offset, dropped
        np.testing.assert_allclose(got[[0, 2]], want[[0, 2]], rtol=0, atol=1e-12)


def test_a_horizontal_arm_is_gravity_none_and_nothing_bends_it():
    from flexarm.sim.plant import Plant
    text, links, notes = U.import_urdf(URDFS / "scara.urdf", "m", 50.0, gauges=(0.2, 0.7, 0.01))
    arm = loads_arm(text)
    assert "gravity: none" in text and arm.horizontal and arm.gravity == (0.0, 0.0)
    assert arm.lengths == pytest.approx((0.4, 0.3))
    st = Plant(arm).solve(np.radians([[30.0, -40.0], [-70.0, 100.0]]), 25.0)    # a heavy payload
    assert np.all(st.D == 0) and np.all(st.dth == 0) and np.all(st.strains == 0)
    x, y, _ = cv.forward(np.radians([30.0, -40.0]), np.zeros(2), np.zeros(2), arm.lengths)
    assert st.pose[0, :2] == pytest.approx((x, y), abs=1e-15)


def test_gravity_none_is_read_and_checked():
    base = "name: h\nlinks:\n  - {length: 1.0, EI: 10.0, weight_per_length: 0.5}\n"
    assert loads_arm(base + "gravity: none\n").horizontal
    assert not loads_arm(base).horizontal
    with pytest.raises(InputError, match="gravity: expected two numbers"):
        loads_arm(base + "gravity: nothing\n")


def test_fk_documents_the_base_frame(tmp_path):
    """The derived kinematics say where their pose sits in the URDF (Python and C)."""
    from flexarm.cli import main
    text, _, _ = U.import_urdf(URDFS / "rrbot.urdf", "m", 2e3, tool="hokuyo_link", gauges=(0.2, 0.7, 0.05))
    (tmp_path / "rr.yaml").write_text(text)
    assert main(["derive", str(tmp_path / "rr.yaml"), "--out", str(tmp_path / "gen")]) == 0
    py = (tmp_path / "gen" / "rrbot" / "kinematics.py").read_text()
    h = (tmp_path / "gen" / "rrbot" / "rrbot.h").read_text()
    for doc in (py, h):
        flat = " ".join(doc.replace("*", " ").split())
        assert "sits at (0, 0.1, 1.95) m of the URDF's link world, x along (-1, 0, 0), y along (0, 0, 1)" in flat
