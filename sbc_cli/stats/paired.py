"""Paired comparisons of a policy against a reference over the sets they share.

The sweep runs every policy of a set from the same initial condition (the
set's Theta, offsets, wrong bolts and path planes), so a set is a matched
pair across policies: the Wilcoxon signed-rank test on the per-set
differences uses that pairing, where the paper's Mann-Whitney U test
(`sbc_cli.stats.compare`) treats the samples as independent. The set is the
unit, not the approach: the six approaches of a set share its Theta, so they
are not independent of each other. Per set a measure is summarised as the
mean over its approaches (success rate, helpfulness, friendliness) or the
median completion time of its successful approaches (a set with none has no
time and drops out of that measure's pairs). This module owns those
summaries, the paired test and the wins/ties/losses tally over conditions
with Holm's correction; it reads tables only, never logs or files.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from sbc_cli.stats.compare import holm

__all__ = ["BETTER", "PAIR_KEYS", "PairedTest", "SetTable", "CORRECTIONS", "per_set",
           "paired_tests", "tally", "wilcoxon_paired", "wilcoxon_method", "min_attainable_p",
           "StratifiedTest", "stratified_signed_rank", "stratified_tests", "min_stratified_p",
           "sets_needed",
           "CI_Z"]

CI_Z = 1.959963984540054
"""The two-sided 95 % normal quantile of the paired differences' interval."""

BETTER: dict[str, int] = {"success": +1, "completion_time": -1, "friendliness": +1,
                          "helpfulness": 0}
"""Which direction of each measure is better: +1 higher, -1 lower, 0 neither.

Helpfulness has no better direction: the paper's Discussion shows more help
is not always better ("many researchers believed that it was better for the
robot to provide more help ... proved not always valid"), so its tally
counts "above" and "below" instead of wins and losses.
"""

PAIR_KEYS: tuple[str, ...] = ("intent_level", "autonomy_level", "set")
"""The columns that identify a set of a condition (its paired initial condition)."""


@dataclass(frozen=True)
class PairedTest:
    """One policy against the reference in one condition, for one measure."""

    condition: str
    policy: str
    reference: str
    measure: str
    n_pairs: int
    median_policy: float
    median_reference: float
    median_difference: float  # policy minus reference, per set
    statistic: float
    p: float
    p_adjusted: float = math.nan
    direction: int = 0  # sign of the median difference (of the mean where the median is 0)

    def to_json(self) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in self.__dict__.items()}


def per_set(table: pd.DataFrame, measure: str) -> pd.DataFrame:
    """One value per (condition, set, policy): the set's summary of `measure`."""
    keys = [*PAIR_KEYS, "policy"]
    df = table[[*keys, measure] + (["success"] if measure == "completion_time" else [])].copy()
    if measure == "completion_time":
        df = df[df["success"].fillna(False).astype(bool)]
        values = df.groupby(keys, sort=True)[measure].median()
    else:
        df[measure] = df[measure].astype(float)
        values = df.groupby(keys, sort=True)[measure].mean()
    return values.rename(measure).reset_index()


def wilcoxon_paired(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float, float]:
    """Two-sided Wilcoxon signed-rank test of the pairs x - y: (statistic, p).

    scipy.stats.wilcoxon with zero differences dropped ("wilcox") and the
    method `wilcoxon_method` picks: the exact null distribution for up to 50
    non-zero differences without ties, otherwise the normal approximation
    with the tie correction (scipy's own fallback there is a permutation
    test, correct but about a hundred times slower, and per-set success
    rates tie often). All differences zero gives p = 1 (no evidence of any
    difference); no pairs gives NaN.
    """
    from scipy.stats import wilcoxon

    d = np.asarray(x, dtype=float) - np.asarray(y, dtype=float)
    if d.size == 0:
        return math.nan, math.nan
    if not np.any(d != 0):
        return 0.0, 1.0
    res = wilcoxon(x, y, alternative="two-sided", method=wilcoxon_method(d))
    return float(res.statistic), float(res.pvalue)


def wilcoxon_method(d: NDArray[np.float64]) -> str:
    """"exact" for at most 50 non-zero differences with distinct magnitudes, else "approx"."""
    nz = np.abs(d[d != 0])
    return "exact" if nz.size <= 50 and np.unique(nz).size == nz.size else "approx"


def min_attainable_p(n_pairs: int) -> float:
    """The smallest two-sided p `wilcoxon_paired` can give with n pairs: the exact test's
    2 / 2^n (all differences on one side, no tie), or, where `wilcoxon_method` switches to
    the normal approximation (tied magnitudes), its 2 Phi(-sqrt(n)) with every magnitude
    tied (the tie correction then leaves the variance n (n + 1)^2 / 16), whichever is
    smaller."""
    if n_pairs <= 0:
        return math.nan
    return min(2.0 / 2.0 ** n_pairs, _normal_p(math.sqrt(n_pairs)))


