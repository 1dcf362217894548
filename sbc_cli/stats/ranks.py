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
from scipy.special import comb
from scipy.stats import mannwhitneyu, spearmanr

__all__ = ["MannWhitney", "mann_whitney", "min_mann_whitney_p", "spearman"]


@dataclass(frozen=True)
class MannWhitney:
    """The U statistic of the first sample and the two-sided p value."""

    U: float
    p: float


def mann_whitney(x: ArrayLike, y: ArrayLike) -> MannWhitney:
    """Two-sided Mann-Whitney U of x against y (scipy's default method); both non-empty."""
    res = mannwhitneyu(np.asarray(x, dtype=float), np.asarray(y, dtype=float),
                       alternative="two-sided")
    return MannWhitney(float(res.statistic), float(res.pvalue))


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
