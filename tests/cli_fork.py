"""The tests' `flexarm` command lines, each in its own process forked from a server that has
imported the heavy modules once (tests/support.py `cli`).

Why: `python -m flexarm.cli` spends most of a refusal's ~0.75 s of CPU importing NumPy, SymPy,
PyYAML and flexarm's arm-file reader (`python -X importtime -m flexarm.cli zconstants bad.yaml`),
and the hostile-input and arm-file tests run a few hundred such command lines.

What stays as with `subprocess.run([python, -m, flexarm.cli, ...])`: every command runs in a new
process with its own working directory, standard streams (stdout, stderr captured, stdin empty
or the given input), `sys.argv`, `sys.path[0]` (the working directory, as `-m` sets it), a
freshly seeded NumPy global generator, and its exit status (SystemExit, an uncaught exception's
traceback and status 1, a signal, os._exit); atexit handlers and non-daemon threads finish as in
any interpreter; nothing one command does is seen by the next (each is forked from the server,
which never runs a command). What a forked process shares with the server: the modules imported
there (their import-time code ran once, in the server) and the hash seed. So a test of what a
command imports, of output that must not depend on the hash seed, or one that passes its own
environment, runs a real subprocess (`run` does so itself whenever `env` is given), as
tests/test_drift.py, test_params.py and test_codegen.py do. If the server cannot start (an import
fails or warns there), `run` falls back to a plain subprocess, so the failure shows as it would.
"""
from __future__ import annotations

import io
import json
import os
import selectors
import socket
import struct
import subprocess
import sys
import tempfile
import threading

# What the server imports before it forks: the libraries and the reader every command loads.
# Not flexarm.cli itself: `-m` runs it as __main__, and runpy warns when it was imported before.
PRELOAD = ("numpy", "yaml", "sympy", "jinja2", "casadi", "flexarm.derive.armfile", "flexarm.derive.beam",
           "flexarm.derive.codegen", "flexarm.sim.plant", "flexarm.diagnose.diagnosis")
_HEADER = struct.Struct("!q")

_lock = threading.Lock()
_server = {}          # pid of this test process -> (Popen, socket path) or None (could not start)


def run(args, cwd=None, *, timeout=None, input=None, env=None, check=False) -> subprocess.CompletedProcess:
    """`subprocess.run([sys.executable, "-m", "flexarm.cli", *args], cwd=cwd, capture_output=True,
    text=True, timeout=timeout, input=input, env=env, check=check)`, in a process forked from the
    server."""
    args = [str(a) for a in args]
    out = None
    if env is None:
        with _lock:
            path = _server_path()
            if path is not None:
                out = _forked(path, args, os.path.abspath(os.getcwd() if cwd is None else cwd), timeout, input)
    if out is None:
        out = subprocess.run([sys.executable, "-m", "flexarm.cli", *args], cwd=cwd, capture_output=True,
                             text=True, timeout=timeout, input=input, env=env)
    if check:
        out.check_returncode()
    return out


def serving() -> bool:
    """Whether this test process' commands are forked from a server (False: plain subprocesses)."""
    with _lock:
        return _server_path() is not None


def _server_path():
    pid = os.getpid()
    if pid not in _server:
        _server[pid] = _start()
    entry = _server[pid]
    if entry is not None and entry[0].poll() is not None:      # it died: a new one
        _server[pid] = entry = _start()
    return None if entry is None else entry[1]


def _start():
    folder = tempfile.mkdtemp(prefix="flexarm-cli-fork-")
    path = os.path.join(folder, "s")
    # stdin: the server ends when this test process does (its end of the pipe closes)
    proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), path], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, cwd=folder)
    ready = proc.stdout.readline()
    if ready != b"ready\n":
        proc.kill()
        proc.wait()
        return None
    return proc, path


def _forked(path, args, cwd, timeout, input):
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err, tempfile.TemporaryFile() as inp:
        if input is not None:
            inp.write(input.encode() if isinstance(input, str) else input)
            inp.seek(0)
        msg = json.dumps({"args": args, "cwd": cwd, "env": dict(os.environ)}).encode()
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.connect(path)
            socket.send_fds(s, [_HEADER.pack(len(msg))], [inp.fileno(), out.fileno(), err.fileno()])
            s.sendall(msg)
            s.settimeout(timeout)
            child = _HEADER.unpack(_read(s, _HEADER.size))[0]
            try:
                status = _HEADER.unpack(_read(s, _HEADER.size))[0]
            except TimeoutError:
                os.kill(child, 9)
                raise subprocess.TimeoutExpired([*args], timeout) from None
        stdout, stderr = (_text(f) for f in (out, err))
    return subprocess.CompletedProcess([sys.executable, "-m", "flexarm.cli", *args], status, stdout, stderr)


def _text(f):
    f.seek(0)
    return io.TextIOWrapper(io.BytesIO(f.read())).read()      # as text=True: locale, universal newlines


def _read(s, n):
    buf = b""
    while len(buf) < n:
        chunk = s.recv(n - len(buf))
        if not chunk:
            raise ConnectionError("the command-line server ended")
        buf += chunk
    return buf


# --------------------------------------------------------------------------- the server
def _serve(path):
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(path)
    listener.listen(4)
    sel = selectors.DefaultSelector()
    sel.register(listener, selectors.EVENT_READ)
    sel.register(sys.stdin.fileno(), selectors.EVENT_READ)
    os.write(1, b"ready\n")
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    while True:
        for key, _ in sel.select():
            if key.fileobj is not listener:       # the test process has gone
                return
            conn, _ = listener.accept()
            _one(listener, conn)


def _one(listener, conn):
    head, fds, _, _ = socket.recv_fds(conn, _HEADER.size, 3)
    request = json.loads(_read(conn, _HEADER.unpack(head)[0]))
    pid = os.fork()
    if pid == 0:
        listener.close()
        conn.close()
        _child(request, fds)          # does not return: the command's SystemExit ends the process
    for fd in fds:
        os.close(fd)
    conn.sendall(_HEADER.pack(pid))
    _, status = os.waitpid(pid, 0)
    try:
        conn.sendall(_HEADER.pack(os.waitstatus_to_exitcode(status)))
    except OSError:                   # the test gave up (timeout)
        pass
    conn.close()


def _child(request, fds):
    import runpy
    import numpy as np
    for target, fd in enumerate(fds):
        os.dup2(fd, target)
        os.close(fd)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])     # the test process' environment now (monkeypatch.setenv)
    sys.path[0] = os.getcwd()         # as `python -m` sets it
    np.random.seed()                  # a new process' entropy, not the server's state
    sys.argv = ["-m", *request["args"]]
    runpy.run_module("flexarm.cli", run_name="__main__", alter_sys=True)
    raise SystemExit(0)


def _preload() -> bool:
    """Import PRELOAD; False if that wrote anything on stderr (a warning a fresh process would
    show on every command: then the commands run as plain subprocesses, and it shows there)."""
    import importlib
    saved = os.dup(2)
    with tempfile.TemporaryFile() as err:
        os.dup2(err.fileno(), 2)
        for name in PRELOAD:
            importlib.import_module(name)
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)
        err.seek(0)
        return not err.read() and "flexarm.cli" not in sys.modules


if __name__ == "__main__":
    sys.path[0] = os.getcwd()         # not tests/: the commands must not import the tests' modules
    if _preload():
        import gc
        gc.freeze()      # the preloaded objects out of the collector's sight: a fork copies fewer pages
        _serve(sys.argv[1])
