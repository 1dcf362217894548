"""Mann-Whitney comparisons of each policy against the reference, and success rates.

`compare` takes the per-approach table of `sbc metrics` (docs/metrics.md)
and, for every group (by default every uncertainty condition), every measure
and every non-reference policy, runs a two-sided `scipy.stats.mannwhitneyu`
of that policy's approaches against the reference policy's, with medians,
the rank-biserial effect size and the paper's significance marker; it also
gives each policy's success rate with a binomial confidence interval.
Inputs are gathered by `sbc_cli.metrics.gather` (tables, logs, run folders).
docs/compare.md is the long form, including the JSON schema of
`CompareResult.to_json`. This module owns the statistics; it must not
print, read or write files or import click.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.stats import binomtest

from sbc_cli.config import Config
from sbc_cli.errors import ConfigError
from sbc_cli.files.tables import TableError, as_bool
from sbc_cli.model.names import REFERENCE_POLICY
from sbc_cli.model.policies import POLICY_LABELS
from sbc_cli.stats.defaults import DEFAULT_GROUP_BY, DEFAULT_MEASURES
from sbc_cli.stats.ranks import mann_whitney

__all__ = [
    "CI_LEVEL",
    "CI_METHOD",
    "DEFAULT_GROUP_BY",
    "DEFAULT_MEASURES",
    "JSON_SCHEMA",
    "MARKERS",
    "SUCCESS_COLUMNS",
    "SUCCESS_ONLY_MEASURES",
    "TEST_COLUMNS",
    "TEST_NAMES",
    "CompareError",
    "CompareResult",
    "CompareSpec",
    "compare",
    "holm",
    "marker",
    "rank_biserial",
]

SUCCESS_ONLY_MEASURES: frozenset[str] = frozenset({"completion_time"})
"""Measures compared over successful approaches only (docs/model.md §4)."""

MARKERS: tuple[str, ...] = ("dot", "circle", "cross", "none")
"""p_adjusted < thresholds[0], < thresholds[1], otherwise, and "no test possible"."""

CI_METHOD = "wilson"
"""Binomial interval of the success rates: Wilson score (see docs/compare.md)."""
CI_LEVEL = 0.95

JSON_SCHEMA = "sbc.compare/1"
"""The `schema` value of `CompareResult.to_json`; bumped on incompatible changes."""

TEST_COLUMNS: tuple[str, ...] = (
    "measure", "policy", "reference", "n_policy", "n_reference", "median_policy",
    "median_reference", "U", "p", "p_adjusted", "effect_size", "marker", "test", "statistic",
)
"""Columns of `CompareResult.tests` after the group_by columns."""
SUCCESS_COLUMNS: tuple[str, ...] = ("policy", "n", "successes", "rate", "ci_low", "ci_high")
"""Columns of `CompareResult.success` after the group_by columns."""

_CORRECTIONS = (None, "holm")

TEST_NAMES = {"mannwhitneyu": "scipy.stats.mannwhitneyu",
              "wilcoxon": "scipy.stats.wilcoxon on per-participant means",
              "mixedlm": "statsmodels MixedLM, random intercept per participant"}
"""The `test` column's values and the method each names (`method.test` of the JSON)."""


