"""Synthesized human and robot inputs of the paper's simulation (SS1-SS3).

Pure functions of positions and per-approach parameters; no scene, no I/O.
Inputs are velocities in m/s; one control step moves the tip by input / rate.
`human_inputs` and `robot_inputs` are the batched forms (many approaches as
rows) that the engine calls; `human_input` and `robot_input` are the same
functions for one approach.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["human_input", "robot_input", "human_inputs", "robot_inputs"]

Vec = NDArray[np.float64]


def human_input(tip: Vec, true_target: Vec, Theta: float, D: float, speed: float,
                axis_hint: Vec) -> Vec:
    """Synthesized human input of one approach (`human_inputs` for one row)."""
    rows = [np.asarray(v, dtype=float)[None] for v in (tip, true_target, axis_hint)]
    result: Vec = human_inputs(rows[0], rows[1], np.array([Theta]), D, speed, rows[2])[0]
    return result


def robot_input(tip: Vec, nominal: Vec, speed: float, rate_hz: float) -> Vec:
    """Robot input of one approach (`robot_inputs` for one row)."""
    tips, nominals = np.asarray(tip, dtype=float)[None], np.asarray(nominal, dtype=float)[None]
    result: Vec = robot_inputs(tips, nominals, speed, rate_hz)[0]
    return result


def _norms(v: Vec) -> Vec:
    result: Vec = np.sqrt((v * v).sum(axis=1))
    return result


def human_inputs(tip: Vec, true_target: Vec, Theta: Vec, D: float, speed: float,
                 axis_hint: Vec) -> Vec:
    """Synthesized human inputs x'_t = R(theta_t) u_t A', paper eqs. SS1-SS2 (rows: approaches).

    theta_t = Theta * min(1, b_t / D) with b_t the distance to the true target:
    Theta is the initial angle, never exceeded where b_t > D (docs/world.md);
    the rotation axis is the part of the approach's fixed axis_hint
    perpendicular to u_t (docs/simulation.md). Arrays (N, 3), Theta (N,);
    zero at the target.
    """
    v = true_target - tip
    b = _norms(v)
    far = b > 1e-12
    u = v / np.where(far, b, 1.0)[:, None]
    theta = Theta * np.minimum(1.0, b / D)
    k = axis_hint - (axis_hint * u).sum(axis=1)[:, None] * u
    parallel = (k * k).sum(axis=1) < 1e-18
    if parallel.any():
        # any perpendicular serves: the one from the axis least aligned with u
        e = np.zeros_like(u)
        e[np.arange(len(u)), np.argmin(np.abs(u), axis=1)] = 1.0
        alt = e - (e * u).sum(axis=1)[:, None] * u
        k = np.where(parallel[:, None], alt, k)
    k = k / _norms(k)[:, None]
    w = np.stack([k[:, 1] * u[:, 2] - k[:, 2] * u[:, 1], k[:, 2] * u[:, 0] - k[:, 0] * u[:, 2],
                  k[:, 0] * u[:, 1] - k[:, 1] * u[:, 0]], axis=1)
    x = speed * (np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * w)
    return np.where(far[:, None], x, 0.0)


def robot_inputs(tip: Vec, nominal: Vec, speed: float | Vec, rate_hz: float) -> Vec:
    """Robot inputs y_t straight to the nominal target, paper eq. SS3 (rows: approaches).

    Magnitude min(A', d_t * rate): the smaller of the human speed and the
    speed that reaches the nominal target in one control step.
    """
    v = nominal - tip
    d = _norms(v)
    far = d > 1e-12
    return np.where(far[:, None], v / np.where(far, d, 1.0)[:, None]
                    * np.minimum(speed, d * rate_hz)[:, None], 0.0)
