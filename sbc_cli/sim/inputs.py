"""Synthesized human and robot inputs of the paper's simulation (SS1-SS3).

Pure functions of positions and per-approach parameters; no scene, no I/O.
Inputs are velocities in m/s; one control step moves the tip by input / rate.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["human_input", "robot_input", "unit", "side_direction"]

Vec = NDArray[np.float64]


def unit(v: Vec, tol: float = 1e-12) -> Vec:
    """v / |v|, or the zero vector when |v| <= tol."""
    n = math.sqrt(float(v @ v))
    return v / n if n > tol else np.zeros_like(v)


def side_direction(u: Vec, axis_hint: Vec) -> Vec:
    """Unit vector w = k x u, k the part of axis_hint perpendicular to u.

    Rotating u by theta about k (k perpendicular to u) gives u cos(theta) +
    w sin(theta). When axis_hint is parallel to u, any perpendicular works;
    we take one from the coordinate axis least aligned with u.
    """
    k = axis_hint - float(axis_hint @ u) * u
    if float(k @ k) < 1e-18:
        e = np.zeros(3)
        e[int(np.argmin(np.abs(u)))] = 1.0
        k = e - float(e @ u) * u
    k = k / math.sqrt(float(k @ k))
    # np.cross costs ~15 us on 3-vectors; this is the simulator's hot path.
    return np.array([k[1] * u[2] - k[2] * u[1], k[2] * u[0] - k[0] * u[2],
                     k[0] * u[1] - k[1] * u[0]])


def human_input(tip: Vec, true_target: Vec, Theta: float, D: float, speed: float,
                axis_hint: Vec) -> Vec:
    """Synthesized human input x'_t = R(theta_t) u_t A', paper eqs. SS1-SS2.

    theta_t = Theta * b_t / D with b_t the distance to the true target; the
    rotation axis is the part of the approach's fixed axis_hint perpendicular
    to u_t (docs/simulation.md).
    """
    v = true_target - tip
    b = math.sqrt(float(v @ v))
    if b <= 1e-12:
        return np.zeros(3)
    u = v / b
    theta = Theta * b / D
    w = side_direction(u, axis_hint)
    return speed * (math.cos(theta) * u + math.sin(theta) * w)


def robot_input(tip: Vec, nominal: Vec, speed: float, rate_hz: float) -> Vec:
    """Robot input y_t straight to the nominal target, paper eq. SS3.

    Magnitude min(A', d_t * rate): the smaller of the human speed and the
    speed that reaches the nominal target in one control step.
    """
    v = nominal - tip
    d = math.sqrt(float(v @ v))
    if d <= 1e-12:
        return np.zeros(3)
    return v / d * min(speed, d * rate_hz)
