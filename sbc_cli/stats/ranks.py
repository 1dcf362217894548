"""Rank tests of two samples and of a trend: Mann-Whitney U, its floor, Spearman's rho.

`mann_whitney` is the two-sided Mann-Whitney U test every comparison of
two policies runs (`compare`, the findings' extra tests), `min_mann_whitney_p`
the smallest p such a test of n1 against n2 values can give (whether a
threshold is reachable at all), and `spearman` the rank correlation of a
measure with a level, with the cases scipy refuses (fewer than two distinct
values) made explicit as NaN. They wrap scipy; this module owns the
statistics only and must not read files or know about findings.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import comb, ndtr
from scipy.stats import mannwhitneyu, spearmanr

__all__ = ["MannWhitney", "mann_whitney", "min_mann_whitney_p", "spearman"]


@dataclass(frozen=True)
class MannWhitney:
    """The U statistic of the first sample and the two-sided p value."""

    U: float
    p: float


def mann_whitney(x: ArrayLike, y: ArrayLike) -> MannWhitney:
    """Two-sided Mann-Whitney U of x against y (scipy's default method); both non-empty.

    scipy's `mannwhitneyu` with its "auto" method: the exact distribution when a sample
    has at most 8 values and there are no ties (scipy itself runs it), else the normal
    approximation with the tie correction and the continuity correction, which is
    computed here with scipy's own formula and operations, in their order (the same
    bits; a test holds it to scipy's on random and tied samples): scipy's wrapper costs
    about a millisecond a call, and `sbc check`'s resampling makes thousands.
    """
    xa, ya = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    n1, n2 = int(xa.size), int(ya.size)
    xy = np.concatenate([xa, ya])
    ranks, t = _average_ranks(xy)
    if not (n1 > 8 and n2 > 8) and not bool((t > 1).any()):
        res = mannwhitneyu(xa, ya, alternative="two-sided")
        return MannWhitney(float(res.statistic), float(res.pvalue))
    u1 = ranks[:n1].sum() - n1 * (n1 + 1) / 2
    u = np.maximum(u1, n1 * n2 - u1)
    tf = t.astype(float)
    tie_term = np.sum(tf ** 3 - tf)
    n = n1 + n2
    spread = np.sqrt(n1 * n2 / 12 * ((n + 1) - tie_term / (n * (n - 1))))
    with np.errstate(divide="ignore", invalid="ignore"):
        z = (u - n1 * n2 / 2 - 0.5) / spread
    p = np.clip(ndtr(-z) * 2, 0.0, 1.0)
    return MannWhitney(float(u1), float(p))


def _average_ranks(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The average ranks of v (1-based, ties get the mean of their ranks) and the size of
    each group of equal values, in sorted order (`scipy.stats.rankdata`'s "average")."""
    order = np.argsort(v, kind="mergesort")
    sorted_v = v[order]
    edges = np.flatnonzero(np.r_[True, sorted_v[1:] != sorted_v[:-1], True])
    t = np.diff(edges)
    ranks = np.empty(v.size)
    ranks[order] = np.repeat((edges[:-1] + edges[1:] + 1) / 2.0, t)
    return ranks, t


def min_mann_whitney_p(n1: int, n2: int) -> float:
    """The smallest two-sided p an exact Mann-Whitney U test of n1 vs n2 values can give."""
    if n1 < 1 or n2 < 1:
        return 1.0
    return min(1.0, 2.0 / float(comb(n1 + n2, n1, exact=True)))


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation of y with x; NaN with fewer than two distinct x or y."""
    if len(x) < 2 or len(set(y)) < 2 or len(set(x)) < 2:
        return math.nan
    return float(spearmanr(x, y).statistic)
