"""The derived folder of an arm file, for a controller built the way a user builds one
(`Controller.from_generated(folder)`): generated/<name>/ when it was derived from this very file,
else `flexarm derive` into a temporary folder of this process.

A file is known by its bytes (the sha256 that params.py and manifest.json record): the same bytes
are derived once per process; the folders go when the process ends (also in a worker of a
process pool, where atexit does not run: multiprocessing's finalizers do).
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import shutil
import tempfile
from pathlib import Path

_ROOT: list = []
_FOLDERS: dict = {}


def folder_of(source: bytes) -> Path:
    """`flexarm derive` of the arm file whose text is `source`, in a folder of this process."""
    from flexarm.derive import codegen
    key = hashlib.sha256(source).hexdigest()
    got = _FOLDERS.get(key)
    if got is not None:
        return got
    root = _root() / key[:16]
    root.mkdir()
    src = root / "arm.yaml"
    src.write_bytes(source)
    with contextlib.redirect_stderr(io.StringIO()):        # derive's progress lines
        out_dir, files = codegen.derive(str(src), root, writing=True)
        codegen.write(out_dir, files)
    _FOLDERS[key] = out_dir
    return out_dir


def for_arm(arm) -> Path | str:
    """generated/<arm.name> (as flexarm.runtime.locate finds it) when derived from this file, else
    a derivation of it made now (`folder_of`)."""
    from flexarm.derive import codegen
    from flexarm.runtime import params as rp
    try:
        if rp.load(arm.name).arm_sha256 == codegen.arm_file_sha256(arm):
            return arm.name
    except ModuleNotFoundError:
        pass
    return folder_of(arm.source_bytes)


def _root() -> Path:
    if not _ROOT:
        from multiprocessing import util
        root = Path(tempfile.mkdtemp(prefix="flexarm-derived-"))
        util.Finalize(None, shutil.rmtree, args=(str(root), True), exitpriority=1)
        _ROOT.append(root)
    return _ROOT[0]
