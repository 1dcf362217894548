"""The experiment findings' view of experiment sessions: per-condition cells and tests.

`ExpView` summarises the `ExperimentData` of `sbc_cli.stats.experiment` once
per (experiment condition, policy): success rate, median completion time of
the successes, median helpfulness and friendliness, and the samples behind
them (with the standstill time and the two questionnaire portions); it looks
up the analysis's tests (each policy against the bell-shaped one per
condition, at the experiment thresholds), says whether a test can reach a
threshold with the sample sizes present, and pairs the conditions that
differ in one uncertainty only. It carries the simulated rows and the
levels run the comparison with simulations reads. This module summarises;
it must not judge a finding, read files or print.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from sbc_cli.check.levels import LevelsRun
from sbc_cli.check.rules import TESTED, Outcome, View
from sbc_cli.check.tolerances import PAPER_POLICIES
from sbc_cli.config import Config
from sbc_cli.files.tables import as_bool
from sbc_cli.stats.experiment import SCORE_MEASURES, ExperimentData
from sbc_cli.stats.ranks import min_mann_whitney_p

__all__ = ["CELL_MEASURES", "ExpCell", "ExpView"]

CELL_MEASURES = ("rate", "time", "help", "friend")
"""The measures an `ExpCell` holds; any other is the median of the samples."""


@dataclass(frozen=True)
class ExpCell:
    """One (condition, policy)'s summary."""

    n: int
    rate: float
    time: float
    n_time: int
    help: float
    friend: float


def _med(v: pd.Series) -> float:
    return float(v.median()) if len(v) else math.nan


