"""A quick command line (issue 23 item 5): the light paths import nothing heavy. `flexarm
--help`, a bad-input error of every command, and import-urdf's whole run (without --EI, which
reads the result back as an arm file) never load SymPy, SciPy, CasADi, matplotlib or a mesh
library; their time is measured by `make bench` (bench/run.py: time_startup), not asserted."""
import json
import subprocess
import sys

import pytest

from tests.support import URDFS

HEAVY = ("sympy", "scipy", "casadi", "matplotlib", "yourdfpy", "trimesh", "lxml", "jinja2", "mpmath")
PROBE = """
import io, contextlib, json, sys
from flexarm.cli import main
out, err = io.StringIO(), io.StringIO()
with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    try:
        rc = main(sys.argv[1:])
    except SystemExit as exc:
        rc = exc.code
print(json.dumps({"rc": rc, "heavy": sorted(m for m in %r if m in sys.modules), "err": err.getvalue()}))
""" % (HEAVY,)

LIGHT = {
    "help": ["--help"],
    "zconstants": ["zconstants", "/nonexistent.yaml"],
    "derive": ["derive", "/nonexistent.yaml"],
    "simulate": ["simulate", "/nonexistent.yaml", "--target", "1", "1"],
    "diagnose arm": ["diagnose", "/nonexistent.yaml", "r.csv"],
    "diagnose recording": ["diagnose", "feng3", "/nonexistent.csv"],
    "identify": ["identify", "/nonexistent.csv"],
    "import-urdf missing": ["import-urdf", "/nonexistent.urdf"],
    "import-urdf": ["import-urdf", str(URDFS / "rrbot.urdf"), "--tool", "hokuyo_link"],
    "import-urdf bad": ["import-urdf", str(URDFS / "rrbot.urdf")],
    "prove bad option": ["prove", "--jobs", "0"],
}


@pytest.mark.parametrize("case", sorted(LIGHT))
def test_light_paths_import_nothing_heavy(case, tmp_path):
    proc = subprocess.run([sys.executable, "-c", PROBE, *LIGHT[case]], capture_output=True, text=True,
                          cwd=tmp_path)
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["heavy"] == [], (case, got)
    assert got["rc"] == (0 if case in ("help", "import-urdf") else 2), got
    assert "Traceback" not in got["err"]
