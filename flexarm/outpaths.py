"""Where a command may write, and writing so that nothing is half-written or lost.

Every output a command writes (a plot, an improved arm file, a generated folder) is checked
before the work starts (a long run must not end in a traceback about the path), written under a
temporary name next to its place and renamed into it: an interrupted run leaves the old file or
folder, never a mix. Errors are InputError naming the option and the path.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import signal
from pathlib import Path

from flexarm.errors import InputError

# what matplotlib writes without extra packages; a name without one of these would be written
# as NAME.png (savefig appends the default format), or fail with matplotlib's own ValueError
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff")
_TMP = ".flexarm-tmp-"


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _writable_dir(option: str, folder: Path, shown) -> None:
    if not folder.exists():
        raise InputError(f"{option} {shown}: no such directory: {folder}")
    if not folder.is_dir():
        raise InputError(f"{option} {shown}: {folder} is not a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{option} {shown}: cannot write in {folder} (permission denied)")


def check_file(option: str, path, *, suffixes=None, inputs=()) -> Path:
    """A file the command will (re)write at `path`: refuse now what would fail or destroy later."""
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", "..") or str(path).endswith(("/", os.sep)):
        raise InputError(f"{option} {str(path)!r}: not a file name")
    if p.is_dir():
        raise InputError(f"{option} {path}: is a directory (give a file name)")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise InputError(f"{option} {path}: unsupported file type {p.suffix or '(none)'!r} "
                         f"(use one of {', '.join(suffixes)})")
    parent = p.parent if str(p.parent) else Path(".")
    _writable_dir(option, parent, path)
    if len(os.fsencode(p.name)) + len(_TMP) + 16 > _name_max(parent):
        raise InputError(f"{option} {path}: file name too long for the file system")
    for src in inputs:
        with contextlib.suppress(OSError):
            if p.exists() and os.path.samefile(p, src):
                raise InputError(f"{option} {path}: is the input file {src}; write elsewhere")
    return p


def _tmp_sibling(p: Path, suffix: str = "") -> Path:
    return p.with_name(f"{_TMP}{os.getpid()}-{p.name}{suffix}")


def write_file(option: str, path, write) -> None:
    """`write(tmp_path)` writes the content; then it is renamed onto `path` in one step."""
    p = Path(path)
    tmp = _tmp_sibling(p, p.suffix)       # same suffix: matplotlib picks the format by it
    try:
        write(tmp)
        os.replace(tmp, p)
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot write: {exc.strerror or exc}") from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


def check_folder_root(option: str, root, name: str, inputs=()) -> Path:
    """The folder `root`, in which `name/` will be replaced: it exists, or it is one new folder
    in an existing one (a mistyped `typo/deep/er` is refused, not made). No input file may sit
    in `name/`: replacing the folder would replace or drop it."""
    r = Path(root)
    probe = r
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise InputError(f"{option} {root}: {probe} is a file, not a directory")
    if probe != r and probe != r.parent:
        raise InputError(f"{option} {root}: no such directory: {r.parent} (only {r.name} would be made)")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"{option} {root}: cannot write in {probe} (permission denied)")
    if len(os.fsencode(name)) + len(_TMP) + 16 > _name_max(probe):
        raise InputError(f"{option} {root}: the folder name {name!r} is too long for the file system")
    target = r / name
    if target.exists() and not target.is_dir():
        raise InputError(f"{option} {root}: {target} is a file, not a folder")
    if target.exists():
        inside = target.resolve()
        for src in inputs:
            with contextlib.suppress(OSError):
                real = Path(src).resolve()
                if inside == real or inside in real.parents:
                    raise InputError(f"{option} {root}: {target} holds the input file {src}, which "
                                     "writing it would replace; write elsewhere")
    return r


@contextlib.contextmanager
def _no_interrupt():
    """SIGINT held back (delivered on leaving): Ctrl-C cannot land between two renames."""
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    except (AttributeError, ValueError, OSError):        # no POSIX signal masks here
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def replace_folder(option: str, folder, files: dict[str, bytes], owned) -> None:
    """Make `folder` hold exactly `files`, all at once.

    The new content is written into a sibling temporary folder and swapped in by renames, so the
    folder is always one whole writing (an interrupt leaves the old one). A file already in the
    folder that is not among `files` and that `owned(path)` does not recognise as written by this
    command (a user's notes) is never deleted: the writing is refused, naming it, before anything
    is touched. Caches (__pycache__) are dropped with the old folder.
    """
    folder = Path(folder)
    if folder.is_symlink():         # the renames act on the folder the link points to, not the link
        folder = folder.resolve()
    if folder.exists():
        for p in sorted(folder.iterdir()):
            if (p.name == "__pycache__" and p.is_dir()) or (p.name in files and p.is_file()):
                continue            # a cache, or a file this writing replaces anyway
            if p.is_dir() or p.is_symlink() or not owned(p):
                raise InputError(f"{option}: {p} was not written by flexarm; it would be lost when "
                                 f"{folder} is replaced: move it elsewhere first")
    tmp, old = _tmp_sibling(folder), _tmp_sibling(folder, ".old")
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        for name, data in files.items():
            (tmp / name).write_bytes(data)
        with _no_interrupt():             # the two renames: neither folder, nor a mix, is left
            if folder.exists():
                os.replace(folder, old)
                try:
                    os.replace(tmp, folder)
                except OSError:
                    os.replace(old, folder)
                    raise
            else:
                os.replace(tmp, folder)
    except OSError as exc:
        raise InputError(f"{option}: cannot write {folder}: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
