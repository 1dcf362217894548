"""The simulation findings' view of a sweep: per-condition cells, tests, the run's world.

`SimData` summarises the per-approach table (docs/metrics.md) once per
(intent level, autonomy level, policy): success rate, median completion time
of the successes, median and spread of helpfulness and friendliness, where
the failures ended; it looks up the compare result's tests (each policy
against the bell-shaped one per condition), runs the extra two-sided
Mann-Whitney U a finding needs between two other policies (through
`sbc_cli.stats.ranks`), and carries the config, the illustration and the
`World` of `sbc_cli.check.construction`, whose answers it passes to the
predicates (`fixed`, `identical`) with the run's own intent-L5
preconditions (`l5_cannot_fail`: whether a stall at the wrong bolt was
possible before re-inference). `levels` selects conditions for the generic
predicates. This module summarises; it must not judge a finding, read files
or print.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from sbc_cli.check.construction import Derivation, Fixed, World, within, world_for
from sbc_cli.check.rules import TESTED, Outcome, View, cond_label, template_rule
from sbc_cli.check.tolerances import PAPER_MIN_SUCCESS, PAPER_POLICIES
from sbc_cli.config import Config
from sbc_cli.files.tables import as_bool
from sbc_cli.sim.illustration import Illustration
from sbc_cli.stats.compare import CompareResult
from sbc_cli.stats.ranks import mann_whitney

__all__ = ["MEASURES", "SimCell", "SimData", "levels"]

MEASURES = ("completion_time", "helpfulness", "friendliness")
"""The measures compared per condition."""


@dataclass(frozen=True)
class SimCell:
    """One (condition, policy)'s summary."""

    n: int
    successes: int
    rate: float
    n_time: int
    time: float  # median completion time of the successes
    help: float
    help_iqr: float
    friend: float
    outcomes: dict[str, int]
    at_nominal: int = 0  # failures that ended stuck within stuck_nominal_radius of the target
    nominal_known: int = 0  # failures whose end_to_nominal_m is known


def _finite(v: np.ndarray) -> np.ndarray:
    result: np.ndarray = v[~np.isnan(v)]
    return result


def _frame(metrics: pd.DataFrame) -> pd.DataFrame:
    """The rows with levels and a policy, in the columns the findings read (typed)."""
    cols = set(metrics.columns)
    if not {"intent_level", "autonomy_level", "policy"} <= cols:
        return pd.DataFrame()
    il = pd.to_numeric(metrics["intent_level"], errors="coerce")
    al = pd.to_numeric(metrics["autonomy_level"], errors="coerce")
    pol = metrics["policy"].astype(str)
    keep = il.notna() & al.notna() & (pol.str.strip() != "")
    t = pd.DataFrame({"i": il[keep].astype(int), "a": al[keep].astype(int),
                      "policy": pol[keep]})
    t["success"] = as_bool(metrics.loc[keep, "success"]).fillna(False).astype(bool) \
        if "success" in cols else False
    for m in MEASURES:
        t[m] = pd.to_numeric(metrics.loc[keep, m], errors="coerce") if m in cols else math.nan
    t["outcome"] = metrics.loc[keep, "sim_outcome"].astype(str) if "sim_outcome" in cols else ""
    for c in ("intent_tau_s", "wrong_closest_m", "wrong_reached_s", "end_to_nominal_m"):
        t[c] = pd.to_numeric(metrics.loc[keep, c], errors="coerce") if c in cols else math.nan
    return t.reset_index(drop=True)


