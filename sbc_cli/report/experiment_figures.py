"""The paper's experiment figures, Figs. 11-14, from experiment data (docs/model.md §6-§7).

One panel per experiment condition (LL, LH, HL, HH, in the config's
order), one box per policy in the paper's colours, and the significance
marker of each policy against the bell-shaped one from `compare`'s tests
grouped by `condition` at the experiment thresholds (solid dot, circle,
black cross). Fig. 11 puts each policy's success rate under its box and the
median completion time inside it, as the paper does; Figs. 12 and 13 are
helpfulness and friendliness; Fig. 14 has a row for the questionnaire's
positive portion and one for its negative (reverse-scored) portion, higher
is better in both. Object-oriented matplotlib, no pyplot. This module
draws; it must not read files, run statistics or write captions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from sbc_cli.config import Config
from sbc_cli.model.policies import REFERENCE_POLICY
from sbc_cli.report.figures import (
    draw_marker,
    policy_box,
    policy_color,
    policy_label,
    policy_order,
    significance_handles,
)

__all__ = ["fig11_experiment_completion", "fig12_experiment_helpfulness",
           "fig13_experiment_friendliness", "fig14_questionnaire"]

_NO_DATA = "#9a9a9a"


def _markers(tests: pd.DataFrame | None, measure: str) -> dict[tuple[str, str], str]:
    if tests is None or tests.empty or not {"condition", "measure", "policy",
                                            "marker"} <= set(tests.columns):
        return {}
    t = tests[tests["measure"] == measure]
    return {(str(c), str(p)): str(m) for c, p, m in
            t[["condition", "policy", "marker"]].itertuples(index=False, name=None)}


def _success(s: pd.Series) -> pd.Series:
    return s.map(lambda v: str(v).strip().lower() in ("true", "1", "1.0")).astype(bool)


def _legend(fig: Figure, policies: Sequence[str], config: Config, width: float) -> int:
    """The policies' and markers' legend above the panels; returns its number of rows."""
    handles: list[Any] = [Patch(facecolor=policy_color(p, policies), alpha=0.55,
                                edgecolor=policy_color(p, policies), label=policy_label(p))
                          for p in policies]
    handles += significance_handles(config.stats.exp_thresholds)
    ncols = _legend_columns(len(handles), width)
    fig.legend(handles=handles, loc="upper center", ncols=ncols, fontsize=9.5, frameon=False,
               bbox_to_anchor=(0.5, 1.0))
    return math.ceil(len(handles) / ncols)


def _legend_columns(n: int, width: float) -> int:
    """Legend columns that fit `width` inches (the longest entry is about 2 in wide)."""
    return max(1, min(n, int(width / 2.1)))


def _ylim(values: list[np.ndarray], default: tuple[float, float]) -> tuple[float, float]:
    shown = [v for v in values if len(v)]
    if not shown:
        return default
    allv = np.concatenate(shown)
    lo, hi = float(allv.min()), float(allv.max())
    span = max(hi - lo, 0.1 * max(abs(lo), abs(hi)), 0.05)
    return lo - 0.1 * span, hi + 0.25 * span


def _panels(data: pd.DataFrame, measure: str, conditions: Sequence[str], config: Config,
            tests: pd.DataFrame | None, ylabel: str, completion: bool,
            rows: Sequence[tuple[str, str]] | None = None) -> Figure:
    """Boxes of `measure` per policy, one panel per condition (and per row of `rows`)."""
    policies = policy_order(data["policy"].astype(str).unique()) if len(data) else []
    rows = list(rows) if rows is not None else [(measure, ylabel)]
    conds = list(conditions) or ["(none)"]
    width = max(1.6 + 2.4 * len(conds), 5.2)  # one panel still holds the legend's columns
    n_handles = len(policies) + 3
    legend_rows = math.ceil(n_handles / _legend_columns(n_handles, width))
    narrow = completion and width < 8.0  # the footnote then takes two lines
    height = 0.75 + 0.3 * legend_rows + 2.9 * len(rows) + 0.2 * narrow
    fig = Figure(figsize=(width, height))
    axs = np.atleast_2d(fig.subplots(len(rows), len(conds), squeeze=False))
    for r, (col, label) in enumerate(rows):
        markers = _markers(tests, col)
        values: dict[tuple[str, str], np.ndarray] = {}
        rates: dict[tuple[str, str], float] = {}
        for (c, p), g in data.groupby(["condition", "policy"], sort=False):
            v = pd.to_numeric(g[col], errors="coerce")
            if completion:
                ok = _success(g["success"])
                rates[(str(c), str(p))] = float(ok.mean()) if len(ok) else math.nan
                v = v[ok.to_numpy()]
            values[(str(c), str(p))] = v.dropna().to_numpy(dtype=float)
        lim = _ylim(list(values.values()), (0.0, 1.0))
        for j, c in enumerate(conds):
            ax = axs[r, j]
            _panel(ax, c, policies, values, rates, markers, completion, lim)
            if r == 0:
                ax.set_title(c, fontsize=11)
            if j == 0:
                ax.set_ylabel(label, fontsize=10)
            else:
                ax.tick_params(labelleft=False)
    shown = _legend(fig, policies, config, width)
    fig.subplots_adjust(left=1.0 / width, right=1 - 0.15 / width,
                        bottom=(0.5 + 0.2 * narrow) / height,
                        top=1 - (0.3 + 0.3 * shown) / height, wspace=0.08, hspace=0.3)
    if completion:
        fig.text(0.5, 0.08 / height, "percentages under the boxes: success rate;"
                 + ("\n" if narrow else " ") + "numbers in the boxes: median completion time (s)",
                 ha="center", fontsize=9, color="#444444")
    return fig


def _panel(ax: Axes, condition: str, policies: Sequence[str],
           values: dict[tuple[str, str], np.ndarray], rates: dict[tuple[str, str], float],
           markers: dict[tuple[str, str], str], completion: bool,
           lim: tuple[float, float]) -> None:
    n = max(1, len(policies))
    ax.set_xlim(-0.6, n - 0.4)
    ax.set_ylim(*lim)
    ax.set_xticks(range(n))
    ax.grid(axis="y", alpha=0.3)
    ax.tick_params(labelsize=9, length=2)
    if not any((condition, p) in values for p in policies):
        ax.set_xticklabels([""] * n)
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center",
                color=_NO_DATA, fontsize=10)
        ax.set_facecolor("#f6f6f6")
        return
    ticks = []
    for k, p in enumerate(policies):
        key = (condition, p)
        color = policy_color(p, policies)
        v = values.get(key, np.empty(0))
        if len(v):
            policy_box(ax, k, v, color)
            if completion:
                med = float(np.median(v))
                ax.text(k, med, f"{med:.1f}", ha="center", va="bottom", fontsize=8,
                        color="black", zorder=6,
                        bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none",
                              "alpha": 0.7})
            if p != REFERENCE_POLICY and key in markers:
                draw_marker(ax, k, markers[key], color)
        if key not in values:
            ticks.append("n/a")
        elif completion:
            rate = rates.get(key, math.nan)
            ticks.append("" if not math.isfinite(rate) else f"{100 * rate:.0f}%")
        else:
            ticks.append("")
    ax.set_xticklabels(ticks, fontsize=9.5)


def fig11_experiment_completion(rows: pd.DataFrame, config: Config, conditions: Sequence[str],
                                tests: pd.DataFrame | None = None) -> Figure:
    """Completion time of successes, success rate and median per condition (paper Fig. 11)."""
    return _panels(rows, "completion_time", conditions, config, tests,
                   "completion time (s)", completion=True)


def fig12_experiment_helpfulness(rows: pd.DataFrame, config: Config, conditions: Sequence[str],
                                 tests: pd.DataFrame | None = None) -> Figure:
    """Helpfulness per condition and policy in the experiments (paper Fig. 12)."""
    return _panels(rows, "helpfulness", conditions, config, tests, "helpfulness",
                   completion=False)


def fig13_experiment_friendliness(rows: pd.DataFrame, config: Config,
                                  conditions: Sequence[str],
                                  tests: pd.DataFrame | None = None) -> Figure:
    """Friendliness per condition and policy in the experiments (paper Fig. 13)."""
    return _panels(rows, "friendliness", conditions, config, tests, "friendliness",
                   completion=False)


def fig14_questionnaire(scores: pd.DataFrame, config: Config, conditions: Sequence[str],
                        tests: pd.DataFrame | None = None) -> Figure:
    """Questionnaire portion scores per condition and policy (paper Fig. 14).

    Top row: the summed agreement with the positive statements; bottom row:
    the summed reverse-scored agreement with the negative statements; higher
    is better in both.
    """
    ex = config.experiment
    n_pos = len(ex.positive_statements)
    n_neg = ex.statements - n_pos
    return _panels(scores, "positive_score", conditions, config, tests, "", completion=False,
                   rows=[("positive_score", f"positive portion\n({n_pos} statements)"),
                         ("negative_score", f"negative portion, reversed\n({n_neg} "
                                            "statements)")])
