"""The project's one home for frames and signs (../shared/spec/conventions.md).

Plain numpy: the runtime, the plant, the diagnosis and the tests all use these, and the symbolic
kinematics in flexarm.derive.kinematics mirrors them (a test checks the two agree).

- Base frame x horizontal, y up; gravity a unit direction g, default (0, -1).
- q1 from the base x axis, q_i (i > 1) from the *deflected tip tangent* of link i-1, all CCW.
- Absolute root angle of link i: phi_i = q_1 + ... + q_i - (dth_1 + ... + dth_{i-1}).
- Link normal n_i = (sin phi_i, -cos phi_i); D_i along n_i, dth_i clockwise: both > 0 when a
  link along +x sags.
- l and gauge positions H are measured from the link's free end (its tip).
- Strain is dimensionless in computations, microstrain in files (MICRO below).
"""
from __future__ import annotations

import numpy as np

MICRO = 1e-6                       # microstrain -> strain
DEFAULT_GRAVITY = (0.0, -1.0)
# The plant's statics, as an arm file's `statics` and a command's --statics name them: linear
# beams (the thesis', the default) or every link an elastica (flexarm.runtime.statics).
PLANT_STATICS = ("linear", "second-order")


def root_angles(q, dth):
    """phi_i for every link: q cumulative minus the previous links' tip rotations."""
    q = np.asarray(q, dtype=float)
    dth = np.asarray(dth, dtype=float)
    shifted = np.concatenate([np.zeros_like(dth[..., :1]), dth[..., :-1]], axis=-1)
    return np.cumsum(q, axis=-1) - np.cumsum(shifted, axis=-1)


def link_normal(phi):
    """n = (sin phi, -cos phi): 'below' a link pointing along +x."""
    return np.stack([np.sin(phi), -np.cos(phi)], axis=-1)


def link_tangent(phi):
    return np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def forward(q, D, dth, lengths):
    """End-effector (x, y, phi) of conventions.md; vectorised over leading dimensions."""
    lengths = np.asarray(lengths, dtype=float)
    phi = root_angles(q, dth)
    D = np.asarray(D, dtype=float)
    x = np.sum(lengths * np.cos(phi) + D * np.sin(phi), axis=-1)
    y = np.sum(lengths * np.sin(phi) - D * np.cos(phi), axis=-1)
    return x, y, phi[..., -1] - np.asarray(dth, dtype=float)[..., -1]


def joint_points(q, D, dth, lengths):
    """Base, every deflected joint position and the end-effector, shape (..., n+1, 2)."""
    lengths = np.asarray(lengths, dtype=float)
    phi = root_angles(q, dth)
    D = np.asarray(D, dtype=float)
    step = lengths[..., None] * link_tangent(phi) + D[..., None] * link_normal(phi)
    pts = np.cumsum(step, axis=-2)
    zero = np.zeros_like(pts[..., :1, :])
    return np.concatenate([zero, pts], axis=-2)


def transverse_share(gravity, phi):
    """c = g . n: the share of a weight that bends a link at root angle phi (cos phi for g=(0,-1))."""
    g = np.asarray(gravity, dtype=float)
    n = link_normal(phi)
    return n[..., 0] * g[0] + n[..., 1] * g[1]


# Variables of the term grammar beyond the joints' own (arm-file terms, docs/adr/0016):
# `phi1..phin`, the absolute orientation of each link, and `dir1..dirn`, the direction each joint
# last moved in. Both are defined here once: the plant, the generated code, the recording reader
# and the controllers compute them alike.

def absolute_angles_deg(q_deg):
    """phi_j = q_1 + ... + q_j (deg) of the encoder angles, WITHOUT the deflections' tip rotations
    (the root angle of link j as the encoders give it; conventions.md's phi_j adds
    -(dth_1 + ... + dth_{j-1}), ~1e-3 rad, which a term's form does not resolve): a function of
    q alone, so a term in phi needs no new run-time input."""
    return np.cumsum(np.asarray(q_deg, dtype=float), axis=-1)


def history_directions(q, initial=None, deadband: float = 0.0):
    """dir_j per row of a sequence of joint angles in the order they were taken (rows along the
    first axis): the sign (+1 counter-clockwise, -1 clockwise) of the last change of q_j larger
    than `deadband` (same unit as q); a row whose q_j did not change keeps the direction it had.
    The first row takes `initial` (default 0: unknown). Shape (N, n) in, (N, n) out."""
    q = np.asarray(q, dtype=float)
    if q.ndim != 2:
        raise ValueError(f"history_directions: expected rows of joint angles (N, n), got shape {q.shape}")
    if q.shape[0] == 0:
        return np.zeros(q.shape)
    first = np.broadcast_to(0.0 if initial is None else np.sign(np.asarray(initial, dtype=float)), q.shape[1:])
    step = np.diff(q, axis=0)
    signs = np.vstack([first[None], np.where(np.abs(step) > deadband, np.sign(step), 0.0)])
    # each row takes the last row at or before it that moved (the first row stands for itself)
    moved = signs != 0
    moved[0] = True
    last = np.maximum.accumulate(np.where(moved, np.arange(q.shape[0])[:, None], 0), axis=0)
    return np.take_along_axis(signs, last, axis=0)