@dataclass(frozen=True)
class CompareSpec:
    """What to compare and how, as `sbc compare`'s options say; None takes the default of
    the data compared (`sbc_cli.stats.comparisons`).

    Attributes:
        measures: the columns to compare.
        group_by: the columns a group is made of; () is the whole table.
        reference: the policy every other one is tested against.
        thresholds: (p1, p2), or "sim" / "exp" for the config's `stats` pair.
        correction: None or "holm".
        test: for experiment data, "auto" (participants as the unit,
            `sbc_cli.stats.nested`) or "mannwhitney" (approaches as independent, as the
            paper did); the simulations are always compared by Mann-Whitney.
    """

    measures: tuple[str, ...] | None = None
    group_by: tuple[str, ...] | None = None
    reference: str = REFERENCE_POLICY
    thresholds: tuple[float, float] | str | None = None
    correction: str | None = None
    test: str = "auto"

    def arguments(self, config: Config, measures: tuple[str, ...],
                  group_by: tuple[str, ...], thresholds: str) -> dict[str, Any]:
        """`compare` keyword arguments: this spec, with the given defaults for unset fields
        (`thresholds`: "sim" or "exp")."""
        pair = self.thresholds if self.thresholds is not None else thresholds
        if isinstance(pair, str):
            pair = config.stats.sim_thresholds if pair == "sim" else config.stats.exp_thresholds
        return {"measures": self.measures or measures,
                "group_by": group_by if self.group_by is None else self.group_by,
                "reference": self.reference, "thresholds": pair,
                "correction": self.correction}


class CompareError(ConfigError):
    """An argument of `compare` that does not fit the table (unknown column, bad thresholds).

    A ConfigError, so the CLI reports it as a usage error (exit 2).
    """


@dataclass
class CompareResult:
    """What `compare` returns.

    Attributes:
        tests: one row per group x measure x non-reference policy; columns are the
            group_by columns then `TEST_COLUMNS`.
        success: one row per group x policy present; group_by columns then
            `SUCCESS_COLUMNS`.
        measures, group_by, reference, thresholds, correction: the arguments used.
        policies: the non-reference policies compared, in table order.
        warnings: groups without the reference policy, ignored rows, and the like.
    """

    tests: pd.DataFrame
    success: pd.DataFrame
    measures: tuple[str, ...]
    group_by: tuple[str, ...]
    reference: str
    thresholds: tuple[float, float]
    correction: str | None
    policies: tuple[str, ...] = ()
    n_rows: int = 0
    warnings: list[str] = field(default_factory=list)

    @property
    def tests_used(self) -> list[str]:
        """The `test` values of the rows, in `TEST_NAMES` order."""
        present = set(self.tests["test"]) if "test" in self.tests.columns else set()
        return [t for t in TEST_NAMES if t in present]

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (NaN becomes None), the schema of docs/compare.md."""
        return {
            "schema": JSON_SCHEMA,
            "measures": list(self.measures),
            "group_by": list(self.group_by),
            "reference": self.reference,
            "policies": list(self.policies),
            "thresholds": [float(t) for t in self.thresholds],
            "correction": self.correction,
            "method": {
                "test": ", ".join(TEST_NAMES[t] for t in self.tests_used) or TEST_NAMES[
                    "mannwhitneyu"],
                "alternative": "two-sided",
                "mannwhitneyu_method": "auto",
                "effect_size": "rank-biserial r = 1 - 2 U / (n_policy n_reference)",
                "ci_method": CI_METHOD,
                "ci_level": CI_LEVEL,
            },
            "n_rows": int(self.n_rows),
            "tests": _records(self.tests, self.group_by),
            "success": _records(self.success, self.group_by),
            "warnings": list(self.warnings),
        }


def _plain(v: Any) -> Any:
    """A JSON-safe scalar: numpy types to Python, NaN/NA to None."""
    if v is None or v is pd.NA or v is pd.NaT:
        return None
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer, int)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        return None if not math.isfinite(float(v)) else float(v)
    return v if isinstance(v, str) else str(v)


def _records(df: pd.DataFrame, group_by: Sequence[str]) -> list[dict[str, Any]]:
    rest = [c for c in df.columns if c not in group_by]
    out = []
    for row in df.to_dict(orient="records"):
        rec: dict[str, Any] = {"group": {c: _plain(row[c]) for c in group_by}}
        rec.update({c: _plain(row[c]) for c in rest})
        out.append(rec)
    return out


def rank_biserial(U: float, n_policy: int, n_reference: int) -> float:
    """Rank-biserial correlation r = 1 - 2U/(n1 n2), U the policy's Mann-Whitney statistic.

    r = P(policy < reference) - P(policy > reference) over all pairs, so r > 0
    means the policy's values tend to be smaller than the reference's.
    """
    return 1.0 - 2.0 * U / (n_policy * n_reference)


def marker(p: float, thresholds: tuple[float, float]) -> str:
    """The paper's marker: "dot" below thresholds[0], "circle" below thresholds[1], "cross"."""
    if not math.isfinite(p):
        return "none"
    if p < thresholds[0]:
        return "dot"
    if p < thresholds[1]:
        return "circle"
    return "cross"


