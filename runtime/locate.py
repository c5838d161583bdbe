"""Where a derived arm's generated code sits, and importing one of its modules from there.

An arm is named by the folder `flexarm derive` wrote (`generated/my_arm`, anywhere, or a file in
it), or by its name: looked up in ./generated/<name>/ of the current folder (where an installed
`flexarm derive` writes) and then among the arms derived in the clone and shipped as
flexarm.generated.<name>. Nothing is added to pyproject.toml or sys.path for that.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path

LOCAL = Path("generated")


def import_part(path_or_name, part: str, arm_sha256: str | None = None):
    """The module `part` ("kinematics", "params") of the arm that path_or_name names.

    A folder outside the installed flexarm.generated is code from the file system: it is
    imported only when its manifest.json (written by `flexarm derive`) lists the part with the
    sha256 the file has, and, given `arm_sha256`, records that arm file; else ModuleNotFoundError
    saying why (a stale, edited or foreign folder is not run)."""
    folder = _folder(path_or_name, part)
    if folder is None:
        name = str(path_or_name)
        try:
            return importlib.import_module(f"flexarm.generated.{name}.{part}")
        except ModuleNotFoundError as exc:
            raise ModuleNotFoundError(f"no generated {part} for arm {name!r} in ./{LOCAL}/ or in "
                                      f"flexarm.generated: run `flexarm derive {name}.yaml`") from exc
    if not _shipped(folder):
        _verify(folder, part, arm_sha256)
    return _import_file(folder, part)


def _shipped(folder: Path) -> bool:
    import flexarm.generated as shipped
    return any(folder.resolve().parent == Path(d).resolve() for d in shipped.__path__)


def _verify(folder: Path, part: str, arm_sha256: str | None) -> None:
    import json
    why = None
    try:
        man = json.loads((folder / "manifest.json").read_bytes())
        digest = hashlib.sha256((folder / f"{part}.py").read_bytes()).hexdigest()
        if not (isinstance(man, dict) and man.get("generated_by") == "flexarm derive"):
            why = "its manifest.json is not one `flexarm derive` wrote"
        elif man.get("files", {}).get(f"{part}.py") != digest:
            why = f"{part}.py is not the file its manifest.json lists (edited or replaced since)"
        elif arm_sha256 is not None and man.get("arm_file_sha256") != arm_sha256:
            why = "it was derived from another arm file (or before this one was edited)"
    except (OSError, ValueError, AttributeError):
        why = "it has no readable manifest.json"
    if why:
        raise ModuleNotFoundError(f"{folder}: not used: {why}")


def _folder(path_or_name, part: str) -> Path | None:
    """The arm's folder, or None for a name to look up in flexarm.generated."""
    p = Path(path_or_name)
    if p.suffix == ".py":
        p = p.parent
    file = f"{part}.py"
    if len(p.parts) == 1 and not p.suffix and not (p / file).is_file():     # a bare name
        return LOCAL / p if (LOCAL / p / file).is_file() else None
    if not (p / file).is_file():
        raise ModuleNotFoundError(f"{p}: no {file} there (a folder `flexarm derive` wrote)")
    return p


def _import_file(folder: Path, part: str):
    """As its package when the folder is one of flexarm.generated's (one module per arm however it
    was named), else under a module name unique to the folder."""
    folder = folder.resolve()
    if _shipped(folder):
        return importlib.import_module(f"flexarm.generated.{folder.name}.{part}")
    digest = hashlib.sha256(str(folder).encode()).hexdigest()[:12]
    name = f"_flexarm_derived_{folder.name}_{digest}_{part}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, folder / f"{part}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def derived() -> dict[str, Path | str]:
    """Every arm found by name: ./generated/<name>/ first, then flexarm.generated."""
    import pkgutil
    import flexarm.generated as shipped
    out: dict[str, Path | str] = {}
    if LOCAL.is_dir():
        for d in sorted(LOCAL.iterdir()):
            if (d / "kinematics.py").is_file():
                out[d.name] = d
    for info in pkgutil.iter_modules(shipped.__path__):
        out.setdefault(info.name, info.name)
    return out
