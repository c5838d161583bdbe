"""Commands and loaders that work from any folder (the quick half of tests/test_wheel.py, on the
clone's install): shipped arms by name, where `flexarm derive` writes, `kinematics.load` of a
folder written anywhere, the same one-line error from prove's worker processes."""
from __future__ import annotations

import json
import multiprocessing
from pathlib import Path

import numpy as np
import pytest

from flexarm import arms as shipped
from flexarm.cli import main
from flexarm.derive import codegen
from flexarm.derive.armfile import ArmFileError, load_arm
from flexarm.runtime import kinematics as rk
from tests.support import REPO


def test_every_shipped_arm_loads_by_name_and_is_the_file_in_arms(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert shipped.names() == sorted(p.stem for p in (REPO / "arms").glob("*.yaml"))
    for name in shipped.names():
        arm = load_arm(name)
        assert arm.name == name and arm.source_bytes == (REPO / "arms" / f"{name}.yaml").read_bytes()


def test_a_file_in_the_current_folder_wins_over_a_shipped_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "feng3").write_text((REPO / "arms" / "feng2.yaml").read_text())
    assert load_arm("feng3").name == "feng2"


def test_an_unknown_name_lists_the_shipped_ones(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ArmFileError, match="nor is it a shipped arm: alu_bar, .*feng3"):
        load_arm("feng9")
    with pytest.raises(ArmFileError) as e:          # a path stays a path: no list
        load_arm("x/feng9.yaml")
    assert "shipped" not in str(e.value)
    assert main(["zconstants", "feng9"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("flexarm zconstants: feng9: cannot read")


def test_arms_command_lists_them(capsys):
    assert main(["arms", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    by = {a["name"]: a for a in out["arms"]}
    assert set(by) == set(shipped.names())
    assert by["feng3"]["links"] == 3 and by["feng3"]["simulate"]
    assert not by["feng2"]["simulate"]                  # identified Z only: no plant


def test_simulate_takes_a_name(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "feng3", "--target", "40", "20", "0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["compensated"]["status"] == "converged"


def test_derive_default_folder(tmp_path, monkeypatch):
    """Inside the clone the committed generated/, from any subfolder too; elsewhere ./generated."""
    monkeypatch.chdir(REPO / "tests")
    assert codegen.default_out() == codegen.GENERATED
    monkeypatch.chdir(tmp_path)
    assert codegen.default_out() == tmp_path.resolve() / "generated"


def test_derive_outside_the_clone_writes_here_and_loads_from_there(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    text = (REPO / "arms" / "feng2.yaml").read_text().replace("name: feng2", "name: mine2")
    (tmp_path / "mine2.yaml").write_text(text)
    assert main(["derive", "mine2.yaml"]) == 0
    err = capsys.readouterr().err
    out = tmp_path / "generated" / "mine2"
    assert str(out) in err and "load('generated/mine2')" in err
    assert "pyproject" not in err                       # the clone's packaging note does not apply
    kin = rk.load("mine2")
    assert kin.module.__file__ == str((out / "kinematics.py").resolve())
    assert rk.load(out).module is kin.module and rk.load(out / "kinematics.py").module is kin.module
    assert rk.derived()["mine2"] == Path("generated/mine2")
    from flexarm.runtime import params as rp
    from flexarm.runtime.controller import Controller
    ctl = Controller.from_generated(out)                # kinematics.py and params.py from there
    assert ctl.kin.module is kin.module
    np.testing.assert_array_equal(ctl.Z, rp.load("feng2").Z)
    shipped_kin = rk.load("feng2")                      # same lengths: the same numbers
    q = np.array([0.3, -0.7])
    D, T = np.array([0.1, 0.02]), np.array([0.003, 0.001])
    np.testing.assert_array_equal(kin.fk(q, D, T), shipped_kin.fk(q, D, T))


def test_load_of_a_committed_folder_is_the_package_module(monkeypatch):
    monkeypatch.chdir(REPO)
    import flexarm.generated.feng3.kinematics as pkg
    assert rk.load("feng3").module is pkg
    assert rk.load("generated/feng3").module is pkg
    assert rk.load(REPO / "generated" / "feng3").module is pkg


def test_load_of_nothing_says_so(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ModuleNotFoundError, match="flexarm derive nope.yaml"):
        rk.load("nope")
    with pytest.raises(ModuleNotFoundError, match="no kinematics.py there"):
        rk.load(tmp_path / "empty")


@pytest.mark.skipif(multiprocessing.get_start_method() != "fork",
                    reason="the failing arm set is patched in the parent and inherited by fork")
def test_prove_workers_give_the_same_one_line_error(monkeypatch, capsys):
    from flexarm.diagnose.proofs import generate as G

    def broken():
        raise ArmFileError("bad.yaml", 3, "links[0].EI", "not a number")
    from flexarm.diagnose.proofs import prove as P
    monkeypatch.setattr(G, "arms", broken)
    P.arm_set.cache_clear()              # the arms another test loaded in this process
    argv = ["prove", "--cases", "2", "--nulls", "0", "--corrupted", "0", "--pairs", "0",
            "--aliased", "0", "--quiet"]
    errs = []
    for jobs in ("1", "2"):
        assert main([*argv, "--jobs", jobs]) == 2
        errs.append(capsys.readouterr().err)
    assert errs[0] == errs[1] == "flexarm prove: bad.yaml:3: links[0].EI: not a number\n"


def test_demo_from_another_folder(tmp_path, monkeypatch, capsys):
    """`flexarm demo` reads only what the package ships (arms, thesis tables)."""
    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--out", "d"]) == 0
    out = capsys.readouterr().out
    assert "Tables X and XI" in out and "Second-order plant" in out
    assert {"tables.txt", "tables.json", "fig16_path_mode.png", "two_link_motion.png"} <= {
        p.name for p in (tmp_path / "d").iterdir()}


def test_demo_out_that_cannot_be_made_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("")
    assert main(["demo", "--out", "file/d"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--out file/d" in err
