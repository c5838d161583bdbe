"""`flexarm import-urdf`: Table IX's arm written as a URDF (metres, kilograms) comes back as
arms/feng3.yaml; the joint-angle map agrees with yourdfpy's own forward kinematics; every
refusal names its joint; bad URDF gives one line and exit 2."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from flexarm import conventions as cv
from flexarm.derive import urdf_import as U
from flexarm.derive.armfile import ArmFileError, load_arm, loads_arm
from tests.support import FENG3_EI, REPO, chain_urdf, cli, import_urdf_cli, table_ix_links

def test_table_ix_comes_back_as_feng3(tmp_path, capsys):
    src = tmp_path / "table_ix.urdf"
    src.write_text(chain_urdf(table_ix_links()))
    res = import_urdf_cli(capsys, src, "--units", "in", "--out", tmp_path / "t9.yaml")
    assert res.returncode == 0, res.stderr
    data = yaml.safe_load((tmp_path / "t9.yaml").read_text())
    feng3 = load_arm(REPO / "arms" / "feng3.yaml")
    assert len(data["links"]) == 3
    for mine, ref in zip(data["links"], feng3.links):
        assert abs(mine["length"] - ref.length) <= 1e-9
        w_ref = float(ref.weight(np.array([0.0]))[0])         # 0.0975*pi*0.5**2 lbf/in
        assert abs(mine["weight_per_length"] / w_ref - 1) <= 0.005
        assert "tip_weight" not in mine                        # the centre is at the middle
        assert mine["EI"].startswith("FILL IN:")
    print(f"\nTable IX via URDF: lengths {[k['length'] for k in data['links']]}, weight per length "
          f"{data['links'][0]['weight_per_length']:.9g} vs feng3 {float(feng3.links[0].weight(np.array([0.0]))[0]):.9g} lbf/in")
    # the placeholder is refused by the reader, naming the field
    with pytest.raises(ArmFileError, match=r"links\[0\]\.EI: not filled in"):
        load_arm(tmp_path / "t9.yaml")
    derive = cli(["derive", tmp_path / "t9.yaml", "--out", tmp_path / "gen"], REPO)
    assert derive.returncode == 2 and len(derive.stderr.strip().splitlines()) == 1
    assert "t9.yaml:" in derive.stderr and "links[0].EI" in derive.stderr


def test_with_ei_it_derives_and_simulates_as_feng3(tmp_path, capsys):
    src = tmp_path / "table_ix.urdf"
    src.write_text(chain_urdf(table_ix_links()))
    out = tmp_path / "t9.yaml"
    res = import_urdf_cli(capsys, src, "--EI", repr(FENG3_EI), "--gauges", "0.2", "0.7", "0.5", "--out", out)
    assert res.returncode == 0, res.stderr
    arm = load_arm(out)
    assert [k.EI.segments[0].expr for k in arm.links] == pytest.approx([FENG3_EI] * 3)
    derive = cli(["derive", out, "--out", tmp_path / "gen"], REPO)
    assert derive.returncode == 0, derive.stderr
    assert (tmp_path / "gen" / "table_ix" / "manifest.json").exists()

    def simulate(path):
        r = cli(["simulate", path, "--target", "40", "20", "0", "--payload", "10", "--json"], REPO)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    mine, ref = simulate(out), simulate(REPO / "arms" / "feng3.yaml")
    assert mine["compensated"]["status"] == ref["compensated"]["status"] == "converged"
    # same geometry, weights within 0.5 %: the rigid command's error (the deflection) too
    for k in ("x", "y"):
        dev_mine = mine["rigid"][k] - mine["target"][["x", "y"].index(k)]
        dev_ref = ref["rigid"][k] - ref["target"][["x", "y"].index(k)]
        assert dev_mine == pytest.approx(dev_ref, rel=0.01)


def test_without_gauges_simulate_says_what_is_missing(tmp_path, capsys):
    src = tmp_path / "table_ix.urdf"
    src.write_text(chain_urdf(table_ix_links()))
    out = tmp_path / "t9.yaml"
    assert import_urdf_cli(capsys, src, "--EI", "490873.85", "--out", out).returncode == 0
    from flexarm.cli import main
    assert main(["simulate", str(out), "--target", "40", "20", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "t9.yaml: links[0].gauges: missing" in err[0], err


def test_joint_map_agrees_with_yourdfpy_forward_kinematics(tmp_path):
    """Offsets at zero (rpy, bent origins), an axis the other way, links stacked along the axis:
    the tool point from yourdfpy's scene graph at random angles is flexarm's FK of the mapped ones."""
    import yourdfpy
    links = [{"joint": "a", "origin": (0.1, 0.0, 0.0), "rpy": (0, 0.4, 0), "axis": (0, 1, 0), "mass": 1.0,
              "com": (0.2, 0, 0)},
             {"joint": "b", "origin": (0.5, 0.05, 0.1), "rpy": (0, -0.9, 0), "axis": (0, -1, 0), "mass": 0.5,
              "com": (0.15, 0, 0)},
             {"joint": "c", "origin": (0.3, -0.02, -0.1), "axis": (0, 1, 0), "mass": 0.2, "com": (0.1, 0, 0)}]
    src = tmp_path / "bent.urdf"
    src.write_text(chain_urdf(links, tool=(0.2, 0.0, 0.05)))
    text, mapped, notes = U.import_urdf(src, units="m", EI=1.0)
    arm = loads_arm(text)
    assert [k.sign for k in mapped] == [-1, 1, -1]
    model = yourdfpy.URDF.load(str(src), build_scene_graph=True, load_meshes=False)
    base = model.get_transform("l_a", "world")[:3, 3]
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(-2, 2, 3)
        model.update_cfg(dict(zip("abc", q)))
        p = model.get_transform("tool0", "world")[:3, 3] - base
        qf = [k.sign * qi + k.offset for k, qi in zip(mapped, q)]
        x, y, _ = cv.forward(qf, np.zeros(3), np.zeros(3), arm.lengths)
        assert y == pytest.approx(p[2], abs=1e-12)                    # y is up
        assert math.hypot(x, y) == pytest.approx(math.hypot(p[0], p[2]), abs=1e-12)
        assert x == pytest.approx(p[0], abs=1e-12)                    # link 1 points to +x


def test_centre_of_mass_off_the_middle_keeps_total_and_centre(tmp_path):
    L = 1.0
    links = [{"joint": "j1", "mass": 2.0, "com": (0.75 * L, 0, 0), "length": L},
             {"joint": "j2", "origin": (L, 0, 0), "mass": 1.0, "com": (0.125, 0, 0), "length": 0.5}]
    src = tmp_path / "off.urdf"
    src.write_text(chain_urdf(links))
    text, mapped, _ = U.import_urdf(src, units="m", EI=1.0)
    g = U.STANDARD_GRAVITY
    a, b = loads_arm(text).links
    # link 2 (centre at 1/4): a uniform part over it and a lump at its root = link 1's tip
    w2 = b.weight.segments[0].expr
    root = 1.0 * g - float(w2) * 0.5
    assert float(w2) * 0.5 * 0.25 == pytest.approx(1.0 * g * 0.125)  # the centre about joint 2
    # link 1 (centre at 3/4): uniform plus a tip weight, total and centre kept
    w1 = float(a.weight.segments[0].expr)
    tip_own = a.tip_weight - root
    assert w1 * L + tip_own == pytest.approx(2.0 * g)
    assert (w1 * L * L / 2 + tip_own * L) / (2.0 * g) == pytest.approx(0.75 * L)
    assert b.tip_weight == 0.0


def test_horizontal_plane_writes_no_weight(tmp_path):
    links = [{"joint": "j1", "axis": (0, 0, 1), "mass": 1.0, "com": (0.25, 0, 0), "length": 0.5},
             {"joint": "j2", "origin": (0.5, 0, 0), "axis": (0, 0, 1), "mass": 1.0, "com": (0.2, 0, 0),
              "length": 0.4}]
    src = tmp_path / "scara.urdf"
    src.write_text(chain_urdf(links))
    text, _, notes = U.import_urdf(src, units="m", EI=1.0)
    arm = loads_arm(text)
    assert arm.lengths == pytest.approx((0.5, 0.4))
    assert all(k.weight.is_zero and k.tip_weight == 0 for k in arm.links)
    assert any("horizontal" in n for n in notes)


REFUSALS = {
    "non-planar": ({1: {"axis": (0, 0, 1)}}, "joint 'joint2'", "not planar"),
    "prismatic": ({1: {"type": "prismatic"}}, "joint 'joint2'", "prismatic"),
    "floating": ({2: {"type": "floating"}}, "joint 'joint3'", "floating"),
    "slanted plane": ({0: {"axis": (0, 0.8, 0.6)}, 1: {"axis": (0, 0.8, 0.6)}, 2: {"axis": (0, 0.8, 0.6)}},
                      "joint 'joint1'", "from vertical"),
}


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_refusals_name_the_joint(tmp_path, capsys, case):
    changes, joint, words = REFUSALS[case]
    links = table_ix_links()
    for i, ch in changes.items():
        links[i].update(ch)
    src = tmp_path / "r.urdf"
    src.write_text(chain_urdf(links))
    _refused(capsys, src, joint, words)


def test_branch_is_refused_naming_the_joint(tmp_path, capsys):
    extra = ('  <joint name="second_arm" type="revolute"><parent link="l_joint1"/><child link="other"/>'
             '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>\n'
             '  <link name="other"/>')
    src = tmp_path / "branch.urdf"
    src.write_text(chain_urdf(table_ix_links(), extra=extra))
    _refused(capsys, src, "joint 'second_arm'", "branch")


def test_a_fixed_sensor_frame_is_no_branch(tmp_path):
    """A camera fixed to link 2 joins that link's body (its mass too), not a branch."""
    extra = ('  <joint name="camera_mount" type="fixed"><parent link="l_joint2"/><child link="camera"/>'
             '<origin xyz="0.254 0 0"/></joint>\n  <link name="camera"><inertial><origin xyz="0 0 0"/>'
             '<mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>'
             '</inertial></link>')
    src = tmp_path / "cam.urdf"
    src.write_text(chain_urdf(table_ix_links(), extra=extra))
    text, mapped, _ = U.import_urdf(src, units="m", EI=1.0)
    link2 = loads_arm(text).links[1]
    m2 = table_ix_links()[1]["mass"] + 0.1                        # centre still at the middle
    assert float(link2.weight.segments[0].expr) * 0.508 == pytest.approx(m2 * U.STANDARD_GRAVITY)