def holm(p: ArrayLike) -> NDArray[np.float64]:
    """Holm step-down adjusted p values; NaN entries stay NaN and do not count in m."""
    arr = np.asarray(p, dtype=float)
    out = np.full(arr.shape, np.nan)
    ok = np.isfinite(arr)
    values = arr[ok]
    m = values.size
    if m:
        order = np.argsort(values, kind="stable")
        scaled = (m - np.arange(m)) * values[order]
        adjusted = np.minimum(1.0, np.maximum.accumulate(scaled))
        res = np.empty(m)
        res[order] = adjusted
        out[ok] = res
    return out


def _policy_order(policies: Iterable[str]) -> list[str]:
    """The paper's policies in the paper's order, then any others alphabetically."""
    present = set(policies)
    known = [p for p in POLICY_LABELS if p in present]
    return known + sorted(present - set(known))


def _numeric(table: pd.DataFrame, column: str) -> pd.Series:
    s = table[column]
    if pd.api.types.is_bool_dtype(s):
        return s.astype(float)
    num = pd.to_numeric(s, errors="coerce").astype(float)
    bad = num.isna() & s.notna()
    if bad.any():
        example = s[bad].iloc[0]
        raise CompareError(f"measure column {column!r} is not numeric (e.g. {example!r})")
    return num


def _check_args(table: pd.DataFrame, measures: tuple[str, ...], group_by: tuple[str, ...],
                reference: str, thresholds: tuple[float, float], correction: str | None
                ) -> None:
    columns = [str(c) for c in table.columns]
    listing = ", ".join(columns) or "(none)"
    if "policy" not in table.columns:
        raise CompareError(f"the table has no policy column (columns: {listing})")
    if not measures:
        raise CompareError("no measure to compare")
    for what, names in (("measure", measures), ("group-by", group_by)):
        if len(set(names)) != len(names):
            raise CompareError(f"{what} columns repeat: {', '.join(names)}")
        unknown = [c for c in names if c not in table.columns]
        if unknown:
            raise CompareError(f"unknown {what} column(s) {', '.join(map(repr, unknown))}; "
                               f"the table has: {listing}")
    reserved = {"policy", "success", *measures, *TEST_COLUMNS, *SUCCESS_COLUMNS}
    clash = [c for c in group_by if c in reserved]
    if clash:
        raise CompareError(f"cannot group by {', '.join(map(repr, clash))}: it is compared, "
                           "not a condition")
    if not isinstance(reference, str) or not reference:
        raise CompareError("the reference policy must be a non-empty name")
    if len(thresholds) != 2:
        raise CompareError(f"thresholds must be two p values, got {thresholds!r}")
    t0, t1 = (float(t) for t in thresholds)
    if not (0.0 < t0 <= t1 <= 1.0):
        raise CompareError(f"thresholds must satisfy 0 < p1 <= p2 <= 1, got {t0:g}, {t1:g}")
    if correction not in _CORRECTIONS:
        raise CompareError(f"unknown correction {correction!r}; use None or 'holm'")


def _empty(group_by: tuple[str, ...], columns: tuple[str, ...], table: pd.DataFrame
           ) -> pd.DataFrame:
    df = pd.DataFrame({c: pd.Series(dtype=table[c].dtype) for c in group_by})
    for c in columns:
        df[c] = pd.Series(dtype=object if c in ("measure", "policy", "reference", "marker", "test")
                          else "int64" if c in ("n_policy", "n_reference", "n", "successes")
                          else "float64")
    return df


