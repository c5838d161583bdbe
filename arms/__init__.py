"""The thesis arms, shipped inside the package as `flexarm.arms`.

This folder is their one copy: the Makefile, the tests and an installed `flexarm` read the same
files. Every command that takes an arm file also takes the name of one of these (`flexarm arms`
lists them), so `flexarm simulate feng3 ...` works from any folder.
"""
from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent


def names() -> list[str]:
    return sorted(p.stem for p in HERE.glob("*.yaml"))


def is_bare_name(path_or_name) -> bool:
    """A word such as `feng3` rather than a path: no folder part and no suffix."""
    p = Path(path_or_name)
    return len(p.parts) == 1 and not p.suffix


def read(path_or_name) -> tuple[Path, bytes]:
    """The arm file's path and bytes, or the reader's error (flexarm.errors.ArmFileError). Light:
    a command calls it before it imports what the arm is for, so a missing file is said at once."""
    from flexarm.errors import ArmFileError
    path = resolve(path_or_name)
    try:
        return path, path.read_bytes()
    except OSError as exc:
        hint = f" (nor is it a shipped arm: {', '.join(names())})" if is_bare_name(path) else ""
        raise ArmFileError(path, None, "", f"cannot read: {exc.strerror}{hint}") from None


def resolve(path_or_name) -> Path:
    """The arm file to read: the given path if a file is there, else the shipped arm of that
    name, else the path unchanged (reading it then fails with the usual message)."""
    p = Path(path_or_name)
    if p.is_file() or not is_bare_name(p):
        return p
    shipped = HERE / f"{p.name}.yaml"
    return shipped if shipped.is_file() else p
