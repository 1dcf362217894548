"""Comparisons that respect participants: approaches are nested in the people who made them.

In an experiment every participant makes several approaches under each
policy, so approaches are not independent: a Mann-Whitney test over
approaches counts one participant's habits many times. `nested_compare`
compares each policy with the reference per group (condition) and measure
with the participant as the unit:

- **paired** when every participant of the group has values under both
  policies: each participant's mean (completion time: median of the
  successes) under each policy, and the two-sided Wilcoxon signed-rank test
  of the per-participant differences (`sbc_cli.stats.paired.wilcoxon_paired`);
  n is the number of participants;
- **mixed model** otherwise (some participant lacks one policy, e.g. no
  success): a linear mixed model of the approaches' values with the policy
  as a fixed effect and a random intercept per participant (statsmodels
  `MixedLM`, REML), the two-sided Wald test of the policy's coefficient;
  n is the number of approaches;
- **Mann-Whitney** over approaches when the group has fewer than two
  participants (or none labelled): then there is no population of people to
  generalise to, and the test says so in its `test` column.

The result is a `CompareResult` with the columns of `sbc_cli.stats.compare`
(`test` names the test of each row; `statistic` is W, z or U; `U` and the
rank-biserial `effect_size` belong to the Mann-Whitney rows, the paired
rows carry the matched-pairs rank-biserial r, the mixed-model rows none).
This module owns those tests; it reads tables only and must not print.
"""

from __future__ import annotations

import math
import warnings as pywarnings
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from sbc_cli.model.names import REFERENCE_POLICY
from sbc_cli.stats.compare import (
    SUCCESS_COLUMNS,
    SUCCESS_ONLY_MEASURES,
    TEST_COLUMNS,
    CompareResult,
    _check_args,
    _frame,
    _group_label,
    _policy_order,
    _prepared,
    _success_rows,
    _test,
    holm,
    marker,
)
from sbc_cli.stats.defaults import DEFAULT_MEASURES
from sbc_cli.stats.paired import wilcoxon_paired

__all__ = ["NESTED_TESTS", "UNIT", "nested_compare"]

UNIT = "participant"
"""The column whose values are the independent units of an experiment."""

NESTED_TESTS = {
    "wilcoxon": "Wilcoxon signed-rank of per-participant means (every participant saw both "
                "policies)",
    "mixedlm": "linear mixed model, random intercept per participant (statsmodels MixedLM, "
               "Wald z)",
    "mannwhitneyu": "Mann-Whitney U over approaches (fewer than two participants)",
}
"""What each value of the `test` column means."""


def _values(rows: pd.DataFrame, measure: str, has_success: bool) -> pd.DataFrame:
    """(unit, value) of the rows with a finite value (completion time: successes only)."""
    v = rows[f"__m_{measure}"].to_numpy(dtype=float)
    keep = np.isfinite(v)
    if measure in SUCCESS_ONLY_MEASURES and has_success:
        keep &= rows["__success"].fillna(False).astype(bool).to_numpy()
    return pd.DataFrame({"unit": rows["__unit"].to_numpy()[keep], "value": v[keep]})


def _per_unit(d: pd.DataFrame, measure: str) -> pd.Series:
    g = d.groupby("unit", sort=True)["value"]
    return g.median() if measure in SUCCESS_ONLY_MEASURES else g.mean()


def _matched_r(d: NDArray[np.float64]) -> float:
    """Matched-pairs rank-biserial r of the differences policy - reference, > 0 when the
    policy's values tend to be smaller (the sign of `compare`'s r)."""
    from scipy.stats import rankdata

    nz = d[d != 0]
    if not nz.size:
        return 0.0
    ranks = rankdata(np.abs(nz))
    plus, minus = float(ranks[nz > 0].sum()), float(ranks[nz < 0].sum())
    return (minus - plus) / (plus + minus)


def _empty_row(n_p: int, n_r: int, test: str) -> dict[str, Any]:
    return {"n_policy": n_p, "n_reference": n_r, "median_policy": math.nan,
            "median_reference": math.nan, "U": math.nan, "p": math.nan,
            "p_adjusted": math.nan, "effect_size": math.nan, "marker": "none", "test": test,
            "statistic": math.nan}


def _paired(x: pd.Series, y: pd.Series) -> dict[str, Any]:
    a, b = x.to_numpy(float), y.loc[x.index].to_numpy(float)
    stat, p = wilcoxon_paired(a, b)
    return {**_empty_row(len(a), len(b), "wilcoxon"), "median_policy": float(np.median(a)),
            "median_reference": float(np.median(b)), "p": p, "statistic": stat,
            "effect_size": _matched_r(a - b)}