class SetTable:
    """The per-set summaries of every policy of a table, per measure, computed once.

    `wide[measure]` has one row per (intent_level, autonomy_level, set) and one
    column per policy; any pair of policies is then tested from it.
    """

    def __init__(self, table: pd.DataFrame, measures: Sequence[str]):
        self.wide = {m: per_set(table, m).pivot_table(index=list(PAIR_KEYS), columns="policy",
                                                      values=m, aggfunc="first")
                     for m in measures}


CORRECTIONS = ("holm", "none")
"""`correction` values: Holm's step-down over a family, or none (p_adjusted = p)."""


def paired_tests(table: pd.DataFrame | SetTable, reference: str, policies: Sequence[str],
                 measures: Sequence[str], label: Any = None,
                 correction: str = "holm") -> list[PairedTest]:
    """Paired tests of every policy against the reference, per condition and measure.

    The correction (Holm by default) is applied per (policy, measure) over the
    conditions (the family a wins/ties/losses tally is read from).

    Args:
        table: per-approach rows with PAIR_KEYS, `policy` and the measures, or
            their `SetTable` (to test many pairs without summarising again).
        label: callable (intent_level, autonomy_level) -> condition label;
            default "i{intent}_a{autonomy}".
    """
    name = label or (lambda i, a: f"i{i}_a{a}")
    sets = table if isinstance(table, SetTable) else SetTable(table, measures)
    out: list[PairedTest] = []
    for measure in measures:
        wide = sets.wide[measure]
        for policy in policies:
            if policy not in wide or reference not in wide:
                continue
            family = [_test(name(int(i), int(a)), rows, policy, reference, measure)
                      for (i, a), rows in wide[[policy, reference]].groupby(level=[0, 1],
                                                                           sort=True)]
            raw = np.array([t.p for t in family], dtype=float)
            adjusted = holm(raw) if correction == "holm" else raw
            out.extend(PairedTest(**{**t.__dict__, "p_adjusted": float(q)})
                       for t, q in zip(family, adjusted, strict=True))
    return out


def _test(condition: str, rows: pd.DataFrame, policy: str, reference: str,
          measure: str) -> PairedTest:
    both = rows.dropna()
    x, y = both[policy].to_numpy(float), both[reference].to_numpy(float)
    stat, p = wilcoxon_paired(x, y)
    diff = x - y
    med = _median(diff)
    sign = 0.0 if not diff.size else (np.sign(med) if med else np.sign(diff.mean()))
    return PairedTest(condition, policy, reference, measure, int(len(both)), _median(x),
                      _median(y), med, stat, p, direction=int(sign))


def _median(v: NDArray[np.float64]) -> float:
    return float(np.median(v)) if v.size else math.nan


def tally(tests: Sequence[PairedTest], alpha: float = 0.05
          ) -> dict[tuple[str, str], dict[str, Any]]:
    """Wins, ties and losses of each (policy, measure) over its conditions.

    A win is a condition where the policy is better than the reference with
    Holm-adjusted p < alpha (the direction of BETTER, read from the sign of
    the per-set differences); a loss the same the other way; a tie otherwise
    (including no pairs). For helpfulness the keys are "above"/"below".
    """
    out: dict[tuple[str, str], dict[str, Any]] = {}
    for t in tests:
        row = out.setdefault((t.policy, t.measure), {"wins": [], "ties": [], "losses": []})
        sign = BETTER.get(t.measure, 0) or 1
        significant = math.isfinite(t.p_adjusted) and t.p_adjusted < alpha and t.direction != 0
        if not significant:
            row["ties"].append(t.condition)
        elif t.direction * sign > 0:
            row["wins"].append(t.condition)
        else:
            row["losses"].append(t.condition)
    return out


# --------------------------------------------------------------------------- stratified


@dataclass(frozen=True)
class StratifiedTest:
    """A paired comparison over the conditions of a block: the signed-rank test stratified
    by condition, and the mean per-set difference with its 95 % interval."""

    n_pairs: int
    strata: int
    statistic: float  # the sum over the strata of the signed-rank sums W+
    z: float
    p: float
    mean_difference: float  # policy minus reference, over every pair of the block
    ci_low: float
    ci_high: float
    min_p: float  # the smallest p this test can give with these strata's pairs
    direction: int  # the side of the statistic: +1 the policy above, -1 below, 0 neither

    def to_json(self) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in self.__dict__.items()}


def _signed_rank_parts(d: NDArray[np.float64]) -> tuple[float, float, float, int]:
    """(W+, its mean, its variance with the tie correction, non-zero pairs) of one
    stratum's differences, zero differences dropped (scipy's "wilcox")."""
    from scipy.stats import rankdata

    nz = d[d != 0]
    n = int(nz.size)
    if not n:
        return 0.0, 0.0, 0.0, 0
    mag = np.abs(nz)
    w = float(rankdata(mag)[nz > 0].sum())
    _, t = np.unique(mag, return_counts=True)
    var = n * (n + 1) * (2 * n + 1) / 24.0 - float(((t ** 3) - t).sum()) / 48.0
    return w, n * (n + 1) / 4.0, var, n


