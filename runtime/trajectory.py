"""Trajectories: the cubic joint profile of thesis eqs. (6.5)-(6.10) and the straight
Cartesian line at uniform speed of the path mode (chapter V, Fig. 16)."""
from __future__ import annotations

import numpy as np


def cubic_coefficients(theta0, theta1, T):
    """a0..a3 of theta(t) = a0 + a1 t + a2 t^2 + a3 t^3 with theta(0) = theta0, theta(T) = theta1
    and zero velocity at both ends (eqs. 6.1-6.4): a1 = 0, a2 = 3/T^2 d, a3 = -2/T^3 d."""
    theta0 = np.asarray(theta0, dtype=float)
    d = np.asarray(theta1, dtype=float) - theta0
    T = float(T)
    if not T > 0:
        raise ValueError(f"planned travel time must be positive, got {T}")
    return theta0, np.zeros_like(d), 3.0 * d / T ** 2, -2.0 * d / T ** 3


def cubic(theta0, theta1, T, t):
    """Position, velocity and acceleration at times t (array) for every joint: shape (len(t), n)."""
    a0, a1, a2, a3 = cubic_coefficients(theta0, theta1, T)
    t = np.clip(np.asarray(t, dtype=float), 0.0, float(T))[..., None]
    pos = a0 + a1 * t + a2 * t ** 2 + a3 * t ** 3
    vel = a1 + 2 * a2 * t + 3 * a3 * t ** 2
    acc = 2 * a2 + 6 * a3 * t
    return pos, vel, acc


def straight_line(start, end, duration, steps):
    """Times and poses (x, y, phi) along the segment start -> end at uniform speed."""
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    if steps < 1:
        raise ValueError("a path needs at least one step")
    s = np.linspace(0.0, 1.0, steps + 1)
    return s * float(duration), start + s[:, None] * (end - start)
