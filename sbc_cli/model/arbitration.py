"""The arbitration model of docs/model.md §1: the two confidences and the blending.

The three policies built from them live in `sbc_cli.model.policies`.

Pure numpy functions of distance and uncertainty estimates; no I/O, no
randomness, no scene. Distances are metres. Every function accepts scalars
or arrays and broadcasts.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import erf, erfinv

__all__ = [
    "conf_in",
    "conf_au",
    "intent_regulation",
    "blend",
]

FloatArray = NDArray[np.float64]


def intent_regulation(sigma_n: ArrayLike, D: float, E: float) -> FloatArray:
    """Regulation a of the intent confidence, paper eq. CIIU7."""
    s = np.asarray(sigma_n, dtype=float)
    result: FloatArray = 1.0 - (s - D) ** 2 / E
    return result


def conf_in(d: ArrayLike, sigma_n: ArrayLike, D: float, E: float) -> FloatArray:
    """Intent confidence, paper eq. CIIU6."""
    dd = np.asarray(d, dtype=float)
    a = intent_regulation(sigma_n, D, E)
    if np.any(a <= 0):
        raise ValueError(f"E = {E} must exceed (sigma_n - D)^2 so that a > 0 (CIIU7)")
    inside = dd <= D
    value = erf((1.0 - np.minimum(dd, D) / D) / a)
    return np.where(inside, value, 0.0)


def conf_au(d: ArrayLike, sigma_a: ArrayLike, D: float, gamma: float) -> FloatArray:
    """Autonomy confidence, paper eq. CAU11-CAU12 in docs/model.md §1's unit-safe form.

    conf_au(d) = erf(d * erfinv(gamma) / sigma_a) for d <= D, so that
    conf_au(sigma_a) = gamma. sigma_a = 0 is a perfect robot (1 for d > 0);
    d = 0 gives 0 for any sigma_a (erf(0)), including sigma_a = 0, where the
    robot is already on its target and has nothing to contribute.
    """
    dd = np.asarray(d, dtype=float)
    sa = np.asarray(sigma_a, dtype=float)
    k = float(erfinv(gamma))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        arg = np.where(sa > 0, dd * k / np.where(sa > 0, sa, 1.0), np.where(dd > 0, np.inf, 0.0))
    value = erf(arg)
    return np.where(dd <= D, value, 0.0)


def blend(x: ArrayLike, y: ArrayLike, alpha: ArrayLike) -> FloatArray:
    """Final motion command m = (1 - alpha) x + alpha y, paper eq. FSA2.

    x and y have the vector on the last axis; alpha broadcasts over it.
    """
    xx = np.asarray(x, dtype=float)
    yy = np.asarray(y, dtype=float)
    a = np.asarray(alpha, dtype=float)[..., None]
    result: FloatArray = (1.0 - a) * xx + a * yy
    return result