class SimData(View):
    """Per-condition, per-policy summaries and test lookups shared by all simulation findings."""

    def __init__(self, metrics: pd.DataFrame, compare: CompareResult,
                 illustration: Illustration | None, config: Config | None = None,
                 world: World | None = None):
        self.compare = compare
        self.illus = illustration
        cfg = config if config is not None else Config()
        self.config = cfg
        self.world = world if world is not None else world_for(cfg, None, metrics)
        self.stuck_window = float(cfg.trial.stuck_window)
        self.window_steps = cfg.trial.steps(cfg.trial.stuck_window)
        self.success_radius = float(cfg.trial.success_radius)
        self.nominal_radius = float(cfg.trial.stuck_nominal_radius)
        self.dt = float(cfg.dt)
        self.t_sig = float(compare.thresholds[1])
        self.t_strong = float(compare.thresholds[0])
        self.min_box = float(cfg.stats.min_success_for_box)
        self.cells: dict[tuple[int, int, str], SimCell] = {}
        self.samples: dict[tuple[int, int, str, str], np.ndarray] = {}
        self.table = _frame(metrics)
        self.empty = self.table.empty
        if not self.empty:
            self._summarise()
        self.tests = _tests(compare)
        self.intents = sorted({k[0] for k in self.cells})
        self.autonomies = sorted({k[1] for k in self.cells})

    def _summarise(self) -> None:
        """Every (condition, policy)'s cell and samples, on the table's columns as arrays
        (once per view; the resampling makes one view per resample)."""
        t = self.table
        cols = {c: t[c].to_numpy(dtype=float) for c in (*MEASURES, "end_to_nominal_m")}
        ok = t["success"].to_numpy(dtype=bool)
        codes, names = pd.factorize(t["outcome"], sort=True)
        for (i, a, p), rows in t.groupby(["i", "a", "policy"], sort=True).indices.items():
            key = (int(i), int(a), str(p))
            self.cells[key] = self._cell(rows, ok, cols, codes, names)
            good = ok[rows]
            for m, v in (("completion_time", cols["completion_time"][rows][good]),
                         ("helpfulness", cols["helpfulness"][rows]),
                         ("friendliness", cols["friendliness"][rows])):
                self.samples[(*key, m)] = v[~np.isnan(v)]

    def _cell(self, rows: np.ndarray, ok_all: np.ndarray, cols: dict[str, np.ndarray],
              codes: np.ndarray, names: Any) -> SimCell:
        """One (condition, policy)'s summary, with where its failures ended."""
        ok = ok_all[rows]
        times = _finite(cols["completion_time"][rows][ok])
        h = _finite(cols["helpfulness"][rows])
        friend = _finite(cols["friendliness"][rows])
        counts = np.bincount(codes[rows][codes[rows] >= 0], minlength=len(names))
        outcomes = {str(names[k]): int(n) for k, n in enumerate(counts) if n and str(names[k])}
        end = cols["end_to_nominal_m"][rows][~ok]
        stuck = names.get_loc("stuck") if "stuck" in names else -1
        at_nominal = (codes[rows][~ok] == stuck) & (end <= self.nominal_radius)
        return SimCell(n=len(rows), successes=int(ok.sum()),
                       rate=float(ok.mean()) if len(rows) else 0,
                       n_time=len(times), time=float(np.median(times)) if len(times) else math.nan,
                       help=float(np.median(h)) if len(h) else math.nan,
                       help_iqr=float(np.quantile(h, 0.75) - np.quantile(h, 0.25)) if len(h)
                       else math.nan,
                       friend=float(np.median(friend)) if len(friend) else math.nan,
                       outcomes=outcomes, at_nominal=int(at_nominal.sum()),
                       nominal_known=int((~np.isnan(end)).sum()))

    # -- the View ---------------------------------------------------------------------------

    def na(self, what: str) -> Outcome:
        return Outcome("n/a", f"no data: {what}", f"not simulated or not in the inputs: {what}")

    def lacks(self, needs: str) -> Outcome | None:
        if needs == "illustration" and self.illus is None:
            return Outcome("n/a", "no illustration was run",
                           "the policy illustration (run_illustration) is needed")
        if needs == "sweep" and self.empty:
            return Outcome("n/a", "no approach with intent and autonomy levels",
                           "a simulation sweep's metrics are needed")
        return None

    def rule_text(self, rule: str | Callable[[Config], str]) -> str:
        """`$sig` and `$strong` are the compare result's significance thresholds,
        `$min_box` the config's `stats.min_success_for_box` (in %), `$paper_low` the
        paper's 20 % of the positive policy's success, `$at_nominal` "within R of" the
        nominal target for the config's `trial.stuck_nominal_radius`, `$window` the stuck
        window W (s), `$window_steps` the same in control steps."""
        if callable(rule):
            return rule(self.config)
        return template_rule(
            rule, sig=f"{self.t_sig:g}", strong=f"{self.t_strong:g}",
            min_box=f"{100 * self.min_box:g}", paper_low=f"{100 * PAPER_MIN_SUCCESS:g}",
            at_nominal=within(self.nominal_radius), window=f"{self.stuck_window:g}",
            window_steps=str(self.window_steps))

    def label(self, cond: Any) -> str:
        return cond_label(*cond)

    def value(self, cond: Any, policy: str, measure: str) -> float:
        i, a = cond
        return float(getattr(self.cells[(i, a, policy)], measure))

    def fixed(self, cond: Any, policy: str, measure: str) -> Fixed:
        """The world's answer (`World.fixed`); at the top intent level and autonomy L0 also
        a rate that the run's preconditions hold at 100 % (`l5_cannot_fail`)."""
        i, a = (int(v) for v in cond)
        got = self.world.fixed(i, a, policy, measure)
        if measure == "rate" and not got.derived and i == 5 and a == 0:
            why = self.l5_cannot_fail(policy, 0)
            if why is not None:
                return Fixed.at(1.0, "the rate is 100 %: " + why)
        return got

    def identical(self, cond: Any, x: str, y: str) -> Derivation | None:
        return self.world.identical(int(cond[1]), x, y)

    def pair_p(self, cond: Any, measure: str, x: str, y: str) -> float:
        """The compare result's p where one of the two is the bell-shaped policy (its
        reference), else an extra test."""
        i, a = cond
        m = TESTED[measure]
        if y == "bell":
            return self.p(i, a, m, x)
        if x == "bell":
            return self.p(i, a, m, y)
        return self.mwu(i, a, m, x, y)

    # -- lookups ---------------------------------------------------------------------------

    def cell(self, i: int, a: int, p: str) -> SimCell | None:
        return self.cells.get((i, a, p))

    def conditions(self, policies: Iterable[str] = PAPER_POLICIES,
                   intent: Callable[[int], bool] = lambda i: True,
                   autonomy: Callable[[int], bool] = lambda a: True) -> list[tuple[int, int]]:
        """Conditions present with every given policy, filtered by level predicates."""
        pols = tuple(policies)
        return [(i, a) for i in self.intents for a in self.autonomies
                if intent(i) and autonomy(a) and all((i, a, p) in self.cells for p in pols)]

    def p(self, i: int, a: int, measure: str, policy: str) -> float:
        """p_adjusted of policy vs the reference (bell), NaN when no test."""
        row = self.tests.get((i, a, measure, policy))
        if row is None:
            return math.nan
        v = row.get("p_adjusted")
        return float(v) if v is not None and not pd.isna(v) else math.nan

    def mwu(self, i: int, a: int, measure: str, x: str, y: str) -> float:
        """Two-sided Mann-Whitney p of policy x vs policy y (tests the compare lacks)."""
        sx = self.samples.get((i, a, x, measure), np.empty(0))
        sy = self.samples.get((i, a, y, measure), np.empty(0))
        if not len(sx) or not len(sy):
            return math.nan
        if self.compare.correction is not None:
            # The compare result's p values are adjusted; an unadjusted extra test would
            # not be comparable, so it is not made.
            return math.nan
        return mann_whitney(sx, sy).p

    def wrong_bolt_arrival(self, policy: str, a: int) -> str | None:
        """Why no approach of the policy at i5_a could be held at its wrong bolt in time, or
        None.

        A stall at the wrong bolt ends the approach before re-inference only at a step of
        the wrong-target period (before round(tau * rate)) with the tip within the radius of
        it, so some approach must have come within the radius of its wrong bolt by that
        period's last step (`wrong_reached_s`, arrival within the success radius, the
        default stuck_nominal_radius); a stall anywhere needs no arrival; tables without the
        `wrong_*` columns cannot tell (None).
        """
        if not math.isfinite(self.nominal_radius):
            return None
        t = self.table
        rows = t[(t["i"] == 5) & (t["a"] == a) & (t["policy"] == policy)]
        if rows.empty or rows["wrong_closest_m"].isna().all():
            return None
        rate = self.config.trial.rate_hz
        reached = (rows["wrong_reached_s"] * rate).round()
        last = (rows["intent_tau_s"] * rate).round() - 1
        if (reached.notna() & (reached <= last)).any():
            return None
        closest, tau = float(rows["wrong_closest_m"].min()), float(rows["intent_tau_s"].max())
        when = (f"first arrival {rows['wrong_reached_s'].min():.2f} s"
                if reached.notna().any() else "never arrived")
        return (f"no {policy} approach at i5_a{a} reached its wrong bolt "
                f"({within(self.success_radius)}) within the wrong-target period (the steps "
                f"before tau = {tau:g} s), so no stall there could end it before re-inference "
                f"(closest {1000 * closest:.1f} mm, {when})")

    def l5_cannot_fail(self, policy: str, a: int) -> str | None:
        """Why the policy at i5_a cannot give an intent-L5 failure, or None when it can.

        docs/world.md: the tip must be able to stall at the wrong bolt before
        re-inference: the policy's alpha reaches 0.5 within stuck_nominal_radius of
        its target (from the policy and the run's estimates, under the stall rule),
        a stall's anchor can come within reach of a wrong bolt in time (the world's
        earliest anchor step, at autonomy L0), and some approach reached its wrong
        bolt in the wrong-target period (from the run). An observed failure shows
        that failing was possible (the earlier rule's clause).
        """
        c = self.cell(5, a, policy)
        if c is not None and c.successes < c.n:
            return None
        why = []
        if self.world.stall_rule:
            d = self.world.can_stall(policy, 5, a)
            if d is not None and not d.holds:
                why.append(d.reason)
            if a == 0 and self.world.sigma_a[0] == 0:
                reach = self.world.wrong_stall_at(5)
                if reach.holds:
                    why.append(reach.reason)
        arrival = self.wrong_bolt_arrival(policy, a)
        if arrival is not None:
            why.append(arrival)
        return " and ".join(why) or None

    def one_step(self, diff: float) -> bool:
        """A difference of completion times no larger than the measure's resolution, one
        control step (every time is a whole number of steps)."""
        return math.isfinite(diff) and abs(diff) <= self.dt * (1 + 1e-9)

    def step_note(self, diff: float) -> str:
        """" (within one control step)" for such a difference, else ""."""
        return f" (within one control step, {self.dt:g} s)" if self.one_step(diff) else ""

    def time_shown(self, i: int, a: int, p: str) -> bool:
        """The paper draws a completion-time box only at >= 20 % success (config)."""
        c = self.cell(i, a, p)
        return c is not None and c.n_time > 0 and c.rate >= self.min_box


def _tests(compare: CompareResult) -> dict[tuple[int, int, str, str], dict[str, Any]]:
    """The compare result's rows by (intent, autonomy, measure, policy)."""
    tests: dict[tuple[int, int, str, str], dict[str, Any]] = {}
    if tuple(compare.group_by) == ("intent_level", "autonomy_level") and len(compare.tests):
        for row in compare.tests.to_dict(orient="records"):
            try:
                key = (int(row["intent_level"]), int(row["autonomy_level"]),
                       str(row["measure"]), str(row["policy"]))
            except (TypeError, ValueError):
                continue
            tests[key] = row
    return tests


def levels(policies: tuple[str, ...] = PAPER_POLICIES,
           intent: Callable[[int], bool] = lambda i: True,
           autonomy: Callable[[int], bool] = lambda a: True,
           keep: Callable[[int, int], bool] = lambda i, a: True
           ) -> Callable[[SimData], list[tuple[int, int]]]:
    """A `where` of the generic predicates: the conditions with every given policy whose
    levels pass the filters."""
    def where(data: SimData) -> list[tuple[int, int]]:
        return [(i, a) for i, a in data.conditions(policies, intent, autonomy) if keep(i, a)]
    return where