def _frame(rows: list[dict[str, Any]], group_by: tuple[str, ...], columns: tuple[str, ...],
           table: pd.DataFrame) -> pd.DataFrame:
    if not rows:
        return _empty(group_by, columns, table)
    df = pd.DataFrame(rows, columns=[*group_by, *columns])
    for c in group_by:
        # Keep object when the group values no longer fit the column's dtype.
        with contextlib.suppress(TypeError, ValueError):
            df[c] = df[c].astype(table[c].dtype)
    return df


def _group_label(group_by: tuple[str, ...], key: tuple[Any, ...]) -> str:
    if not group_by:
        return "the whole table"
    return ", ".join(f"{c}={_plain(v)}" for c, v in zip(group_by, key, strict=True))


def _prepared(table: pd.DataFrame, measures: tuple[str, ...], group_by: tuple[str, ...],
              warnings: list[str]) -> tuple[pd.DataFrame, bool]:
    """The rows with a policy: group_by columns, policy, `__m_<measure>` and `__success`."""
    policy = table["policy"]
    has_policy = policy.notna() & (policy.astype(str).str.strip() != "")
    if not has_policy.all():
        warnings.append(f"{int((~has_policy).sum())} row(s) without a policy ignored")
    data = table.loc[has_policy, list(group_by)].copy()
    data["policy"] = policy[has_policy].astype(str).to_numpy()
    for m in measures:
        data[f"__m_{m}"] = _numeric(table, m)[has_policy].to_numpy()
    has_success = "success" in table.columns
    if has_success:
        try:
            data["__success"] = as_bool(table.loc[has_policy, "success"])
        except TableError as e:
            raise CompareError(str(e)) from None
    else:
        warnings.append("the table has no success column: no success rates, and "
                        "completion_time uses every non-empty value")
    return data, has_success


def _success_rows(by_policy: dict[str, pd.DataFrame], gvals: dict[str, Any]
                  ) -> list[dict[str, Any]]:
    """Each policy's success rate in one group, with its Wilson interval."""
    rows = []
    for p in _policy_order(by_policy):
        s = by_policy[p]["__success"].dropna().astype(bool)
        n, k = int(s.size), int(s.sum())
        if n:
            ci = binomtest(k, n).proportion_ci(confidence_level=CI_LEVEL, method=CI_METHOD)
            low, high, rate = float(ci.low), float(ci.high), k / n
        else:
            low = high = rate = math.nan
        rows.append({**gvals, "policy": p, "n": n, "successes": k, "rate": rate,
                     "ci_low": low, "ci_high": high})
    return rows


def _group_tests(by_policy: dict[str, pd.DataFrame], gvals: dict[str, Any], label: str,
                 measures: tuple[str, ...], reference: str, others: tuple[str, ...],
                 has_success: bool, warnings: list[str]) -> list[dict[str, Any]]:
    """Every measure x non-reference policy of one group against the reference."""
    if reference not in by_policy:
        warnings.append(f"{label}: no {reference!r} approaches; its tests are left out")
        return []
    missing = [p for p in others if p not in by_policy]
    if missing:
        warnings.append(f"{label}: no approaches of {', '.join(missing)}; marker none")
    rows = []
    for m in measures:
        y = _sample(by_policy[reference], m, has_success)
        for p in others:
            x = _sample(by_policy[p], m, has_success) if p in by_policy else np.empty(0)
            rows.append({**gvals, "measure": m, "policy": p, "reference": reference,
                         **_test(x, y)})
    return rows


