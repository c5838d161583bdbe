"""flexarm installed as a user gets it, not the clone: the sdist is built from the tracked files,
the wheel from that sdist (what `pip install flexarm` installs), the wheel goes into a fresh venv,
and every command runs there from a folder outside the clone. Nothing may be written inside
site-packages.

Slow (a venv and its dependencies, from the pip cache or PyPI): marked `wheel`, built once per
session. `make test` (and so CI) runs it; `pytest -m "not wheel"` leaves it out while developing.
"""
from __future__ import annotations

import fnmatch
import json
import os
import shutil
import subprocess
import sys
import tarfile
import textwrap
import tomllib
import zipfile
from pathlib import Path
from types import SimpleNamespace

import pytest

from tests.support import MAPPED

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.wheel
HANG = 1800                 # seconds: a guard against a hung subprocess, not a speed assertion
# what the package must carry: its code and what pyproject's package-data names
PACKAGE_DATA = ["*.py", *tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["*"]]

ARM4 = """\
# A new four-link arm (not shipped): its IK is numeric (redundant in x, y, phi).
name: my4
units: {length: in, force: lbf, angle: deg}
payload: 5.0
links:
"""
for _L in (20.0, 15.0, 10.0, 5.0):
    ARM4 += (f"  - {{length: {_L}, EI: \"10e6*pi*0.5**4/4\", weight_per_length: \"0.0975*pi*0.5**2\",\n"
             f"     gauges: [{{at: {0.2 * _L:g}, offset: 0.5}}, {{at: {0.7 * _L:g}, offset: 0.5}}]}}\n")


def _tracked() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True)
    except (OSError, subprocess.CalledProcessError):       # not a git checkout: everything but builds
        skip = {".venv", "build", "dist", ".git", "__pycache__", ".pytest_cache", ".hypothesis"}
        return [p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*")
                if p.is_file() and not skip & set(p.relative_to(ROOT).parts)
                and ".egg-info" not in p.as_posix()]
    return [f for f in out.stdout.decode().split("\0") if f and (ROOT / f).is_file()]


