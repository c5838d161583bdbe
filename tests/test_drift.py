"""The committed generated code is what `flexarm derive` writes now (`make check-drift`)."""
from __future__ import annotations

import subprocess
import sys

import pytest

from tests.support import DERIVED, REPO


def test_the_thesis_arms_are_committed():
    assert {"feng2", "feng3"} <= set(DERIVED)


@pytest.mark.parametrize("name", DERIVED)
def test_committed_generated_code_is_up_to_date(name):
    res = subprocess.run([sys.executable, "-m", "flexarm.cli", "derive", f"arms/{name}.yaml", "--check"],
                         cwd=REPO, capture_output=True, text=True)
    assert res.returncode == 0, (
        f"generated/{name} differs from a fresh derivation; run `make derive ARM=arms/{name}.yaml`\n"
        + res.stderr)


def test_check_fails_on_drift(tmp_path):
    out = tmp_path / "gen"
    run = lambda *extra: subprocess.run(  # noqa: E731
        [sys.executable, "-m", "flexarm.cli", "derive", "arms/feng2.yaml", "--out", str(out), *extra],
        cwd=REPO, capture_output=True, text=True)
    assert run("--check").returncode == 1          # nothing written yet
    assert run().returncode == 0
    assert run("--check").returncode == 0
    (out / "feng2" / "feng2.c").write_text("/* hand edit */\n")
    res = run("--check")
    assert res.returncode == 1 and "differs: feng2.c" in res.stderr
    # the committed manifest tells why: a hand edit, not a changed arm file or generator
    assert "why: feng2.c was edited after the derivation" in res.stderr
    assert "arm file" not in res.stderr.split("why:", 1)[1]
