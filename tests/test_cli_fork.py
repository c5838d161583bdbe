"""tests/cli_fork.py: a command line run in a process forked from the preloaded server gives what
`python -m flexarm.cli` in a fresh interpreter gives (status, stdout, stderr)."""
import subprocess
import sys

import pytest

from tests import cli_fork
from tests.support import one_link, write


@pytest.mark.parametrize("args", [["arms"], ["zconstants", "bad.yaml"], ["zconstants", "t.yaml", "--json"],
                                  ["no-such-command"], ["simulate", "t.yaml", "--target", "1e9", "0", "0"], []])
def test_forked_command_is_the_fresh_interpreters(tmp_path, args):
    write(tmp_path, "bad.yaml", "name: bad\nlinks: []\n")
    write(tmp_path, "t.yaml", one_link())
    fresh = subprocess.run([sys.executable, "-m", "flexarm.cli", *args], cwd=tmp_path, capture_output=True,
                           text=True, timeout=300)
    forked = cli_fork.run(args, tmp_path, timeout=300)
    assert cli_fork.serving()              # forked from the server, not the fallback
    assert (forked.returncode, forked.stdout, forked.stderr) == (fresh.returncode, fresh.stdout, fresh.stderr)


def test_check_raises_like_subprocess(tmp_path):
    with pytest.raises(subprocess.CalledProcessError):
        cli_fork.run(["zconstants", "missing.yaml"], tmp_path, check=True)
