"""Long work shows a bar on a terminal and nothing when piped: the quadrature fallback of
`zconstants` (and so of `derive`) and `prove`, each run once with stderr on a pseudo-terminal
and once on a pipe."""
from __future__ import annotations

import fcntl
import os
import pty
import re
import struct
import subprocess
import sys
import termios

from tests.support import HARD, REPO

ARM = f"""name: t
links:
  - length: 12.0
    EI: "{HARD}"
    weight_per_length: 0.05
    gauges: [{{at: 2.0, offset: 0.3}}, {{at: 9.0, offset: 0.3}}]
"""
ZCONSTANTS = ["zconstants", "t.yaml", "--timeout", "1.5"]
PROVE = ["prove", "--cases", "2", "--nulls", "1", "--corrupted", "0", "--pairs", "0",
         "--aliased", "0", "--sparse", "0", "--jobs", "1"]


def _on_terminal(args, cwd) -> str:
    """stderr of `flexarm ARGS` written to a pseudo-terminal (stdout piped)."""
    master, slave = pty.openpty()
    # a terminal has a size (a bare pseudo-terminal's is 0 x 0, where a bar has no room)
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen([sys.executable, "-m", "flexarm.cli", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:          # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.stdout.read()
    assert proc.wait(timeout=600) == 0
    os.close(master)
    return b"".join(chunks).decode(errors="replace")


def _piped(args, cwd) -> str:
    res = subprocess.run([sys.executable, "-m", "flexarm.cli", *args], cwd=cwd,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    return res.stderr


def test_quadrature_fallback_shows_progress_on_a_terminal_only(tmp_path):
    (tmp_path / "t.yaml").write_text(ARM)
    shown = _on_terminal(ZCONSTANTS, tmp_path)
    assert "t link 1: closed form (SymPy)" in shown       # waiting out the 1.5 s bound
    piped = _piped(ZCONSTANTS, tmp_path)
    assert "closed form" not in piped and "quadrature" not in piped and "\r" not in piped


def test_prove_shows_progress_on_a_terminal_only():
    shown = _on_terminal(PROVE, REPO)
    # the bar over the 3 cases, drawn after a case is done; which counts it draws depends on the machine's speed (tqdm
    # redraws at most every 0.1 s and clears the bar at the end: a fast run showed only 2/3)
    assert "prove:" in shown and re.search(r"\b[1-3]/3\b", shown), shown
    piped = _piped(PROVE, REPO)
    assert "prove:" not in piped and "\r" not in piped
