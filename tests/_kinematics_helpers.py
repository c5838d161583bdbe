"""Shared by the kinematics/codegen tests: generated modules of random arms, independent IK."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

from flexarm.derive import codegen

REPO = Path(__file__).resolve().parents[1]
COMMITTED = ("feng2", "feng3")
REDUNDANT = ("chain4", "chain6")     # the committed 4- and 6-link test arms (arms/chain*.yaml)


def generate(tmp: Path, name: str, lengths) -> Path:
    """Render every target for an arm known by its lengths into tmp/name; returns the folder."""
    mod = codegen.kinematics_module(name, lengths, header=f"test arm {name}")
    out = Path(tmp) / name
    codegen.write(out, codegen.render_all(mod))
    return out


def import_file(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    m = importlib.util.module_from_spec(spec)
    sys.modules[name] = m
    spec.loader.exec_module(m)
    return m


def committed_kinematics(name: str):
    return importlib.import_module(f"flexarm.generated.{name}.kinematics")


def wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


def rigid_ik(pose, lengths, elbow_up_sign):
    """Textbook rigid IK (law of cosines), independent of the derivation: sign +1 gives q2 >= 0."""
    pose = np.asarray(pose, dtype=float)
    L = lengths
    x, y = pose[..., 0], pose[..., 1]
    if len(L) == 3:
        phi = pose[..., 2]
        x, y = x - L[2] * np.cos(phi), y - L[2] * np.sin(phi)
    c2 = (x**2 + y**2 - L[0]**2 - L[1]**2) / (2 * L[0] * L[1])
    q2 = elbow_up_sign * np.arccos(np.clip(c2, -1, 1))
    q1 = np.arctan2(y, x) - np.arctan2(L[1] * np.sin(q2), L[0] + L[1] * np.cos(q2))
    qs = [wrap(q1), q2]
    if len(L) == 3:
        qs.append(wrap(pose[..., 2] - q1 - q2))
    return np.stack(qs, axis=-1)


def ik_args(kin, x, y, phi):
    return (x, y) if kin.N_LINKS <= 2 else (x, y, phi)


def pose_error(kin, q, D, T, x, y, phi):
    """Max over x, y (and phi, wrapped, for 3 links) of |fk(q) - target|."""
    x2, y2, p2 = kin.fk(q, D, T)
    err = np.maximum(np.abs(x2 - x), np.abs(y2 - y))
    if kin.N_LINKS >= 3:
        err = np.maximum(err, np.abs(wrap(p2 - phi)))
    return err