def _snapshot(folder: Path) -> dict:
    """Every file and folder below `folder` with its size and modification time."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for n in dirnames + filenames:
            p = Path(dirpath, n)
            st = p.lstat()
            out[p.relative_to(folder).as_posix()] = (st.st_size, st.st_mtime_ns)
    return out


def _env(tmp: Path) -> dict:
    # PYTHONDONTWRITEBYTECODE too: the install is not byte-compiled, and without caches every
    # command would compile SymPy and the rest again
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONSTARTUP", "PYTHONDONTWRITEBYTECODE")}
    env["MPLBACKEND"] = "Agg"
    env["MPLCONFIGDIR"] = str(tmp / "mpl")
    return env


def _run(cmd, cwd, env, check=True):
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                         timeout=HANG)
    if check and res.returncode != 0:
        pytest.fail(f"{' '.join(map(str, cmd))}: exit {res.returncode}\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}")
    return res


@pytest.fixture(scope="session")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    env = _env(tmp)
    # the sources a clean clone has (nothing untracked, no egg-info, no build leftovers)
    src = tmp / "src"
    for f in _tracked():
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    dist = tmp / "dist"
    # sdist, then the wheel from it, by pyproject's backend. Without build isolation: a temporary
    # venv with setuptools, twice, was 9 s of the suite, and the build-system requirements are
    # still checked (build refuses when the running venv lacks them; the test extra has them);
    # `make setup` builds through an isolated environment (pip install -e).
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", dist, src], tmp, env)
    sdist, = dist.glob("flexarm-*.tar.gz")
    wheel, = dist.glob("flexarm-*.whl")
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], tmp, env)      # pip from outside
    py = venv / "bin" / "python"
    # --no-compile: pip byte-compiles every module of every dependency (14 of its 19 CPU-s here);
    # the interpreter compiles what the commands import, into __pycache__ (see _written).
    _run([sys.executable, "-m", "pip", "--python", py, "install", "--quiet", "--no-compile",
          "-c", ROOT / "constraints.txt", wheel], tmp, env)
    site = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     tmp, env).stdout.strip())
    work = tmp / "work"                  # where the user works: outside the clone and the venv
    work.mkdir()
    return SimpleNamespace(tmp=tmp, env=env, src=src, sdist=sdist, wheel=wheel, py=py, site=site,
                           flexarm=venv / "bin" / "flexarm", work=work, before=_snapshot(site))


def flexarm(inst, *args, check=True):
    return _run([inst.flexarm, *args], inst.work, inst.env, check)


def python(inst, code: str):
    return json.loads(_run([inst.py, "-c", textwrap.dedent(code)], inst.work, inst.env).stdout)


def _shipped_sources():
    """Tracked files below the package folders that the package needs, as installed paths."""
    out = {}
    for f in _tracked():
        top, _, rest = f.partition("/")
        if top in MAPPED and any(fnmatch.fnmatchcase(Path(f).name, pat) for pat in PACKAGE_DATA):
            out[f] = "/".join(MAPPED[top].split(".") + [rest])
    return out


def test_the_sdist_and_the_wheel_carry_every_package_file(installed):
    with tarfile.open(installed.sdist) as t:
        prefix = t.getnames()[0].split("/")[0]
        in_sdist = {n.partition("/")[2] for n in t.getnames() if n.startswith(prefix + "/")}
    in_wheel = set(zipfile.ZipFile(installed.wheel).namelist())
    files = _shipped_sources()
    assert any("/templates/" in f for f in files) and "arms/feng3.yaml" in files
    assert "generated/feng3/CMakeLists.txt" in files
    assert sorted(set(files) - in_sdist) == []
    assert sorted(set(files.values()) - in_wheel) == []


def test_flexarm_runs_from_site_packages_not_the_clone(installed):
    out = python(installed, """
        import json, flexarm, flexarm.derive, flexarm.arms, flexarm.data
        print(json.dumps([m.__file__ for m in (flexarm, flexarm.derive, flexarm.arms, flexarm.data)]))""")
    for f in out:
        assert Path(f).is_relative_to(installed.site), f
    assert not installed.work.is_relative_to(ROOT)


def test_arms_lists_the_shipped_arms(installed):
    out = json.loads(flexarm(installed, "arms", "--json").stdout)
    names = {a["name"] for a in out["arms"]}
    assert names == {p.stem for p in (ROOT / "arms").glob("*.yaml")}
    assert all(Path(a["path"]).is_relative_to(installed.site) for a in out["arms"])


def test_zconstants_and_identify(installed):
    z = json.loads(flexarm(installed, "zconstants", "feng3", "--json").stdout)
    assert z["arm"] == "feng3" and len(z["links"]) == 3
    table = python(installed, """
        import json; from flexarm.data import thesis_table
        print(json.dumps(str(thesis_table('table02_aluminum_identification.csv'))))""")
    assert flexarm(installed, "identify", table, "--json").stdout.strip()


def test_import_urdf_of_table_ix(installed):
    """Table IX's rods as a URDF (metres, kilograms) give feng3's lengths and compliances."""
    from tests.support import FENG3_EI, chain_urdf, table_ix_links
    (installed.work / "t9.urdf").write_text(chain_urdf(table_ix_links()))
    flexarm(installed, "import-urdf", "t9.urdf", "--units", "in", "--EI", repr(FENG3_EI), "--out", "t9.yaml")
    t9 = json.loads(flexarm(installed, "zconstants", "t9.yaml", "--json").stdout)["links"]
    feng3 = json.loads(flexarm(installed, "zconstants", "feng3", "--json").stdout)["links"]
    for a, b in zip(t9, feng3, strict=True):
        for row in ("D", "dth"):
            for col in ("Ft", "M0", "c"):
                assert a["compliance"][row][col] == pytest.approx(b["compliance"][row][col], rel=1e-9)


def test_derive_writes_here_and_the_new_arm_solves_its_ik(installed):
    (installed.work / "my4.yaml").write_text(ARM4)
    res = flexarm(installed, "derive", "my4.yaml")
    out_dir = installed.work / "generated" / "my4"
    assert str(out_dir) in res.stderr and (out_dir / "kinematics.py").is_file()
    got = python(installed, """
        import json, sys
        import numpy as np
        from flexarm.runtime.kinematics import load
        k = load("my4")
        z = np.zeros(4)
        target = (30.0, 15.0, 0.3)
        q = k.module.ik(*target, z, z, np.full(4, 0.3))      # numeric: from a seed
        print(json.dumps({"file": k.module.__file__, "pose": k.fk(q, z, z).tolist(),
                          "by_path": load("generated/my4").module is k.module,
                          "symbolic": sorted(m for m in sys.modules if m == "sympy" or m.startswith("flexarm.derive"))}))""")
    assert Path(got["file"]).is_relative_to(out_dir)
    assert got["pose"] == pytest.approx([30.0, 15.0, 0.3], abs=1e-9)      # FK of IK
    assert got["by_path"] and got["symbolic"] == []


@pytest.fixture(scope="session")
def g3(installed):
    """The shipped feng3 derived again by the installed generator, into ./g3/feng3/."""
    flexarm(installed, "derive", "feng3", "--out", "g3")
    return installed.work / "g3" / "feng3"


def test_installed_generator_writes_the_committed_bytes(installed, g3):
    """Templates found and the generator hash independent of where the package sits."""
    committed = ROOT / "generated" / "feng3"
    names = sorted(p.name for p in committed.iterdir() if p.is_file() and p.suffix != ".pyc")
    assert sorted(p.name for p in g3.iterdir() if p.is_file()) == names
    for n in names:
        assert (g3 / n).read_bytes() == (committed / n).read_bytes(), n


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")
def test_controllers_built_from_a_derived_folder(installed, g3):
    """Python and C controllers built from the folder g3/feng3 (not the shipped arm) reach the
    target on the plant with the same commands."""
    got = python(installed, """
        import json
        import numpy as np
        from flexarm.derive.armfile import load_arm
        from flexarm.runtime import params
        from flexarm.runtime.cbinding import CController, build
        from flexarm.runtime.controller import Controller
        from flexarm.sim.experiment import Setup, point_to_point
        py = Controller.from_generated("g3/feng3", branch=-1)        # kinematics.py, params.py
        p = params.load("g3/feng3")
        c = CController(build("g3/feng3", "ctl"), "feng3", 3, p.require_Z(), p.gravity, -1,
                        reach=p.reach, tolerance=p.tolerance)
        plant = Setup.of(load_arm("feng3"))                          # the flexible arm it drives
        a = point_to_point(plant, (40.0, 20.0, 0.0), 10.0, controller=py)
        b = point_to_point(plant, (40.0, 20.0, 0.0), 10.0, controller=c)
        print(json.dumps({"file": py.kin.module.__file__, "status": [a.status.name, b.status.name],
                          "iterations": [a.iterations, b.iterations], "error": a.error,
                          "dq": float(np.max(np.abs(a.q - b.q)))}))""")
    assert Path(got["file"]).is_relative_to(g3)
    assert got["status"] == ["CONVERGED", "CONVERGED"]
    assert got["iterations"][0] == got["iterations"][1] >= 1
    assert got["error"] <= 1e-4 and got["dq"] <= 1e-9


def test_simulate_a_shipped_arm_by_name(installed):
    out = json.loads(flexarm(installed, "simulate", "feng3", "--target", "40", "20", "0", "--json").stdout)
    c = out["compensated"]
    assert c["status"] == "converged" and c["error"] <= 1e-4
    assert (c["x"], c["y"]) == pytest.approx((40.0, 20.0), abs=1e-3)


def test_diagnose_the_spec_example(installed):
    ex = Path(python(installed, """
        import json; from flexarm.data import SPEC_EXAMPLES; print(json.dumps(str(SPEC_EXAMPLES)))"""))
    out = json.loads(flexarm(installed, "diagnose", ex / "example_joint_compliance.arm.yaml",
                             ex / "example_joint_compliance.recording.csv", "--json").stdout)
    # the spec's README: joint 1 yields by 4.296e-4 deg per lbf*in, left out of the arm file
    f = out["findings"][0]
    assert (f["effect"], f["joint"]) == ("joint_compliance", 1)
    assert f["value"] == pytest.approx(4.296e-4, rel=0.05)


def test_prove_with_two_worker_processes(installed):
    res = flexarm(installed, "prove", "--cases", "8", "--nulls", "2", "--jobs", "2", "--quiet")
    assert "ACCEPTED" in res.stdout and "2 job(s)" in res.stdout


def test_demo(installed):
    res = flexarm(installed, "demo", "--out", "d")
    d = installed.work / "d"
    assert "Tables X and XI" in res.stdout
    assert {"tables.txt", "tables.json", "fig16_path_mode.png", "two_link_motion.png"} <= {p.name for p in d.iterdir()}


def test_bad_input_is_one_line_and_exit_2(installed):
    res = flexarm(installed, "simulate", "no_such_arm", "--target", "40", "20", "0", check=False)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "no_such_arm" in res.stderr and "feng3" in res.stderr      # names the shipped ones


def _written(before: dict, after: dict) -> tuple[list, list]:
    """What appeared and what changed in a snapshot, but the interpreter's own bytecode caches
    of installed sources (the install is not byte-compiled): a new `d/__pycache__/` in an
    installed `d/`, which changes `d`'s time, holding `m.<tag>.pyc` of an installed `d/m.py`.
    Any other file or folder counts, and so does a folder changed by anything else."""
    def cache(k):
        d, _, name = k.rpartition("/")
        if name == "__pycache__":
            return d == "" or d in before
        parent, _, leaf = d.rpartition("/")
        return (leaf == "__pycache__" and name.endswith(".pyc")
                and "/".join(filter(None, (parent, name.split(".")[0] + ".py"))) in before)
    new = set(after) - set(before)
    caches = {k for k in new if cache(k)}
    added = sorted(new - caches)
    changed = sorted(k for k in before if after.get(k) != before[k]
                     and not (f"{k}/__pycache__" in caches and not added))
    return added, changed


def test_the_snapshot_tells_a_write_from_a_bytecode_cache():
    before = {"p/m.py": (1, 1), "p": (2, 2)}
    after = {**before, "p": (2, 3), "p/__pycache__": (3, 3), "p/__pycache__/m.cpython-311.pyc": (4, 4)}
    assert _written(before, after) == ([], [])
    for extra in ("p/x.yaml", "p/__pycache__/other.cpython-311.pyc", "p/generated", "p/__pycache__/m.txt"):
        assert _written(before, {**after, extra: (5, 5)}) == ([extra], ["p"])
    assert _written(before, {**after, "p/m.py": (9, 9)}) == ([], ["p/m.py"])
    assert _written(before, {**before, "p": (2, 3)}) == ([], ["p"])          # a file written and removed


def test_nothing_was_written_inside_site_packages(installed):
    """Last in this file (pytest keeps file order): after every command above."""
    assert _written(installed.before, _snapshot(installed.site)) == ([], [])


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake not installed")
def test_cmake_builds_both_libraries_of_a_folder_derived_by_the_install(installed, g3, tmp_path):
    """Issue 23 item 4: outside a clone the folder finds the installed runtime/c through the
    `flexarm` on PATH (an activated venv); without one it stops with an error, not a silent skip."""
    env = dict(installed.env, PATH=f"{installed.flexarm.parent}{os.pathsep}{installed.env.get('PATH', '')}")
    _run(["cmake", "-S", g3, "-B", tmp_path / "b"], installed.work, env)
    _run(["cmake", "--build", tmp_path / "b"], installed.work, env)
    assert (tmp_path / "b" / "libflexarm_feng3.a").is_file()
    assert (tmp_path / "b" / "libflexarm_controller.a").is_file()
    bare = dict(installed.env, PATH=os.pathsep.join(p for p in installed.env.get("PATH", "").split(os.pathsep)
                                                     if not (Path(p) / "flexarm").exists()))
    res = _run(["cmake", "-S", g3, "-B", tmp_path / "c", f"-DFLEXARM_PYTHON={sys.executable}x"],
               installed.work, bare, check=False)
    assert res.returncode != 0 and "no controller.c found" in res.stderr


def test_spec_links_resolve_in_the_install(installed):
    """The headers' and modules' `../../spec/<page>.md` links point at pages the wheel ships."""
    import re
    pkg = installed.site / "flexarm"
    files = [*pkg.glob("generated/*/*.h"), *pkg.glob("generated/*/kinematics.py"), *pkg.glob("runtime/c/*.h")]
    links = [(f, m) for f in files for m in re.findall(r"\.\./\.\./spec/[a-z-]+\.md", f.read_text())]
    assert links
    for f, link in links:
        assert (f.parent / link).resolve().is_file(), (f, link)
