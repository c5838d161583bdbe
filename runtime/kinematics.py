"""The generated kinematics of one arm behind one calling convention (no SymPy here).

`flexarm.generated.<name>.kinematics` gives `fk(q, D, T)` and `ik(x, y[, phi], D, T, branch)`;
two-link arms have no orientation argument. `Kinematics` hides that difference: poses are
always (x, y, phi) and a two-link arm ignores phi when solving.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path

import numpy as np


class Unreachable(ValueError):
    """The target is outside the workspace for the given deflections."""


class NonFinite(ValueError):
    pass


class Kinematics:
    def __init__(self, module):
        self.module = module
        self.n = int(module.N_LINKS)
        self.lengths = tuple(float(v) for v in module.LENGTHS)
        self.orientation = self.n >= 3      # a pose has phi as a controlled coordinate

    def fk(self, q, D, T) -> np.ndarray:
        x, y, phi = self.module.fk(q, D, T)
        return np.stack([x, y, phi], axis=-1)

    def ik(self, pose, D, T, branch) -> np.ndarray:
        pose = np.asarray(pose, dtype=float)
        args = (pose[..., 0], pose[..., 1]) + ((pose[..., 2],) if self.orientation else ())
        q, status = self.module.ik_batch(*args, D, T, branch)
        status = np.asarray(status)
        if np.any(status == self.module.STATUS_NONFINITE):
            raise NonFinite("ik: non-finite input")
        if np.any(status != self.module.STATUS_OK):
            raise Unreachable("ik: target outside the workspace for these deflections")
        return q


def load(path_or_name) -> Kinematics:
    """The generated kinematics of one arm, from wherever `flexarm derive` wrote them.

    A path: the arm's folder (`generated/my_arm`) or its `kinematics.py`. A name: the folder
    ./generated/<name>/ of the current folder (where an installed `flexarm derive` writes), else
    the arms derived in the clone and shipped as flexarm.generated.<name>.
    """
    where = _located(path_or_name)
    if where is None:
        name = str(path_or_name)
        try:
            module = importlib.import_module(f"flexarm.generated.{name}.kinematics")
        except ModuleNotFoundError as exc:
            raise ModuleNotFoundError(f"no generated kinematics for arm {name!r} in ./generated/ or "
                                      f"in flexarm.generated: run `flexarm derive {name}.yaml`") from exc
        return Kinematics(module)
    return Kinematics(_import_folder(where))


def _located(path_or_name) -> Path | None:
    """The folder holding kinematics.py that path_or_name names, None for a name to look up in
    flexarm.generated."""
    p = Path(path_or_name)
    if p.name == "kinematics.py":
        p = p.parent
    bare = len(p.parts) == 1 and not p.suffix and not (p / _FILE).is_file()
    if bare and (Path("generated") / p / _FILE).is_file():
        return Path("generated") / p
    if bare:
        return None
    if not (p / _FILE).is_file():
        raise ModuleNotFoundError(f"{p}: no {_FILE} there (a folder `flexarm derive` wrote)")
    return p


_FILE = "kinematics.py"


def _import_folder(folder: Path):
    """Import folder/kinematics.py: as its package when the folder is one of flexarm.generated's
    (one module per arm, whichever way it was named), else under a name unique to the folder."""
    import flexarm.generated as shipped
    folder = folder.resolve()
    if any(folder.parent == Path(d).resolve() for d in shipped.__path__):
        return importlib.import_module(f"flexarm.generated.{folder.name}.kinematics")
    digest = hashlib.sha256(str(folder).encode()).hexdigest()[:12]
    name = f"_flexarm_derived_{folder.name}_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, folder / _FILE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def derived() -> dict[str, Path | str]:
    """Every arm `load` finds by name: ./generated/<name>/ first, then flexarm.generated."""
    import pkgutil
    import flexarm.generated as shipped
    out: dict[str, Path | str] = {}
    local = Path("generated")
    if local.is_dir():
        for d in sorted(local.iterdir()):
            if (d / _FILE).is_file():
                out[d.name] = d
    for info in pkgutil.iter_modules(shipped.__path__):
        out.setdefault(info.name, info.name)
    return out