def _normal_p(z: float) -> float:
    from scipy.stats import norm

    return float(2.0 * norm.sf(abs(z)))


def min_stratified_p(pairs: Sequence[int]) -> float:
    """The smallest two-sided p `stratified_signed_rank` can give with these pairs per
    stratum: every difference on one side and, in each stratum, every magnitude tied (the
    tie correction's smallest variance, n (n + 1)^2 / 16; distinct magnitudes give a
    larger p)."""
    n = np.asarray([k for k in pairs if k > 0], dtype=float)
    if not n.size:
        return math.nan
    mean = float((n * (n + 1) / 4.0).sum())
    var = float((n * (n + 1) ** 2 / 16.0).sum())
    return _normal_p(mean / math.sqrt(var))


def stratified_signed_rank(diffs: Sequence[NDArray[np.float64]]) -> StratifiedTest:
    """The Wilcoxon signed-rank test stratified by condition (the paired form of van
    Elteren's test): each condition's per-set differences are ranked within it, the
    signed-rank sums are added over the conditions and compared with their mean and
    tie-corrected variance under no difference (normal approximation, two-sided).
    Zero differences drop out (as in `wilcoxon_paired`); every difference zero gives
    p = 1, no pair NaN. The mean difference and its 95 % normal interval are over every
    pair of the block.
    """
    parts = [np.asarray(d, dtype=float) for d in diffs]
    parts = [d[np.isfinite(d)] for d in parts]
    allp = np.concatenate(parts) if parts else np.zeros(0)
    stats = [_signed_rank_parts(d) for d in parts if d.size]
    w, mean, var = (sum(x[k] for x in stats) for k in range(3))
    n = int(allp.size)
    md = float(allp.mean()) if n else math.nan
    half = CI_Z * float(allp.std(ddof=1)) / math.sqrt(n) if n > 1 else math.nan
    floor = min_stratified_p([d.size for d in parts])
    if not n:
        return StratifiedTest(0, 0, math.nan, math.nan, math.nan, md, math.nan, math.nan,
                              floor, 0)
    if var <= 0:  # every difference zero: no evidence of any difference
        return StratifiedTest(n, len(stats), w, 0.0, 1.0, md, md, md, floor, 0)
    z = (w - mean) / math.sqrt(var)
    return StratifiedTest(n, len(stats), w, z, _normal_p(z), md, md - half, md + half, floor,
                          int(np.sign(z)))


def stratified_tests(table: pd.DataFrame | SetTable, reference: str, policies: Sequence[str],
                     measures: Sequence[str], groups: Sequence[tuple[str, Sequence[int],
                                                                     Sequence[int]]],
                     correction: str = "holm"
                     ) -> list[tuple[str, str, str, StratifiedTest, float, int]]:
    """The stratified paired test of every policy against the reference over each group
    of conditions (name, intent levels, autonomy levels), per measure: (policy, group,
    measure, test, adjusted p, family). The correction (Holm by default) runs per (policy,
    measure) over its groups that have pairs, the family."""
    sets = table if isinstance(table, SetTable) else SetTable(table, measures)
    out: list[tuple[str, str, str, StratifiedTest, float, int]] = []
    for measure in measures:
        wide = sets.wide[measure]
        for policy in policies:
            if policy not in wide or reference not in wide:
                continue
            diff = (wide[policy] - wide[reference]).dropna()
            levels = diff.index.to_frame(index=False)
            tests = []
            for _, intents, autonomies in groups:
                keep = (levels["intent_level"].isin(intents)
                        & levels["autonomy_level"].isin(autonomies)).to_numpy()
                tests.append(stratified_signed_rank(
                    [g.to_numpy(float) for _, g in diff[keep].groupby(level=[0, 1], sort=True)]))
            raw = np.array([t.p for t in tests], dtype=float)
            adjusted = holm(raw) if correction == "holm" else raw
            family = max(1, int(np.isfinite(raw).sum())) if correction == "holm" else 1
            out.extend((policy, g[0], measure, t, float(q), family)
                       for g, t, q in zip(groups, tests, adjusted, strict=True))
    return out


def sets_needed(strata: int, level: float, stratified: bool, limit: int = 1000) -> int | None:
    """The fewest sets per condition with which a test can reach p < level: the exact
    per-condition signed-rank test (2 / 2^n) or the stratified one over `strata`
    conditions; None beyond `limit`."""
    for n in range(1, limit + 1):
        floor = min_stratified_p([n] * strata) if stratified else min_attainable_p(n)
        if floor < level:
            return n
    return None