def compare(table: pd.DataFrame,
            measures: tuple[str, ...] = DEFAULT_MEASURES,
            group_by: tuple[str, ...] = DEFAULT_GROUP_BY,
            reference: str = REFERENCE_POLICY,
            thresholds: tuple[float, float] = (0.001, 0.01),
            correction: str | None = None, rates: bool = True) -> CompareResult:
    """Each policy against the reference, per group and measure; success rates per policy.

    Args:
        table: per-approach rows (docs/metrics.md); needs `policy`, the measures
            and the group_by columns, and `success` for completion time and rates.
        measures: numeric columns to compare; completion_time over successes only.
        group_by: any columns of the table; () compares over the whole table.
        reference: the policy every other policy is tested against.
        thresholds: (p1, p2) of the markers: dot below p1, circle below p2.
        correction: None, or "holm" across every test of the result.
        rates: compute the success rates with their Wilson intervals (False leaves the
            result's `success` empty: for callers that read the tests only).

    Returns:
        A CompareResult. A group without the reference policy has no tests and a
        warning; a policy absent from a group, or a sample with no value, gives a
        row with marker "none" and NaN statistics.

    Raises:
        CompareError: unknown or unusable columns, bad thresholds or correction.
    """
    measures, group_by = tuple(measures), tuple(group_by)
    thresholds = (float(thresholds[0]), float(thresholds[1])) if len(thresholds) == 2 \
        else thresholds
    _check_args(table, measures, group_by, reference, thresholds, correction)
    warnings: list[str] = []
    data, has_success = _prepared(table, measures, group_by, warnings)
    all_policies = _policy_order(data["policy"].unique())
    others = tuple(p for p in all_policies if p != reference)
    if len(data) and reference not in all_policies:
        warnings.append(f"reference policy {reference!r} is not in the table "
                        f"(policies: {', '.join(all_policies)}); no tests")

    test_rows: list[dict[str, Any]] = []
    success_rows: list[dict[str, Any]] = []
    groups = data.groupby(list(group_by), dropna=False, sort=True) if group_by \
        else [((), data)]
    for raw_key, g in groups:
        key = raw_key if isinstance(raw_key, tuple) else (raw_key,)
        gvals = dict(zip(group_by, key, strict=True))
        by_policy = {str(p): sub for p, sub in g.groupby("policy", sort=False)}
        if has_success and rates:
            success_rows += _success_rows(by_policy, gvals)
        if reference in all_policies:
            test_rows += _group_tests(by_policy, gvals, _group_label(group_by, key), measures,
                                      reference, others, has_success, warnings)

    tests = _frame(test_rows, group_by, TEST_COLUMNS, table)
    p = tests["p"].to_numpy(dtype=float)
    tests["p_adjusted"] = holm(p) if correction == "holm" else p
    tests["marker"] = [marker(float(v), thresholds) for v in tests["p_adjusted"]]
    success = _frame(success_rows, group_by, SUCCESS_COLUMNS, table)
    return CompareResult(tests=tests, success=success, measures=measures, group_by=group_by,
                         reference=reference, thresholds=thresholds, correction=correction,
                         policies=others, n_rows=len(data), warnings=warnings)


def _sample(rows: pd.DataFrame, measure: str, has_success: bool) -> NDArray[np.float64]:
    values = rows[f"__m_{measure}"]
    if measure in SUCCESS_ONLY_MEASURES and has_success:
        values = values[rows["__success"].fillna(False).astype(bool).to_numpy()]
    v = values.to_numpy(dtype=float)
    result: NDArray[np.float64] = v[np.isfinite(v)]
    return result


def _test(x: NDArray[np.float64], y: NDArray[np.float64]) -> dict[str, Any]:
    """Two-sided Mann-Whitney U of x (the policy) against y (the reference)."""
    row: dict[str, Any] = {"n_policy": int(x.size), "n_reference": int(y.size),
                           "median_policy": float(np.median(x)) if x.size else math.nan,
                           "median_reference": float(np.median(y)) if y.size else math.nan,
                           "U": math.nan, "p": math.nan, "p_adjusted": math.nan,
                           "effect_size": math.nan, "marker": "none",
                           "test": "mannwhitneyu", "statistic": math.nan}
    if x.size and y.size:
        res = mann_whitney(x, y)
        row.update(U=res.U, p=res.p, effect_size=rank_biserial(res.U, x.size, y.size),
                   statistic=res.U)
    return row