class ExpView(View):
    """Per-condition, per-policy summaries and test lookups shared by the experiment
    findings."""

    def __init__(self, ed: ExperimentData, config: Config, sim: pd.DataFrame | None,
                 levels: LevelsRun | None = None):
        self.ed = ed
        self.config = config
        self.t_strong, self.t_sig = (float(t) for t in config.stats.exp_thresholds)
        self.sim = sim
        self.levels = levels
        self.cells: dict[tuple[str, str], ExpCell] = {}
        self.samples: dict[tuple[str, str, str], np.ndarray] = {}
        for (c, p), g in (ed.rows.groupby(["condition", "policy"], sort=False)
                          if len(ed.rows) else []):
            self._summarise(str(c), str(p), g)
        for (c, p), g in (ed.scores.groupby(["condition", "policy"], sort=False)
                          if len(ed.scores) else []):
            for m in SCORE_MEASURES:
                self.samples[(str(c), str(p), m)] = \
                    pd.to_numeric(g[m], errors="coerce").dropna().to_numpy(dtype=float)
        self.tests: dict[tuple[str, str, str], float] = {}
        # the paper's own test, Mann-Whitney over approaches (sbc compare's default differs);
        # an ExperimentData made without it (by hand) gives its comparisons as they are
        for cmp in (ed.paper_compare or ed.compare, ed.paper_score_compare or ed.score_compare):
            if cmp is not None and len(cmp.tests):
                for r in cmp.tests.to_dict(orient="records"):
                    v = r.get("p_adjusted")
                    self.tests[(str(r["condition"]), str(r["measure"]), str(r["policy"]))] = \
                        float(v) if v is not None and not pd.isna(v) else math.nan
        self.conditions = [c for c in ed.conditions
                           if all((c, p) in self.cells for p in PAPER_POLICIES)]
        self.score_conditions = [c for c in ed.conditions if all(
            len(self.samples.get((c, p, SCORE_MEASURES[0]), [])) for p in PAPER_POLICIES)]

    def _summarise(self, c: str, p: str, g: pd.DataFrame) -> None:
        # the analysis's compare has already refused a success value that is not a boolean
        ok = as_bool(g["success"]).fillna(False).astype(bool).to_numpy()
        t = pd.to_numeric(g["completion_time"], errors="coerce")[ok].dropna()
        h = pd.to_numeric(g["helpfulness"], errors="coerce").dropna()
        f = pd.to_numeric(g["friendliness"], errors="coerce").dropna()
        self.cells[(c, p)] = ExpCell(len(g), float(ok.mean()), _med(t), len(t), _med(h), _med(f))
        still = pd.to_numeric(g["standstill_s"], errors="coerce").dropna() \
            if "standstill_s" in g.columns else pd.Series(dtype=float)
        for m, v in (("completion_time", t), ("helpfulness", h), ("friendliness", f),
                     ("standstill_s", still)):
            self.samples[(c, p, m)] = v.to_numpy(dtype=float)

    # -- the View ---------------------------------------------------------------------------

    def na(self, what: str) -> Outcome:
        return Outcome("n/a", f"no data: {what}", f"the experiment data lacks {what}")

    def lacks(self, needs: str) -> Outcome | None:
        if self.ed.empty:
            return Outcome("n/a", "no experiment data",
                           "experiment sessions (a condition label) or questionnaires are "
                           "needed")
        return None

    def rule_text(self, rule: str | Callable[[Config], str]) -> str:
        return rule(self.config) if callable(rule) else rule

    def label(self, cond: Any) -> str:
        return str(cond)

    def value(self, cond: Any, policy: str, measure: str) -> float:
        """A cell's measure, or the median of another sample (standstill, scores)."""
        if measure in CELL_MEASURES:
            return float(getattr(self.cells[(cond, policy)], measure))
        return float(np.median(self.samples[(cond, policy, measure)]))

    def pair_p(self, cond: Any, measure: str, x: str, y: str) -> float:
        """The analysis's p where one of the two is the bell-shaped policy, else NaN (the
        experiment findings make no extra test)."""
        m = TESTED.get(measure, measure)
        if y == "bell":
            return self.p(cond, m, x)
        return self.p(cond, m, y) if x == "bell" else math.nan

    # -- lookups ---------------------------------------------------------------------------

    def cell(self, c: str, p: str) -> ExpCell:
        return self.cells[(c, p)]

    def p(self, c: str, measure: str, policy: str) -> float:
        return self.tests.get((c, measure, policy), math.nan)

    def testable(self, c: str, measure: str, policy: str, threshold: float) -> bool:
        a = self.samples.get((c, policy, measure), np.empty(0))
        b = self.samples.get((c, "bell", measure), np.empty(0))
        return min_mann_whitney_p(len(a), len(b)) < threshold

    def pooled(self, policy: str, measure: str) -> np.ndarray:
        parts = [v for (c, p, m), v in self.samples.items() if p == policy and m == measure]
        return np.concatenate(parts) if parts else np.empty(0)

    def steps(self, axis: str, among: Sequence[str] | None = None) -> list[tuple[str, str]]:
        """(low, high) condition pairs that differ only in `axis` ("intent" or "autonomy"),
        among the given conditions (default those with all three policies' approaches)."""
        ex = self.config.experiment
        level = {c: (t, o) for c, t, o in zip(ex.conditions, ex.condition_intent_s,
                                              ex.condition_autonomy_m, strict=True)}
        conds = [c for c in (self.conditions if among is None else among) if c in level]
        out = []
        for lo in conds:
            for hi in conds:
                (t0, o0), (t1, o1) = level[lo], level[hi]
                if axis == "intent" and o0 == o1 and t0 < t1 or \
                        axis == "autonomy" and t0 == t1 and o0 < o1:
                    out.append((lo, hi))
        return out

    def scored(self, policy: str) -> list[str]:
        """Conditions with questionnaire scores of the policy, in condition order."""
        return [c for c in self.ed.conditions
                if len(self.samples.get((c, policy, SCORE_MEASURES[0]), []))]

    def highest(self) -> str | None:
        """The condition with both the longer wrong-target period and the larger offset."""
        ex = self.config.experiment
        if not ex.conditions:
            return None
        top = (max(ex.condition_intent_s), max(ex.condition_autonomy_m))
        for c, t, o in zip(ex.conditions, ex.condition_intent_s, ex.condition_autonomy_m,
                           strict=True):
            if (t, o) == top:
                return c
        return None
