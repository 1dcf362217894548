"""The paper's two per-timestep measures, helpfulness and friendliness (docs/model.md §5).

Pure, vectorised numpy over arrays of shape (N, 3) and (N,) (a single step of
shape (3,) and () works too). The zero-vector tests use physical tolerances
passed in by the caller: a speed for the inputs x_t, y_t, m_t (config
`metrics.zero_speed`) and a distance for v_cT (`metrics.zero_distance`); a
vector whose norm is at or below its tolerance counts as zero. This module
owns the math only; it must not read logs, know about approaches or import
pandas.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["helpfulness", "friendliness", "cosine", "step_measures"]


def _norm(v: NDArray[np.float64]) -> NDArray[np.float64]:
    result: NDArray[np.float64] = np.sqrt(np.einsum("...i,...i->...", v, v))
    return result


def cosine(a: ArrayLike, b: ArrayLike, tol: float, tol_b: float | None = None
           ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Cosine of the angle between rows of a and b, with zero masks.

    Args:
        a: vectors, shape (N, 3).
        b: vectors, shape (N, 3).
        tol: norms of a at or below this are zero vectors.
        tol_b: the same for b (default: tol).

    Returns:
        (cos, a_zero, b_zero): cos is clipped to [-1, 1] and 0 where either
        vector is zero; the masks say which rows of a and b are zero.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    na, nb = _norm(a), _norm(b)
    a_zero, b_zero = na <= tol, nb <= (tol if tol_b is None else tol_b)
    ok = ~(a_zero | b_zero)
    denom = np.where(ok, na * nb, 1.0)
    cos = np.where(ok, np.einsum("...i,...i->...", a, b) / denom, 0.0)
    return np.clip(cos, -1.0, 1.0), a_zero, b_zero


def helpfulness(alpha: ArrayLike, y: ArrayLike, v_cT: ArrayLike, speed_tol: float,
                distance_tol: float) -> NDArray[np.float64]:
    """Helpfulness H_t = alpha cos(y_t, v_cT), 0 if either vector is zero; paper eq. MHF1.

    Args:
        alpha: arbitration weight of the robot, shape (N,).
        y: robot input y_t (m/s), shape (N, 3).
        v_cT: end effector to the true target (m), shape (N, 3).
        speed_tol: |y_t| at or below this (m/s) is zero.
        distance_tol: |v_cT| at or below this (m) is zero.
    """
    cos, _, _ = cosine(y, v_cT, speed_tol, distance_tol)
    return np.asarray(alpha, dtype=np.float64) * cos


def friendliness(x: ArrayLike, m: ArrayLike, speed_tol: float) -> NDArray[np.float64]:
    """Friendliness F_t = cos(x_t, m_t); 1 if both are zero, -1 if one is; paper eq. MHF2.

    Args:
        x: human input x_t (m/s), shape (N, 3).
        m: final command m_t (m/s), shape (N, 3).
        speed_tol: speeds at or below this (m/s) are zero.
    """
    cos, x_zero, m_zero = cosine(x, m, speed_tol)
    return np.where(x_zero & m_zero, 1.0, np.where(x_zero | m_zero, -1.0, cos))


def step_measures(alpha: ArrayLike, x: ArrayLike, y: ArrayLike, m: ArrayLike, v_cT: ArrayLike,
                  zero_speed: float, zero_distance: float
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(H_t, F_t) of every step, paper eqs. MHF1-MHF2, with the two zero tolerances."""
    return (helpfulness(alpha, y, v_cT, zero_speed, zero_distance),
            friendliness(x, m, zero_speed))
