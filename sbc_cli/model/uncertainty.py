"""Uncertainty functions of docs/model.md §2 (CIIU4, CAU8, CAU10).

Pure functions; estimating sigma_n and sigma_a from a calibration run is the
simulator's job (`sbc_cli.sim.calibration`), not this module's.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import erf

__all__ = ["fuse_modalities", "convolve_autonomy", "isotropic", "encounter_probability"]


def fuse_modalities(sigma_e: ArrayLike, sigma_h: ArrayLike) -> NDArray[np.float64]:
    """Per-axis std of the fused eye-hand Gaussian, paper eq. CIIU4."""
    ve = np.asarray(sigma_e, dtype=float) ** 2
    vh = np.asarray(sigma_h, dtype=float) ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(ve + vh > 0, ve * vh / np.where(ve + vh > 0, ve + vh, 1.0), 0.0)
    return np.sqrt(v)


def convolve_autonomy(sigma_s: ArrayLike, sigma_w: ArrayLike) -> NDArray[np.float64]:
    """Per-axis std of sensing convolved with hardware, paper eq. CAU8."""
    s, w = np.asarray(sigma_s, dtype=float), np.asarray(sigma_w, dtype=float)
    result: NDArray[np.float64] = np.sqrt(s**2 + w**2)
    return result


def isotropic(per_axis_sigma: ArrayLike) -> float:
    """Isotropic re-estimate: the std whose variance is the mean per-axis variance."""
    s = np.asarray(per_axis_sigma, dtype=float)
    return float(np.sqrt(np.mean(s**2)))


def encounter_probability(R: ArrayLike, sigma_a: float) -> NDArray[np.float64]:
    """Probability that the end point lies beyond radius R, paper eq. CAU10."""
    r = np.asarray(R, dtype=float)
    if sigma_a <= 0:
        return np.where(r <= 0, 1.0, 0.0)
    s2 = sigma_a**2
    tail = 1.0 - erf(r / np.sqrt(2 * s2))
    result: NDArray[np.float64] = tail + np.sqrt(2 / (np.pi * s2)) * r * np.exp(-(r**2) / (2 * s2))
    return result