def _mixed(x: pd.DataFrame, y: pd.DataFrame, warnings: list[str], label: str
           ) -> dict[str, Any]:
    """The policy's fixed effect in a random-intercept model of the approaches' values."""
    from statsmodels.regression.mixed_linear_model import MixedLM

    row = {**_empty_row(len(x), len(y), "mixedlm"),
           "median_policy": float(np.median(x["value"])),
           "median_reference": float(np.median(y["value"]))}
    values = np.concatenate([x["value"].to_numpy(), y["value"].to_numpy()])
    if np.ptp(values) == 0:  # both samples one value: no evidence of any difference
        return {**row, "p": 1.0, "statistic": 0.0}
    exog = np.column_stack([np.ones(values.size),
                            np.r_[np.ones(len(x)), np.zeros(len(y))]])
    groups = np.concatenate([x["unit"].to_numpy(), y["unit"].to_numpy()])
    try:
        with pywarnings.catch_warnings():
            pywarnings.simplefilter("ignore")
            fit = MixedLM(values, exog, groups).fit(reml=True)
        z, p = float(fit.tvalues[1]), float(fit.pvalues[1])
    except Exception as e:  # singular fits and the like: no test rather than a wrong one
        warnings.append(f"{label}: the mixed model could not be fitted ({type(e).__name__}); "
                        "marker none")
        return row
    if not (math.isfinite(z) and math.isfinite(p)):
        warnings.append(f"{label}: the mixed model gave no finite test; marker none")
        return row
    return {**row, "p": p, "statistic": z}


def _one_test(pol: pd.DataFrame, ref: pd.DataFrame, measure: str, has_success: bool,
              warnings: list[str], label: str) -> dict[str, Any]:
    """The nested test of one policy against the reference in one group and measure."""
    x, y = _values(pol, measure, has_success), _values(ref, measure, has_success)
    units = set(x["unit"]) | set(y["unit"])
    units.discard("")
    if len(units) < 2:
        return {**_test(x["value"].to_numpy(float), y["value"].to_numpy(float)),
                "test": "mannwhitneyu"}
    if not len(x) or not len(y):
        return _empty_row(len(x), len(y), "none")
    px, py = _per_unit(x, measure), _per_unit(y, measure)
    if set(px.index) == set(py.index) == units:
        return _paired(px, py)
    return _mixed(x, y, warnings, label)


def nested_compare(table: pd.DataFrame, measures: tuple[str, ...] = DEFAULT_MEASURES,
                   group_by: tuple[str, ...] = ("condition",),
                   reference: str = REFERENCE_POLICY,
                   thresholds: tuple[float, float] = (0.01, 0.05),
                   correction: str | None = None, unit: str = UNIT) -> CompareResult:
    """Each policy against the reference per group and measure, participants as the unit
    (module docstring); success rates per policy as `compare` gives them."""
    measures, group_by = tuple(measures), tuple(group_by)
    _check_args(table, measures, group_by, reference, thresholds, correction)
    warnings: list[str] = []
    data, has_success = _prepared(table, measures, group_by, warnings)
    has_policy = table["policy"].notna() & (table["policy"].astype(str).str.strip() != "")
    labels = table[unit] if unit in table.columns else pd.Series("", index=table.index)
    data["__unit"] = labels[has_policy].fillna("").astype(str).str.strip().to_numpy()
    policies = _policy_order(data["policy"].unique())
    others = tuple(p for p in policies if p != reference)
    tests: list[dict[str, Any]] = []
    success: list[dict[str, Any]] = []
    groups = data.groupby(list(group_by), dropna=False, sort=True) if group_by \
        else [((), data)]
    for raw_key, g in groups:
        key = raw_key if isinstance(raw_key, tuple) else (raw_key,)
        gvals = dict(zip(group_by, key, strict=True))
        label = _group_label(group_by, key)
        by_policy = {str(p): sub for p, sub in g.groupby("policy", sort=False)}
        if has_success:
            success += _success_rows(by_policy, gvals)
        if reference not in by_policy:
            warnings.append(f"{label}: no {reference!r} approaches; its tests are left out")
            continue
        for m in measures:
            for p in others:
                row = _one_test(by_policy[p], by_policy[reference], m, has_success,
                                warnings, f"{label}, {m}, {p}") if p in by_policy \
                    else _empty_row(0, 0, "none")
                tests.append({**gvals, "measure": m, "policy": p, "reference": reference,
                              **row})
    out = _frame(tests, group_by, TEST_COLUMNS, table)
    p_values = out["p"].to_numpy(dtype=float)
    out["p_adjusted"] = holm(p_values) if correction == "holm" else p_values
    out["marker"] = [marker(float(v), thresholds) for v in out["p_adjusted"]]
    return CompareResult(tests=out, success=_frame(success, group_by, SUCCESS_COLUMNS, table),
                         measures=measures, group_by=group_by, reference=reference,
                         thresholds=thresholds, correction=correction, policies=others,
                         n_rows=len(data), warnings=warnings)