def test_no_tool_frame_is_refused_naming_the_last_link(tmp_path, capsys):
    src = tmp_path / "notool.urdf"
    src.write_text(chain_urdf(table_ix_links(), tool=False))
    _refused(capsys, src, "link 'l_joint3'", "tool")


BAD = {
    "not XML": ("<robot name='x'><link name='a'></robot>", ":1: ", "not well-formed"),
    "bad number": (None, "joint 'joint2'", "not a plain finite decimal"),
    "unknown link": (None, "joint 'joint3'", "does not define"),
    "doctype": ('<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY a "aaaa">]>\n<robot name="x"/>',
                ":2: ", "DOCTYPE"),        # the line of the DOCTYPE (was 1: the whole file)
    "mimic": (None, "joint 'joint3'", "mimic"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_urdf_is_one_line_and_exit_2(tmp_path, capsys, case):
    text, where, words = BAD[case]
    good = chain_urdf(table_ix_links())
    if case == "bad number":
        text = good.replace('xyz="0.762 0.0 0.0"', 'xyz="0.762 0.0 zero"', 1)
        assert text != good
    elif case == "unknown link":
        text = good.replace('<parent link="l_joint2"/>', '<parent link="l_joint_2"/>', 1)
    elif case == "mimic":
        text = good.replace('<axis xyz="0.0 1.0 0.0"/><limit lower="-3.1" upper="3.1" effort="100" '
                            'velocity="1"/></joint>\n  <link name="l_joint3">',
                            '<axis xyz="0.0 1.0 0.0"/><mimic joint="joint2"/></joint>\n  <link name="l_joint3">', 1)
        assert "mimic" in text
    src = tmp_path / "bad.urdf"
    src.write_text(text)
    _refused(capsys, src, where, words)


def test_bad_command_line_values_exit_2(tmp_path, capsys):
    src = tmp_path / "t.urdf"
    src.write_text(chain_urdf(table_ix_links()))
    for args, words in ((("--EI", "-3"), "--EI"), (("--EI", "stiff"), "--EI"),
                        (("--gauges", "0.2", "0.2", "0.5"), "--gauges"),
                        ((), "cannot read")):
        res = import_urdf_cli(capsys, src if args else tmp_path / "missing.urdf", *args)
        assert res.returncode == 2 and words in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr


def _refused(capsys, src, where, words):
    res = import_urdf_cli(capsys, src, "--out", src.with_suffix(".yaml"))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert str(src.name) in lines[0] and where in lines[0] and words in lines[0], lines[0]
    assert not src.with_suffix(".yaml").exists()
