"""Tests across more than two groups: the Kruskal-Wallis H test.

`kruskal_wallis` asks whether several samples (one policy's questionnaire
scores in each experiment condition, say) come from the same distribution,
the rank-based extension of the Mann-Whitney U test that `compare` runs
between two policies. It wraps `scipy.stats.kruskal` with the cases scipy
refuses made explicit: fewer than two non-empty groups give no test, and
groups whose values are all the same are identical distributions (p = 1).
This module owns the statistic only; it must not read files or know about
findings.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import kruskal

__all__ = ["KruskalResult", "kruskal_wallis"]


@dataclass(frozen=True)
class KruskalResult:
    """The H statistic, its p value and the group sizes it was computed from.

    `p` is NaN when there is no test (fewer than two non-empty groups).
    """

    statistic: float
    p: float
    sizes: tuple[int, ...]

    @property
    def tested(self) -> bool:
        return math.isfinite(self.p)


def kruskal_wallis(groups: Sequence[ArrayLike]) -> KruskalResult:
    """Kruskal-Wallis H test of the non-empty groups (NaN values dropped)."""
    clean = [a[np.isfinite(a)] for a in (np.asarray(g, dtype=float).ravel() for g in groups)]
    sizes = tuple(len(a) for a in clean)
    used = [a for a in clean if len(a)]
    if len(used) < 2:
        return KruskalResult(math.nan, math.nan, sizes)
    if len(np.unique(np.concatenate(used))) == 1:
        # scipy refuses a sample of one repeated value; every group is then the same
        return KruskalResult(0.0, 1.0, sizes)
    res = kruskal(*used)
    return KruskalResult(float(res.statistic), float(res.pvalue), sizes)
