"""The paper's qualitative simulation findings as data, and their evaluation.

Each `Finding` is one statement of the paper's "Results of the Simulations"
or "Policy Illustration" sections: an id, the statement (quoted or closely
paraphrased) with its section, the rule that decides the verdict (with every
threshold stated), and an evaluation function over the per-approach metrics
table (docs/metrics.md), the `CompareResult` of `sbc_cli.stats.compare` and
the 2D `Illustration`. Evaluating one gives a `FindingResult`: the measured
evidence with its numbers, a verdict ("yes", "partly", "no"; "untestable"
when the run lacks a physical precondition the finding needs, docs/world.md;
"n/a" when the data it needs is absent) and, where the evidence does not
already say it, what did not hold, computed from the run.

The verdict rules are fixed before looking at any result (docs/findings.md):
a claim about a set of cases is "yes" when it holds in all of them, "partly"
when it holds in at least half, "no" otherwise; a claim about "most" cases is
"yes" above one half, "partly" from one quarter. "Significant" is
p < thresholds[1] of the compare result (the paper's circle level, 0.01);
"the same" is not significant at that level. A case (or a whole finding)
that holds *by construction* of the model under the run's config (the
`World` of `sbc_cli.check.construction`, docs/world.md) is labelled so and
carries no evidence: the verdict rests on the other cases, and is "yes" by
construction when none remains. This module evaluates; it must not read
files, run the simulator or print.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from string import Template
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import mannwhitneyu, spearmanr

from sbc_cli.check.construction import STALL_ALPHA, Derivation, World, within, world_for
from sbc_cli.config import Config
from sbc_cli.files.tables import as_bool
from sbc_cli.sim.illustration import Illustration, IllustrationRun
from sbc_cli.stats.compare import CompareResult

__all__ = [
    "VERDICTS",
    "NOT_REPRODUCED",
    "SECTION_SUCCESS",
    "SECTION_HELPFULNESS",
    "SECTION_FRIENDLINESS",
    "SECTION_ILLUSTRATION",
    "SECTION_DISCUSSION",
    "PAPER_MIN_SUCCESS",
    "SLIGHT",
    "HARDLY",
    "Finding",
    "FindingResult",
    "FINDINGS",
    "finding_ids",
    "evaluate_findings",
    "verdict_all",
    "verdict_most",
]

VERDICTS: tuple[str, ...] = ("yes", "partly", "no", "untestable", "n/a")
"""Every verdict a finding can get, in report order."""
NOT_REPRODUCED: frozenset[str] = frozenset({"no", "partly", "untestable"})
"""The verdicts that `sbc check --strict` counts as not reproduced."""

SECTION_SUCCESS = "Results of the Simulations/Success Rate and Completion Time"
SECTION_HELPFULNESS = "Results of the Simulations/Helpfulness"
SECTION_FRIENDLINESS = "Results of the Simulations/Friendliness"
SECTION_ILLUSTRATION = "Discussion/Policy Illustration"
SECTION_DISCUSSION = "Discussion/Simulations and Experiments"

PAPER_MIN_SUCCESS = 0.20
"""The paper discards completion times of a policy with a success rate below 20 %."""
SLIGHT = 0.10
"""A median difference in friendliness below 0.1 is "slight"/"small": the paper's own
example of a numerically small friendliness difference (Discussion) is 0.1."""
HARDLY = 0.05
"""A friendliness decline below 0.05 (half of `SLIGHT`) is "hardly observable"."""
GREAT = 0.10
"""A friendliness drop of at least 0.1 (no longer `SLIGHT`) is "great"."""
SPREAD_FACTOR = 2.0
""""Greatly increased the distribution variance": the IQR at least doubles."""
PAPER_BELL_FASTER = (22, 36)
"""The paper: bell faster than negative "in 22 out of 36 uncertainty conditions"."""
COUNT_TOLERANCE = 3
"""The bell-faster count reproduces when within 3 of the paper's 22 (of 36 conditions)."""
PAPER_TIMES = {"negative": 8.1, "bell": 8.8}
"""The illustration's completion times in the paper (s)."""
TIME_TOLERANCE = 0.10
"""Illustration times reproduce within 10 % of the paper's 8.1 s and 8.8 s."""
PAPER_START_F = 0.5
"""The paper: the negative policy's friendliness at the illustration's start "around 0.5"."""
PAPER_F_GAP = 0.1
GAP_TOLERANCE = 0.05
"""The illustration's friendliness gap bell - negative: the paper's 0.1, within 0.05."""
NEAR_ONE = 0.9
"""Helpfulness "near 1": at least 0.9."""
AROUND = 0.15
"""A measure "around" a stated value: within 0.15 of it."""
UNDERMINED = 0.10
""""Undermined" a success rate: at least 10 percentage points lost (one approach in ten, a
difference a reader of the paper's Fig. 8 percentages sees; docs/world.md)."""
MAJORITY_FAILURES = 0.5
"""Most failures: more than this share of a cell's failures."""
HALF_CONTROL = 0.5
"""alpha below this returns "a majority of the control power" to the human (1 - alpha > alpha)."""
ILLUS_MID = 0.110
ILLUS_NEAR = 0.050
"""The illustration's marked points (m from the target): "110 mm away" and "50 mm away"."""
_EPS = 1e-9
"""Rates are ratios of counts: a 10-point drop of 60 in 600 must not fail on rounding."""

PAPER_POLICIES = ("positive", "negative", "bell")
MEASURES = ("completion_time", "helpfulness", "friendliness")


# --------------------------------------------------------------------------- result types


@dataclass(frozen=True)
class FindingResult:
    """The verdict on one finding.

    Attributes:
        id: the finding's id.
        statement: the paper's statement (quoted or closely paraphrased).
        section: the paper's section, "Section/Subsection".
        rule: how the verdict is decided, with its thresholds.
        verdict: "yes", "partly", "no", "untestable" or "n/a".
        evidence: the measured numbers, in one short paragraph.
        explanation: for "no"/"partly", what did not hold when the evidence does
            not already say it (computed from the run); for "untestable", the
            physical precondition the run lacks, with its numbers; for "n/a",
            what data is missing; empty for "yes".
        details: the numbers behind the evidence, JSON-ready.
        by_construction: the verdict holds by construction of the model under the run's
            config (nothing else remains to test): it carries no evidence.
        construction: the parts (cases) of the finding that hold by construction, each
            with the reason; they are shown but left out of the verdict.
    """

    id: str
    statement: str
    section: str
    rule: str
    verdict: str
    evidence: str
    explanation: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    by_construction: bool = False
    construction: tuple[str, ...] = ()

    @property
    def reproduced(self) -> bool | None:
        """True for "yes", False for "no"/"partly"/"untestable", None for "n/a"."""
        if self.verdict == "n/a":
            return None
        return self.verdict == "yes"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the `findings` items of docs/findings.md)."""
        return {"id": self.id, "section": self.section, "statement": self.statement,
                "rule": self.rule, "verdict": self.verdict, "evidence": self.evidence,
                "explanation": self.explanation, "details": _jsonable(self.details),
                "by_construction": self.by_construction,
                "by_construction_parts": list(self.construction)}

    @property
    def construction_label(self) -> str:
        """"by construction", "part by construction" or "" (text table and report)."""
        if self.by_construction:
            return "by construction"
        return "part by construction" if self.construction else ""


@dataclass(frozen=True)
class _Outcome:
    verdict: str
    evidence: str
    explanation: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    by_construction: bool = False
    construction: tuple[str, ...] = ()


@dataclass(frozen=True)
class Finding:
    """One qualitative finding of the paper and how to evaluate it.

    Attributes:
        id: stable, kebab-case identifier.
        section: the paper's section, "Section/Subsection".
        statement: the paper's statement, quoted or closely paraphrased.
        rule: the verdict rule with its thresholds.
        needs: "sweep" (metrics and compare) or "illustration".
    """

    id: str
    section: str
    statement: str
    rule: str
    needs: str
    _check: Callable[[_Data], _Outcome] = field(repr=False, compare=False)

    def evaluate(self, metrics: pd.DataFrame, compare: CompareResult,
                 illustration: Illustration | None, config: Config | None = None,
                 world: World | None = None) -> FindingResult:
        """Evaluate on a per-approach table, its compare result and the illustration."""
        return self._result(_Data(metrics, compare, illustration, config, world))

    def _result(self, data: _Data) -> FindingResult:
        if self.needs == "illustration" and data.illus is None:
            out = _Outcome("n/a", "no illustration was run",
                           "the policy illustration (run_illustration) is needed")
        elif self.needs == "sweep" and data.empty:
            out = _Outcome("n/a", "no approach with intent and autonomy levels",
                           "a simulation sweep's metrics are needed")
        else:
            out = self._check(data)
        if out.verdict not in VERDICTS:  # pragma: no cover - a programming error
            raise ValueError(f"finding {self.id}: bad verdict {out.verdict!r}")
        explanation = "" if out.verdict == "yes" else out.explanation
        return FindingResult(id=self.id, statement=self.statement, section=self.section,
                             rule=self.rule_text(data), verdict=out.verdict,
                             evidence=out.evidence, explanation=explanation,
                             details=out.details, by_construction=out.by_construction,
                             construction=out.construction)

    def rule_text(self, data: _Data) -> str:
        """The rule with its thresholds filled in from the values it is evaluated with.

        `$sig` and `$strong` are the compare result's significance thresholds,
        `$min_box` the config's `stats.min_success_for_box` (in %), `$paper_low`
        the paper's 20 % of the positive policy's success, `$at_nominal` "within
        R of" the nominal target for the config's `trial.stuck_nominal_radius`,
        `$window` the stuck window W (s).
        """
        return Template(self.rule).safe_substitute(
            sig=f"{data.t_sig:g}", strong=f"{data.t_strong:g}",
            min_box=f"{100 * data.min_box:g}", paper_low=f"{100 * PAPER_MIN_SUCCESS:g}",
            at_nominal=within(data.nominal_radius), window=f"{data.stuck_window:g}")


# --------------------------------------------------------------------------- verdict rules


def verdict_all(holds: Sequence[bool]) -> str:
    """A claim over a set of cases: yes if all hold, partly if at least half, else no."""
    if not holds:
        return "n/a"
    k = sum(bool(h) for h in holds)
    if k == len(holds):
        return "yes"
    return "partly" if 2 * k >= len(holds) else "no"


def verdict_most(k: int, n: int) -> str:
    """A claim about "most" cases: yes above one half, partly from one quarter, else no."""
    if n <= 0:
        return "n/a"
    if 2 * k > n:
        return "yes"
    return "partly" if 4 * k >= n else "no"


# --------------------------------------------------------------------------- the data view


@dataclass(frozen=True)
class _Cell:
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


def _median(v: pd.Series) -> float:
    v = pd.to_numeric(v, errors="coerce").dropna()
    return float(v.median()) if len(v) else math.nan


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


class _Data:
    """Per-condition, per-policy summaries and test lookups shared by all findings."""

    def __init__(self, metrics: pd.DataFrame, compare: CompareResult,
                 illustration: Illustration | None, config: Config | None = None,
                 world: World | None = None):
        self.compare = compare
        self.illus = illustration
        cfg = config if config is not None else Config()
        self.world = world if world is not None else world_for(cfg, None, metrics)
        self.stuck_window = float(cfg.trial.stuck_window)
        self.success_radius = float(cfg.trial.success_radius)
        self.nominal_radius = float(cfg.trial.stuck_nominal_radius)
        self.dt = float(cfg.dt)
        self.t_sig = float(compare.thresholds[1])
        self.t_strong = float(compare.thresholds[0])
        self.min_box = float(cfg.stats.min_success_for_box)
        self.cells: dict[tuple[int, int, str], _Cell] = {}
        self.samples: dict[tuple[int, int, str, str], np.ndarray] = {}
        self.tests: dict[tuple[int, int, str, str], dict[str, Any]] = {}
        self.table = _frame(metrics)
        self.empty = self.table.empty
        if not self.empty:
            for (i, a, p), g in self.table.groupby(["i", "a", "policy"], sort=True):
                key = (int(i), int(a), str(p))
                self.cells[key] = self._cell(g)
                ok = g["success"].to_numpy(dtype=bool)
                times = g.loc[ok, "completion_time"].dropna()
                h = g["helpfulness"].dropna()
                self.samples[(*key, "completion_time")] = times.to_numpy(dtype=float)
                self.samples[(*key, "helpfulness")] = h.to_numpy(dtype=float)
                self.samples[(*key, "friendliness")] = \
                    g["friendliness"].dropna().to_numpy(dtype=float)
        gb = tuple(compare.group_by)
        if gb == ("intent_level", "autonomy_level") and len(compare.tests):
            for row in compare.tests.to_dict(orient="records"):
                try:
                    key2 = (int(row["intent_level"]), int(row["autonomy_level"]),
                            str(row["measure"]), str(row["policy"]))
                except (TypeError, ValueError):
                    continue
                self.tests[key2] = row
        self.intents = sorted({k[0] for k in self.cells})
        self.autonomies = sorted({k[1] for k in self.cells})

    def _cell(self, g: pd.DataFrame) -> _Cell:
        """One (condition, policy)'s summary, with where its failures ended."""
        ok = g["success"].to_numpy(dtype=bool)
        times = g.loc[ok, "completion_time"].dropna()
        h = g["helpfulness"].dropna()
        outcomes = {str(k): int(v) for k, v in g["outcome"].value_counts().items() if str(k)}
        failed = g.loc[~ok]
        end = failed["end_to_nominal_m"]
        at_nominal = (failed["outcome"] == "stuck") & (end <= self.nominal_radius)
        return _Cell(n=len(g), successes=int(ok.sum()), rate=float(ok.mean()) if len(g) else 0,
                     n_time=len(times), time=float(times.median()) if len(times) else math.nan,
                     help=_median(h),
                     help_iqr=float(h.quantile(0.75) - h.quantile(0.25)) if len(h) else math.nan,
                     friend=_median(g["friendliness"]), outcomes=outcomes,
                     at_nominal=int(at_nominal.sum()), nominal_known=int(end.notna().sum()))

    # -- lookups ---------------------------------------------------------------------------

    def cell(self, i: int, a: int, p: str) -> _Cell | None:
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

    def significant(self, p: float) -> bool:
        return math.isfinite(p) and p < self.t_sig

    def same(self, p: float) -> bool:
        """Not significantly different (a test was possible)."""
        return math.isfinite(p) and p >= self.t_sig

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
        return float(mannwhitneyu(sx, sy, alternative="two-sided").pvalue)

    def time_shown(self, i: int, a: int, p: str) -> bool:
        """The paper draws a completion-time box only at >= 20 % success (config)."""
        c = self.cell(i, a, p)
        return c is not None and c.n_time > 0 and c.rate >= self.min_box


# --------------------------------------------------------------------------- formatting


def _c(i: int, a: int) -> str:
    return f"i{i}_a{a}"


def _pct(r: float) -> str:
    return "-" if not math.isfinite(r) else f"{100 * r:.0f} %" if r in (0.0, 1.0) \
        else f"{100 * r:.1f} %"


def _f(v: float, spec: str = ".3f") -> str:
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def _pv(p: float) -> str:
    return "no test" if not math.isfinite(p) else f"p={p:.2g}"


def _list(items: Sequence[str], limit: int = 6) -> str:
    if len(items) <= limit:
        return ", ".join(items)
    return ", ".join(items[:limit]) + f", ... ({len(items) - limit} more)"


def _count(holds: Sequence[bool]) -> str:
    return f"{sum(bool(h) for h in holds)}/{len(holds)}"


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(float(v)) else None
    return v


def _na(what: str) -> _Outcome:
    return _Outcome("n/a", f"no data: {what}", f"not simulated or not in the inputs: {what}")


def _outcome_counts(data: _Data, keys: Iterable[tuple[int, int, str]]) -> str:
    total: dict[str, int] = {}
    for k in keys:
        c = data.cells.get(k)
        if c is None:
            continue
        for name, n in c.outcomes.items():
            if name != "success":
                total[name] = total.get(name, 0) + n
    return ", ".join(f"{n} {name}" for name, n in sorted(total.items())) or "none recorded"


# --------------------------------------------------------------------------- cases and parts


@dataclass
class _Parts:
    """A finding's cases sorted into evidence, by-construction and untestable ones.

    A by-construction case is shown (grouped by its reason) but carries no
    evidence; an untestable one lacks a physical precondition. The verdict
    rests on the evidence cases; with none left it is "untestable" when some
    case was, else "yes" by construction.
    """

    evidence: list[tuple[str, bool]] = field(default_factory=list)
    untestable: list[str] = field(default_factory=list)
    _built: dict[str, list[str]] = field(default_factory=dict)

    def case(self, name: str, holds: bool) -> None:
        self.evidence.append((name, bool(holds)))

    def construct(self, name: str, reason: str) -> None:
        self._built.setdefault(reason, []).append(name)

    @property
    def construction(self) -> tuple[str, ...]:
        return tuple(f"{_list(names, 8)}: {reason}" for reason, names in self._built.items())

    @property
    def holds(self) -> list[bool]:
        return [h for _, h in self.evidence]

    def failing(self) -> list[str]:
        return [name for name, h in self.evidence if not h]

    def verdict(self, most: bool = False) -> tuple[str, bool]:
        holds = self.holds
        if holds:
            return (verdict_most(sum(holds), len(holds)) if most else verdict_all(holds)), False
        if self.untestable:
            return "untestable", False
        return ("yes", True) if self._built else ("n/a", False)

    def outcome(self, evidence: str, explanation: str = "", details: dict[str, Any] | None = None,
                most: bool = False) -> _Outcome:
        verdict, whole = self.verdict(most)
        if self.untestable and verdict != "untestable":
            evidence += "; not testable: " + _list(self.untestable, 4)
        if verdict == "untestable":
            explanation = "Untestable in this run: " + "; ".join(self.untestable) + "."
        info = {**(details or {}), "evidence_cases": len(self.evidence),
                "holding": sum(self.holds), "untestable": list(self.untestable)}
        return _Outcome(verdict, evidence, explanation, info, by_construction=whole,
                        construction=self.construction)


def _whole(out: _Outcome, derivation: Derivation, what: str) -> _Outcome:
    """`out` labelled by construction when the derivation holds for the run's config.

    Such a finding is evaluated as before and keeps its verdict; when the data
    contradict the derivation, the explanation says so.
    """
    if not derivation.holds or out.verdict == "n/a":
        return out
    expl = out.explanation
    if out.verdict not in ("yes", "n/a"):
        expl = (f"{expl} Under this config the derivation says these cells cannot fail "
                "(below); the data do not come from this config's world, or the derivation "
                "is wrong.").strip()
    return _Outcome(out.verdict, out.evidence, expl, out.details, by_construction=True,
                    construction=(f"{what}: {derivation.reason}",))


# --------------------------------------------------------------------------- success rate


def _success_cells(data: _Data, policies: Sequence[str], want: Callable[[float], bool],
                   intent: Callable[[int], bool], autonomy: Callable[[int], bool]
                   ) -> tuple[list[tuple[int, int, str]], list[bool]]:
    keys = [(i, a, p) for i in data.intents for a in data.autonomies for p in policies
            if intent(i) and autonomy(a) and (i, a, p) in data.cells]
    return keys, [want(data.cells[k].rate) for k in keys]


def _describe_cells(data: _Data, keys: list[tuple[int, int, str]], holds: list[bool]) -> str:
    bad = [f"{p} {_c(i, a)} {_pct(data.cells[(i, a, p)].rate)}"
           for (i, a, p), h in zip(keys, holds, strict=True) if not h]
    return _list(bad)


def _all_at_100(data: _Data, policies: Sequence[str], autonomy: Callable[[int], bool],
                what: str) -> _Outcome:
    keys, holds = _success_cells(data, policies, lambda r: r == 1.0, lambda i: i < 5, autonomy)
    if not keys:
        return _na(what)
    ev = f"{_count(holds)} (condition, policy) cells at 100 %"
    if not all(holds):
        ev += f"; below: {_describe_cells(data, keys, holds)}"
    failed = [k for k, h in zip(keys, holds, strict=True) if not h]
    expl = f"Outcomes of the failed approaches: {_outcome_counts(data, failed)}."
    return _Outcome(verdict_all(holds), ev, expl, {"cells": len(keys), "at_100": sum(holds)})


def _check_all_100_no_autonomy(data: _Data) -> _Outcome:
    out = _all_at_100(data, PAPER_POLICIES, lambda a: a == 0, "autonomy L0 with intent L0-L4")
    return _whole(out, data.world.no_autonomy_cannot_fail(), "every cell (autonomy L0)")


def _check_neg_bell_100(data: _Data) -> _Outcome:
    out = _all_at_100(data, ("negative", "bell"), lambda a: a >= 1,
                      "autonomy L1-L5 with intent L0-L4")
    levels = [a for a in data.autonomies if a >= 1]
    return _whole(out, data.world.neg_bell_cannot_fail_at(levels), "every cell (autonomy L1-L5)")


def _check_positive_under_20(data: _Data) -> _Outcome:
    keys = [(i, a, "positive") for i in data.intents for a in data.autonomies
            if i < 5 and a >= 1 and (i, a, "positive") in data.cells]
    if not keys:
        return _na("the positive policy at autonomy L1-L5 with intent L0-L4")
    parts, unknown = _Parts(), 0
    for i, a, p in keys:
        c = data.cells[(i, a, p)]
        failures = c.n - c.successes
        unknown += c.nominal_known == 0 and failures > 0
        stalled = c.nominal_known == 0 or c.at_nominal > MAJORITY_FAILURES * failures
        parts.case(f"{_c(i, a)} {_pct(c.rate)}, {c.at_nominal} of {failures} failures stuck "
                   f"{within(data.nominal_radius)} of the nominal target",
                   c.rate < PAPER_MIN_SUCCESS and stalled)
    rates = [data.cells[k].rate for k in keys]
    ev = (f"{_count(parts.holds)} conditions under {100 * PAPER_MIN_SUCCESS:g} % with most "
          f"failures stuck at the nominal target (mean rate {_pct(float(np.mean(rates)))}, "
          f"max {_pct(max(rates))})")
    if parts.failing():
        ev += "; not in " + _list(parts.failing())
    if unknown:
        ev += (f"; where the failures ended is unknown in {unknown} condition(s) (no "
               "end_to_nominal_m): only their rate is checked")
    expl = f"Positive-policy outcomes in these cells: {_outcome_counts(data, keys)}."
    return parts.outcome(ev, expl, {"cells": len(keys), "mean_rate": np.mean(rates)})


# --------------------------------------------------------------------------- intent L5


def _wrong_bolt_arrival(data: _Data, policy: str, a: int) -> str | None:
    """Why no approach of the policy at i5_a could be held at its wrong bolt in time, or None.

    Needs the tip within the radius of the wrong bolt by tau - W (the column
    `wrong_reached_s` measures arrival within the success radius, the
    default stuck_nominal_radius); a stall anywhere needs no arrival; tables
    without the `wrong_*` columns cannot tell (None).
    """
    if not math.isfinite(data.nominal_radius):
        return None
    t = data.table
    rows = t[(t["i"] == 5) & (t["a"] == a) & (t["policy"] == policy)]
    if rows.empty or rows["wrong_closest_m"].isna().all():
        return None
    W = data.stuck_window
    reached = rows["wrong_reached_s"]
    if (reached.notna() & (reached <= rows["intent_tau_s"] - W)).any():
        return None
    closest, tau = float(rows["wrong_closest_m"].min()), float(rows["intent_tau_s"].max())
    when = f"first arrival {reached.min():.2f} s" if reached.notna().any() else "never arrived"
    return (f"no {policy} approach at i5_a{a} reached its wrong bolt "
            f"({within(data.success_radius)}) by tau - W = {tau:g} - {W:g} = {tau - W:g} s, "
            f"early enough to be held there for the stuck window W = {W:g} s before "
            f"re-inference (closest {1000 * closest:.1f} mm, {when})")


def _l5_precondition(data: _Data, policy: str, a: int) -> str | None:
    """Why the policy at i5_a cannot give an intent-L5 failure, or None when it can.

    docs/world.md: the tip must be able to stall at the wrong bolt before
    re-inference: the policy's alpha reaches 0.5 within stuck_nominal_radius of
    its target (from the policy and the run's estimates, under the stall rule)
    and some approach reached its wrong bolt by tau - W (from the run). An
    observed failure shows that failing was possible (the earlier rule's clause).
    """
    c = data.cell(5, a, policy)
    if c is not None and c.successes < c.n:
        return None
    why = []
    if data.world.stall_rule:
        d = data.world.can_stall(policy, 5, a)
        if d is not None and not d.holds:
            why.append(d.reason)
    arrival = _wrong_bolt_arrival(data, policy, a)
    if arrival is not None:
        why.append(arrival)
    return " and ".join(why) or None


def _check_l5_lowers(data: _Data) -> _Outcome:
    if 5 not in data.intents or 0 not in data.autonomies:
        return _na("intent L5 at autonomy L0")
    lower = [i for i in data.intents if i < 5]
    if not lower:
        return _na("an intent level below L5")
    ref, parts = max(lower), _Parts()
    for p in PAPER_POLICIES:
        hi, lo = data.cell(5, 0, p), data.cell(ref, 0, p)
        if hi is None or lo is None:
            continue
        name = f"{p} {_pct(lo.rate)} at L{ref} -> {_pct(hi.rate)} at L5"
        why = _l5_precondition(data, p, 0)
        if why is not None:
            parts.untestable.append(why)
            continue
        parts.case(name, lo.rate - hi.rate >= UNDERMINED - _EPS)
    if not parts.evidence and not parts.untestable:
        return _na("the policies at intent L5 and a lower level, autonomy L0")
    ev = (f"autonomy L0, at least {100 * UNDERMINED:g} points lost from L{ref} to L5 in "
          f"{_count(parts.holds)} policies: " + "; ".join(n for n, _ in parts.evidence))
    expl = f"Outcomes at i5_a0: {_outcome_counts(data, [(5, 0, p) for p in PAPER_POLICIES])}."
    return parts.outcome(ev, expl, {"reference_level": ref})


def _bell_best_case(data: _Data, parts: _Parts, i: int, a: int) -> None:
    """One condition of success-bell-best: bell >= the others that are not equal by
    construction (positive where it is the bell-shaped policy, negative where both
    cannot fail and both are at 100 %)."""
    b = data.cells[(i, a, "bell")].rate
    others = []
    for p in ("positive", "negative"):
        r = data.cells[(i, a, p)].rate
        if p == "positive" and r == b and data.world.positive_is_bell(a).holds:
            parts.construct(_c(i, a), "positive = bell: " + data.world.positive_is_bell(a).reason)
        elif p == "negative" and r == b == 1.0 and data.world.neg_bell_cannot_fail(a).holds:
            parts.construct(_c(i, a), "negative and bell both 100 %: " +
                            data.world.neg_bell_cannot_fail(a).reason)
        else:
            others.append((p, r))
    if others:
        parts.case(f"{_c(i, a)} bell {_pct(b)} vs " +
                   ", ".join(f"{p} {_pct(r)}" for p, r in others), all(b >= r for _, r in others))


def _check_bell_best(data: _Data) -> _Outcome:
    conds = data.conditions()
    if not conds:
        return _na("conditions with all three policies")
    parts = _Parts()
    for i, a in conds:
        _bell_best_case(data, parts, i, a)
    ev = (f"bell's rate >= the others' (those not equal by construction) in "
          f"{_count(parts.holds)} conditions")
    if parts.failing():
        ev += f"; beaten in {_list(parts.failing())}"
    return parts.outcome(ev, "", {"conditions": len(conds)})


def _check_l5_bell_more(data: _Data) -> _Outcome:
    conds = data.conditions(intent=lambda i: i == 5)
    if not conds:
        return _na("intent L5 with all three policies")
    parts = _Parts()
    for _, a in conds:
        b = data.cells[(5, a, "bell")].rate
        for p in ("negative", "positive"):
            r = data.cells[(5, a, p)].rate
            name = f"a{a}: bell {_pct(b)} vs {p} {_pct(r)}"
            if p == "positive" and r == b and data.world.positive_is_bell(a).holds:
                parts.construct(f"a{a} vs positive", "a tie of identical policies: " +
                                data.world.positive_is_bell(a).reason)
            elif r == b == 1.0:
                # also where the other policy could not fail (no untestable case here:
                # such a policy is at 100 %, so bell ties it or is below it, which is
                # evidence)
                parts.construct(f"a{a} vs {p}", "a tie at 100 % (no policy can be more "
                                "successful than every approach succeeding)")
            else:
                parts.case(name, b > r)
    ev = (f"intent L5: bell strictly more successful in {_count(parts.holds)} comparisons "
          f"(ties by construction left out): " + _list([n for n, _ in parts.evidence], 12)
          if parts.evidence else "intent L5: every comparison is a tie by construction")
    return parts.outcome(ev, "", {"conditions": len(conds)})


def _check_l5_rises_with_autonomy(data: _Data) -> _Outcome:
    if 5 not in data.intents:
        return _na("intent L5")
    parts, details = _Parts(), {}
    for p in ("negative", "bell"):
        levels = [a for a in data.autonomies if (5, a, p) in data.cells]
        if len(levels) < 2:
            continue
        rates = [data.cells[(5, a, p)].rate for a in levels]
        rho = _spearman(levels, rates)
        details[p] = {"levels": levels, "rates": rates, "rho": rho}
        for a, r in zip(levels, rates, strict=True):
            if a >= 1 and r == 1.0 and data.world.neg_bell_cannot_fail(a).holds:
                parts.construct(f"{p} a{a} 100 %", "cannot fail under the stall rule "
                                "(see success-100-negative-bell-with-autonomy)")
        why = _l5_precondition(data, p, levels[0])
        if why is not None:
            parts.untestable.append(why)
            continue
        parts.case(f"{p}: " + ", ".join(f"a{a} {_pct(r)}" for a, r in zip(levels, rates,
                                                                           strict=True))
                   + f" (Spearman rho {_f(rho, '.2f')})",
                   rates[-1] > rates[0] and math.isfinite(rho) and rho > 0)
    if not details:
        return _na("two or more autonomy levels at intent L5")
    ev = "intent L5: " + "; ".join(n for n, _ in parts.evidence)
    return parts.outcome(ev, "", details)


def _spearman(x: Sequence[float], y: Sequence[float]) -> float:
    if len(x) < 2 or len(set(y)) < 2 or len(set(x)) < 2:
        return math.nan
    return float(spearmanr(x, y).statistic)


# --------------------------------------------------------------------------- completion time


def _steps(levels: list[int]) -> list[tuple[int, int]]:
    return list(zip(levels[:-1], levels[1:], strict=True))


def _trend(data: _Data, p: str, direction: str, value: Callable[[_Cell], float],
           shown: Callable[[int, int, str], bool]) -> tuple[int, int]:
    """(rising steps, steps) of value along intent (fixed autonomy) or autonomy (fixed intent)."""
    rises = total = 0
    outer = data.autonomies if direction == "intent" else data.intents
    inner = data.intents if direction == "intent" else data.autonomies
    for o in outer:
        for lo, hi in _steps(inner):
            k1 = (lo, o) if direction == "intent" else (o, lo)
            k2 = (hi, o) if direction == "intent" else (o, hi)
            if not (shown(*k1, p) and shown(*k2, p)):
                continue
            v1, v2 = value(data.cells[(*k1, p)]), value(data.cells[(*k2, p)])
            if not (math.isfinite(v1) and math.isfinite(v2)):
                continue
            total += 1
            rises += v2 > v1
    return rises, total


def _check_time_rises(data: _Data) -> _Outcome:
    holds, parts = [], []
    for p in PAPER_POLICIES:
        for direction in ("intent", "autonomy"):
            r, n = _trend(data, p, direction, lambda c: c.time, data.time_shown)
            if n == 0:
                parts.append(f"{p}/{direction}: no steps")
                continue
            holds.append(2 * r > n)
            parts.append(f"{p}/{direction}: {r}/{n} steps rise")
    if not holds:
        return _na(f"adjacent levels with completion times (success >= "
                   f"{100 * data.min_box:g} %)")
    ev = "median completion time between adjacent levels: " + "; ".join(parts)
    return _Outcome(verdict_all(holds), ev)


def _check_negative_faster_low(data: _Data) -> _Outcome:
    conds = data.conditions(("negative", "bell"), lambda i: i <= 1, lambda a: a <= 1)
    if not conds:
        return _na("intent and autonomy L0-L1")
    holds, parts = [], []
    for i, a in conds:
        tn, tb = data.cells[(i, a, "negative")].time, data.cells[(i, a, "bell")].time
        p = data.p(i, a, "completion_time", "negative")
        ok = math.isfinite(tn) and math.isfinite(tb) and tn < tb and data.significant(p)
        holds.append(ok)
        parts.append(f"{_c(i, a)} neg {_f(tn, '.2f')} s vs bell {_f(tb, '.2f')} s ({_pv(p)})")
    ev = f"negative faster and significant in {_count(holds)}: " + "; ".join(parts)
    n_faster = sum(1 for i, a in conds if data.cells[(i, a, "negative")].time
                   < data.cells[(i, a, "bell")].time)
    expl = f"The negative median is the faster one in {n_faster} of {len(conds)}."
    return _Outcome(verdict_all(holds), ev, expl)


def _bell_vs_negative_times(data: _Data) -> tuple[list[tuple[int, int]], list[bool]]:
    conds = [(i, a) for i, a in data.conditions(("negative", "bell"))
             if data.time_shown(i, a, "negative") and data.time_shown(i, a, "bell")]
    faster = [data.cells[(i, a, "bell")].time < data.cells[(i, a, "negative")].time
              for i, a in conds]
    return conds, faster


def _check_bell_faster_count(data: _Data) -> _Outcome:
    conds, faster = _bell_vs_negative_times(data)
    if not conds:
        return _na("conditions with completion times of both policies")
    n, k = len(conds), sum(faster)
    paper, of = PAPER_BELL_FASTER
    expected = paper / of * n
    tol = COUNT_TOLERANCE / of * n
    if abs(k - expected) <= tol:
        verdict = "yes"
    elif 2 * k > n:
        verdict = "partly"
    else:
        verdict = "no"
    ev = (f"bell's median completion time shorter than negative's in {k} of {n} conditions "
          f"(paper: {paper} of {of}; {expected:.1f} expected of {n})")
    return _Outcome(verdict, ev, "", {"bell_faster": k, "conditions": n,
                                        "expected": expected, "tolerance": tol})


def _check_bell_efficient_overall(data: _Data) -> _Outcome:
    t = data.table
    ok = t["success"] & t["completion_time"].notna()
    tb = t.loc[ok & (t["policy"] == "bell"), "completion_time"]
    tn = t.loc[ok & (t["policy"] == "negative"), "completion_time"]
    if not len(tb) or not len(tn):
        return _na("completion times of the bell-shaped and negative policies")
    mb, mn = float(tb.median()), float(tn.median())
    p = float(mannwhitneyu(tb, tn, alternative="two-sided").pvalue)
    verdict = "yes" if mb < mn else "no"
    ev = (f"median over all successful approaches: bell {mb:.2f} s (n={len(tb)}), negative "
          f"{mn:.2f} s (n={len(tn)}); pooled two-sided Mann-Whitney p={p:.2g}")
    return _Outcome(verdict, ev, "", {"bell": mb, "negative": mn, "p": p})


def _check_negative_advantage_shrinks(data: _Data) -> _Outcome:
    def gap(i: int, a: int) -> float:
        if not (data.time_shown(i, a, "bell") and data.time_shown(i, a, "negative")):
            return math.nan
        return data.cells[(i, a, "bell")].time - data.cells[(i, a, "negative")].time

    lines = [(f"i{i}", [(f"a{a}", gap(i, a)) for a in data.autonomies]) for i in data.intents]
    lines += [(f"a{a}", [(f"i{i}", gap(i, a)) for i in data.intents]) for a in data.autonomies]
    parts, without = _Parts(), []
    for name, cells in lines:
        shown = [(lv, g) for lv, g in cells if math.isfinite(g)]
        if len(shown) < 2:
            continue
        (l0, g0), (l1, g1) = shown[0], shown[-1]
        text = f"{name}: {l0} {g0:+.2f} -> {l1} {g1:+.2f}"
        if g0 > 0:  # the negative policy is faster at the lowest level: a case
            parts.case(text, g1 < g0 and g1 < 0)
        else:
            without.append(text)
    if not parts.evidence and not without:
        return _na("two or more levels with both policies' completion times")
    ev = (f"bell minus negative median time (s), lowest -> highest level: of the rows/columns "
          f"starting with a negative advantage (> 0), the gap shrinks and ends with negative "
          f"slower (< 0) in {_count(parts.holds)}")
    if parts.evidence:
        ev += ": " + _list([n for n, _ in parts.evidence], 12)
    if without:
        ev += f"; no initial advantage in {len(without)}: " + _list(without, 6)
    if not parts.evidence:
        return _Outcome("no", ev, "No intent row or autonomy column starts with the negative "
                        "policy faster: the premise (an advantage at low uncertainty) is absent.",
                        {"cases": 0, "without_advantage": len(without)})
    return parts.outcome(ev, "", {"without_advantage": len(without)})


def _larger_high_intent_steps(data: _Data, policies: Sequence[str], value: Callable[[_Cell], float],
                              shown: Callable[[int, int, str], bool], sign: float,
                              what: str) -> _Outcome:
    need = {0, 1, 2, 3, 4, 5}
    if not need <= set(data.intents):
        return _na("all six intent levels (L0-L5)")
    holds, parts = [], []
    details: dict[str, Any] = {}
    for p in policies:
        inc = []
        for lo in range(5):
            diffs = [sign * (value(data.cells[(lo + 1, a, p)]) - value(data.cells[(lo, a, p)]))
                     for a in data.autonomies
                     if shown(lo, a, p) and shown(lo + 1, a, p)]
            diffs = [d for d in diffs if math.isfinite(d)]
            inc.append(float(np.mean(diffs)) if diffs else math.nan)
        if not all(math.isfinite(v) for v in inc):
            continue
        early = max(inc[:3])
        holds.extend([inc[3] > early, inc[4] > early])
        details.setdefault("failing", []).extend(
            f"{p} L{k}->L{k + 1}" for k in (3, 4) if not inc[k] > early)
        parts.append(f"{p}: " + ", ".join(f"L{k}->L{k + 1} {v:+.3f}" for k, v in enumerate(inc)))
        details[p] = inc
    details.setdefault("failing", [])
    if not holds:
        return _na(f"{what} at every intent level")
    ev = (f"mean {what} per intent step (over autonomy levels): " + "; ".join(parts)
          + f"; L3->L4 and L4->L5 exceed every earlier step in {_count(holds)}")
    return _Outcome(verdict_all(holds), ev, "", details)


def _check_time_steps_high_intent(data: _Data) -> _Outcome:
    out = _larger_high_intent_steps(data, ("negative", "bell"), lambda c: c.time,
                                    data.time_shown, 1.0, "completion-time increase (s)")
    failing = out.details.get("failing", [])
    expl = f"Not larger: {_list(failing) or 'none'}."
    return _Outcome(out.verdict, out.evidence, expl if out.verdict != "n/a"
                    else out.explanation, out.details)


# --------------------------------------------------------------------------- helpfulness



def _check_help_negative_highest(data: _Data) -> _Outcome:
    conds = data.conditions()
    if not conds:
        return _na("conditions with all three policies")
    parts = _Parts()
    for i, a in conds:
        n = data.cells[(i, a, "negative")].help
        o = max(data.cells[(i, a, p)].help for p in ("positive", "bell"))
        parts.case(f"{_c(i, a)} neg {_f(n)} vs {_f(o)}", n > o)
    ev = (f"negative's median helpfulness above both others' in {_count(parts.holds)} "
          "conditions")
    if parts.failing():
        ev += f"; not in {_list(parts.failing())}"
    return parts.outcome(ev, most=True)


def _check_help_bell_lowest(data: _Data) -> _Outcome:
    conds = data.conditions()
    if not conds:
        return _na("conditions with all three policies")
    lowest = [data.cells[(i, a, "bell")].help
              <= min(data.cells[(i, a, p)].help for p in ("positive", "negative"))
              for i, a in conds]
    k = sum(lowest)
    pos_lowest = [(i, a) for i, a in conds
                  if data.cells[(i, a, "positive")].help < data.cells[(i, a, "bell")].help]
    ev = (f"bell's median helpfulness the lowest (ties count) in {k} of {len(conds)} "
          f"conditions; the positive policy is lower than bell in {len(pos_lowest)}")
    if pos_lowest:
        i, a = pos_lowest[0]
        ev += (f" (e.g. {_c(i, a)}: positive {_f(data.cells[(i, a, 'positive')].help)}, bell "
               f"{_f(data.cells[(i, a, 'bell')].help)})")
    return _Outcome(verdict_most(k, len(conds)), ev, "",
                    {"bell_lowest": k, "conditions": len(conds),
                     "positive_below_bell": len(pos_lowest)})


def _same_as_bell(data: _Data, parts: _Parts, i: int, a: int, measure: str) -> None:
    """Positive vs bell on a measure: by construction where the two are one policy (and
    the test agrees, p >= sig), else an evidence case "not significantly different"."""
    pp = data.p(i, a, measure, "positive")
    d = data.world.positive_is_bell(a)
    if d.holds and data.same(pp):
        parts.construct(f"{_c(i, a)} ({_pv(pp)})", "positive = bell: " + d.reason)
    else:
        parts.case(f"{_c(i, a)} positive vs bell {_pv(pp)}", data.same(pp))


def _check_help_positive_equals_bell(data: _Data) -> _Outcome:
    conds = data.conditions(autonomy=lambda a: a == 0)
    if not conds:
        return _na("autonomy L0 with all three policies")
    parts = _Parts()
    for i, a in conds:
        _same_as_bell(data, parts, i, a, "helpfulness")
        pn = data.p(i, a, "helpfulness", "negative")
        hn, hb = data.cells[(i, a, "negative")].help, data.cells[(i, a, "bell")].help
        parts.case(f"i{i}: neg {_f(hn)} vs bell {_f(hb)} {_pv(pn)}",
                   hn > hb and data.significant(pn))
    ev = (f"autonomy L0: negative significantly higher (and positive = bell where not by "
          f"construction) in {_count(parts.holds)} checks; "
          + _list([n for n, _ in parts.evidence], 6))
    return parts.outcome(ev)


def _check_help_autonomy_lowers(data: _Data) -> _Outcome:
    if 0 not in data.autonomies or len(data.autonomies) < 2:
        return _na("autonomy L0 and a higher level")
    holds, bad = [], []
    for p in PAPER_POLICIES:
        for i in data.intents:
            base = data.cell(i, 0, p)
            if base is None:
                continue
            for a in data.autonomies[1:]:
                c = data.cell(i, a, p)
                if c is None:
                    continue
                holds.append(c.help < base.help)
                if not c.help < base.help:
                    bad.append(f"{p} {_c(i, a)} {_f(c.help)} vs a0 {_f(base.help)}")
    if not holds:
        return _na("cells at autonomy L0 and above")
    ev = f"median helpfulness below the autonomy-L0 value in {_count(holds)} cells"
    if bad:
        ev += f"; not in {_list(bad)}"
    return _Outcome(verdict_all(holds), ev)


def _check_help_gap_shrinks(data: _Data) -> _Outcome:
    holds, parts = [], []
    for i in data.intents:
        levels = [a for a in data.autonomies if all((i, a, p) in data.cells
                                                    for p in ("negative", "bell"))]
        if len(levels) < 2 or levels[0] != 0:
            continue

        def g(a: int, i: int = i) -> float:
            return data.cells[(i, a, "negative")].help - data.cells[(i, a, "bell")].help

        holds.append(g(levels[-1]) < g(0))
        parts.append(f"i{i}: a0 {g(0):+.3f} -> a{levels[-1]} {g(levels[-1]):+.3f}")
    if not holds:
        return _na("autonomy L0 and a higher level with both policies")
    ev = f"negative minus bell median helpfulness shrinks in {_count(holds)}: " + \
        _list(parts, 6)
    return _Outcome(verdict_all(holds), ev)


def _check_help_same_low(data: _Data) -> _Outcome:
    conds = data.conditions(("positive", "bell"), lambda i: i <= 1, lambda a: a <= 1)
    if not conds:
        return _na("intent and autonomy L0-L1")
    parts = _Parts()
    for i, a in conds:
        _same_as_bell(data, parts, i, a, "helpfulness")
    ev = (f"positive vs bell helpfulness not significant in {_count(parts.holds)} "
          "conditions not equal by construction: " + _list([n for n, _ in parts.evidence]))
    return parts.outcome(ev)


def _check_help_bell_different(data: _Data) -> _Outcome:
    conds = data.conditions()
    if not conds:
        return _na("conditions with all three policies")
    parts = _Parts()
    for i, a in conds:
        pn = data.p(i, a, "helpfulness", "negative")
        parts.case(f"{_c(i, a)} vs negative {_pv(pn)}", data.significant(pn))
        d = data.world.positive_is_bell(a)
        if d.holds:
            parts.construct(f"{_c(i, a)} vs positive", "equal by construction: " + d.reason)
        elif not (i <= 1 and a <= 1):  # the low block: "not statistically different" stands
            pp = data.p(i, a, "helpfulness", "positive")
            parts.case(f"{_c(i, a)} vs positive {_pv(pp)}", data.significant(pp))
    ev = (f"bell's helpfulness different from the other policy's with p < {data.t_sig:g} in "
          f"{_count(parts.holds)} comparisons")
    if parts.failing():
        ev += f"; not in {_list(parts.failing())}"
    return parts.outcome(ev, most=True)


def _check_help_bell_below_positive(data: _Data) -> _Outcome:
    conds = data.conditions(("positive", "bell"), lambda i: True, lambda a: a >= 1)
    conds = [(i, a) for i, a in conds if i >= 2 or a >= 2]
    if not conds:
        return _na("conditions with autonomy >= L1 outside the low block (both < L2)")
    holds = [data.cells[(i, a, "bell")].help < data.cells[(i, a, "positive")].help
             for i, a in conds]
    ex = conds[-1]
    ev = (f"bell's median helpfulness below positive's in {_count(holds)} conditions "
          f"(e.g. {_c(*ex)}: bell {_f(data.cells[(*ex, 'bell')].help)}, positive "
          f"{_f(data.cells[(*ex, 'positive')].help)})")
    return _Outcome(verdict_all(holds), ev)


def _check_help_spread(data: _Data) -> _Outcome:
    if 0 not in data.autonomies or len(data.autonomies) < 2:
        return _na("autonomy L0 and a higher level")
    holds, parts = [], []
    for p in PAPER_POLICIES:
        ratios = []
        for i in data.intents:
            base = data.cell(i, 0, p)
            higher = [data.cells[(i, a, p)].help_iqr for a in data.autonomies[1:]
                      if (i, a, p) in data.cells]
            if base is None or not higher:
                continue
            m = float(np.mean(higher))
            ok = m >= SPREAD_FACTOR * base.help_iqr and m > 0
            holds.append(ok)
            ratios.append(m / base.help_iqr if base.help_iqr > 0 else math.inf)
        if ratios:
            parts.append(f"{p}: IQR ratio " + ", ".join(_f(r, '.1f') if math.isfinite(r)
                                                         else "inf" for r in ratios))
    if not holds:
        return _na("helpfulness spreads at autonomy L0 and above")
    ev = (f"mean IQR of helpfulness at autonomy L1-L5 >= {SPREAD_FACTOR:g} x the L0 IQR in "
          f"{_count(holds)} (policy, intent) pairs; " + "; ".join(parts))
    return _Outcome(verdict_all(holds), ev)


# --------------------------------------------------------------------------- friendliness


def _check_friend_bell_highest(data: _Data) -> _Outcome:
    conds = data.conditions()
    if not conds:
        return _na("conditions with all three policies")
    parts = _Parts()
    for i, a in conds:
        fb = data.cells[(i, a, "bell")].friend
        for p in ("positive", "negative"):
            if p == "positive" and a == 0:
                # the paper: the same at autonomy L0 (see friend-positive-equals-bell)
                d = data.world.positive_is_bell(a)
                if d.holds:
                    parts.construct(f"{_c(i, a)} vs positive", "equal by construction: " +
                                    d.reason)
                continue
            fo = data.cells[(i, a, p)].friend
            pv = data.p(i, a, "friendliness", p)
            parts.case(f"{_c(i, a)} bell {_f(fb)} vs {p} {_f(fo)} ({_pv(pv)})",
                       fb > fo and data.significant(pv))
    if not parts.evidence:
        return _na("comparisons of bell with another policy")
    ev = f"bell higher and significantly different in {_count(parts.holds)} comparisons"
    if parts.failing():
        ev += f"; not in {_list(parts.failing())}"
    return parts.outcome(ev)


def _check_friend_positive_equals_bell(data: _Data) -> _Outcome:
    conds = data.conditions(autonomy=lambda a: a == 0)
    if not conds:
        return _na("autonomy L0 with all three policies")
    parts = _Parts()
    for i, a in conds:
        _same_as_bell(data, parts, i, a, "friendliness")
        pn = data.p(i, a, "friendliness", "negative")
        fb, fn = data.cells[(i, a, "bell")].friend, data.cells[(i, a, "negative")].friend
        gap = f"bell {_f(fb)} - neg {_f(fn)} = {fb - fn:+.3f} ({_pv(pn)})"
        parts.case(f"i{i}: {gap}", fb > fn and data.significant(pn))
        if i <= 1:  # "slightly" holds where the uncertainties are low (the specific sentence)
            parts.case(f"i{i} slight: {fb - fn:+.3f} < {SLIGHT:g}", fb - fn < SLIGHT)
    ev = (f"autonomy L0: bell significantly above negative at every intent level, by less "
          f"than {SLIGHT:g} at L0-L1 (and positive = bell where not by construction), in "
          f"{_count(parts.holds)} checks")
    if parts.failing():
        ev += f"; not in {_list(parts.failing())}"
    return parts.outcome(ev)


def _check_friend_autonomy_drops_positive(data: _Data) -> _Outcome:
    if 0 not in data.autonomies or len(data.autonomies) < 2:
        return _na("autonomy L0 and a higher level")
    holds, parts = [], []
    for i in data.intents:
        levels = [a for a in data.autonomies if (i, a, "positive") in data.cells]
        if len(levels) < 2 or levels[0] != 0:
            continue
        f = [data.cells[(i, a, "positive")].friend for a in levels]
        first = f[0] - f[1]
        later = [f[k] - f[k + 1] for k in range(1, len(f) - 1)]
        holds.append(first >= GREAT)
        holds.append(all(d < first for d in later))
        parts.append(f"i{i}: a0->a{levels[1]} -{first:.3f}, later steps "
                     + (", ".join(f"{-d:+.3f}" for d in later) or "none"))
    if not holds:
        return _na("the positive policy at autonomy L0 and above")
    ev = (f"positive's median friendliness drops >= {GREAT:g} at the first autonomy level and "
          f"less after, in {_count(holds)} checks; " + _list(parts, 6))
    return _Outcome(verdict_all(holds), ev)


def _check_friend_flat_neg_bell(data: _Data) -> _Outcome:
    if 0 not in data.autonomies or len(data.autonomies) < 2:
        return _na("autonomy L0 and a higher level")
    holds, bad, worst = [], [], 0.0
    for p in ("negative", "bell"):
        for i in data.intents:
            if i > 4 or (i, 0, p) not in data.cells:
                continue
            base = data.cells[(i, 0, p)].friend
            vals = [data.cells[(i, a, p)].friend for a in data.autonomies[1:]
                    if (i, a, p) in data.cells]
            if not vals:
                continue
            decline = base - min(vals)
            worst = max(worst, decline)
            holds.append(decline < HARDLY)
            if decline >= HARDLY:
                bad.append(f"{p} i{i} -{decline:.3f}")
    if not holds:
        return _na("negative/bell at intent L0-L4 and several autonomy levels")
    ev = (f"largest decline of the median from autonomy L0 below {HARDLY:g} in "
          f"{_count(holds)} (policy, intent) pairs (largest {worst:.3f})")
    if bad:
        ev += f"; not in {_list(bad)}"
    return _Outcome(verdict_all(holds), ev)


def _check_friend_positive_least(data: _Data) -> _Outcome:
    conds = data.conditions(autonomy=lambda a: a >= 1)
    if not conds:
        return _na("autonomy L1-L5 with all three policies")
    holds, bad = [], []
    for i, a in conds:
        fp = data.cells[(i, a, "positive")].friend
        pb = data.p(i, a, "friendliness", "positive")
        pn = data.mwu(i, a, "friendliness", "positive", "negative")
        for other, pv in (("bell", pb), ("negative", pn)):
            fo = data.cells[(i, a, other)].friend
            ok = fp < fo and data.significant(pv)
            holds.append(ok)
            if not ok:
                bad.append(f"{_c(i, a)} pos {_f(fp)} vs {other} {_f(fo)} ({_pv(pv)})")
    ev = (f"positive less friendly than bell and negative, significantly (positive vs "
          f"negative: an extra two-sided Mann-Whitney U), in {_count(holds)} comparisons")
    if bad:
        ev += f"; not in {_list(bad)}"
    return _Outcome(verdict_all(holds), ev)


def _check_friend_steps_high_intent(data: _Data) -> _Outcome:
    out = _larger_high_intent_steps(data, PAPER_POLICIES, lambda c: c.friend,
                                    lambda i, a, p: (i, a, p) in data.cells, -1.0,
                                    "friendliness decline")
    failing = out.details.get("failing", [])
    expl = f"Not larger: {_list(failing) or 'none'}."
    return _Outcome(out.verdict, out.evidence, expl if out.verdict != "n/a"
                    else out.explanation, out.details)


def _check_friend_advantage_grows(data: _Data) -> _Outcome:
    holds, parts = [], []
    for a in data.autonomies:
        levels = [i for i in data.intents if all((i, a, p) in data.cells
                                                 for p in ("negative", "bell"))]
        if len(levels) < 2:
            continue

        def g(i: int, a: int = a) -> float:
            return data.cells[(i, a, "bell")].friend - data.cells[(i, a, "negative")].friend

        holds.append(g(levels[-1]) > g(levels[0]))
        parts.append(f"a{a}: i{levels[0]} {g(levels[0]):+.3f} -> i{levels[-1]} "
                     f"{g(levels[-1]):+.3f}")
    if not holds:
        return _na("two or more intent levels with both policies")
    lo = (data.intents[0], data.autonomies[0])
    if all((*lo, p) in data.cells for p in ("negative", "bell")):
        g0 = data.cells[(*lo, "bell")].friend - data.cells[(*lo, "negative")].friend
        holds.append(abs(g0) < SLIGHT)
        parts.insert(0, f"small at {_c(*lo)}: {g0:+.3f}")
    ev = (f"bell minus negative median friendliness small at low uncertainty and larger at "
          f"the highest intent level in {_count(holds)}: " + _list(parts, 8))
    return _Outcome(verdict_all(holds), ev)


# --------------------------------------------------------------------------- illustration


def _check_illus_positive_stuck(data: _Data) -> _Outcome:
    illus = data.illus
    assert illus is not None
    run = illus.runs.get("positive")
    if run is None:
        return _na("the positive policy in the illustration")
    end = np.asarray(run.steps["tip"])[-1]
    to_nominal = float(np.linalg.norm(end - illus.nominal))
    to_true = float(np.linalg.norm(end - illus.target))
    holds = [run.outcome == "stuck", to_nominal < to_true]
    ev = (f"positive: {run.outcome} after {run.duration:.2f} s, ending {1000 * to_nominal:.1f} "
          f"mm from the nominal and {1000 * to_true:.1f} mm from the true target")
    return _Outcome(verdict_all(holds), ev, "",
                    {"outcome": run.outcome, "to_nominal_m": to_nominal, "to_true_m": to_true})


def _check_illus_times(data: _Data) -> _Outcome:
    illus = data.illus
    assert illus is not None
    neg, bell = illus.runs.get("negative"), illus.runs.get("bell")
    if neg is None or bell is None:
        return _na("the negative and bell-shaped policies in the illustration")
    tn, tb = neg.completion_time, bell.completion_time
    holds = [neg.outcome == "success", bell.outcome == "success",
             math.isfinite(tn) and math.isfinite(tb) and tn < tb,
             *(math.isfinite(t) and abs(t - PAPER_TIMES[p]) <= TIME_TOLERANCE * PAPER_TIMES[p]
               for p, t in (("negative", tn), ("bell", tb)))]
    ev = (f"negative {neg.outcome} in {neg.duration:.2f} s, bell {bell.outcome} in "
          f"{bell.duration:.2f} s (paper: {PAPER_TIMES['negative']:g} s and "
          f"{PAPER_TIMES['bell']:g} s); {_count(holds)} checks hold")
    start_d = float(np.linalg.norm(illus.nominal))
    ev += (f"; the robot's target is {1000 * start_d:.1f} mm from the start, negative alpha "
           f"{float(neg.steps['alpha'][0]):.3f} there")
    return _Outcome(verdict_all(holds), ev, "", {"negative_s": tn, "bell_s": tb})


def _check_illus_start(data: _Data) -> _Outcome:
    illus = data.illus
    assert illus is not None
    runs = illus.runs
    if not all(p in runs for p in PAPER_POLICIES):
        return _na("all three policies in the illustration")
    a_pos, a_bell = float(runs["positive"].steps["alpha"][0]), float(runs["bell"].steps["alpha"][0])
    h_neg, f_neg = float(runs["negative"].H[0]), float(runs["negative"].F[0])
    holds = [a_pos == 0.0, a_bell == 0.0, h_neg >= NEAR_ONE, abs(f_neg - PAPER_START_F) <= AROUND]
    ev = (f"at the start: alpha positive {a_pos:.3f}, bell {a_bell:.3f}; negative "
          f"H {h_neg:.3f} (paper: near 1), F {f_neg:.3f} (paper: about {PAPER_START_F:g})")
    ev += (f"; negative alpha {float(runs['negative'].steps['alpha'][0]):.3f}, the robot's "
           f"target {1000 * float(np.linalg.norm(illus.nominal)):.1f} mm from the start")
    return _Outcome(verdict_all(holds), ev, "",
                    {"alpha_positive": a_pos, "alpha_bell": a_bell, "H_negative": h_neg,
                     "F_negative": f_neg})


def _check_illus_friendliness_gap(data: _Data) -> _Outcome:
    illus = data.illus
    assert illus is not None
    neg, bell = illus.runs.get("negative"), illus.runs.get("bell")
    if neg is None or bell is None:
        return _na("the negative and bell-shaped policies in the illustration")
    gap = float(np.mean(bell.F)) - float(np.mean(neg.F))
    holds = [abs(gap - PAPER_F_GAP) <= GAP_TOLERANCE]
    ev = (f"mean friendliness bell {float(np.mean(bell.F)):.3f}, negative "
          f"{float(np.mean(neg.F)):.3f}: difference {gap:+.3f} (paper: {PAPER_F_GAP:g}, within "
          f"{GAP_TOLERANCE:g})")
    return _Outcome(verdict_all(holds), ev, "", {"gap": gap})


def _nearest_step(run: IllustrationRun, target: np.ndarray, distance: float) -> tuple[int, float]:
    """The first step whose tip is nearest `distance` from the (true) target, and its distance."""
    b = np.linalg.norm(np.asarray(run.steps["tip"]) - target, axis=1)
    k = int(np.argmin(np.abs(b - distance)))
    return k, float(b[k])


def _check_illus_110mm(data: _Data) -> _Outcome:
    illus = data.illus
    assert illus is not None
    if not all(p in illus.runs for p in PAPER_POLICIES):
        return _na("all three policies in the illustration")
    parts, where = _Parts(), []
    for p in PAPER_POLICIES:
        run = illus.runs[p]
        k, b = _nearest_step(run, illus.target, ILLUS_MID)
        where.append(f"{p} step {k} at {1000 * b:.1f} mm")
        series = {"alpha": np.asarray(run.steps["alpha"], dtype=float), "H": run.H, "F": run.F}
        # positive and bell: more control to the robot, more help, less friendly;
        # negative: less help, friendlier
        want = {"alpha": 1, "H": 1, "F": -1} if p != "negative" else {"H": -1, "F": 1}
        for name, sign in want.items():
            v0, v1 = float(series[name][0]), float(series[name][k])
            parts.case(f"{p} {name} {v0:.3f} -> {v1:.3f} ({'rises' if sign > 0 else 'falls'})",
                       sign * (v1 - v0) > 0)
    ev = (f"from the start to the step nearest {1000 * ILLUS_MID:g} mm from the target "
          f"({', '.join(where)}): {_count(parts.holds)} trends as the paper says; "
          + "; ".join(n for n, _ in parts.evidence))
    return parts.outcome(ev)


def _check_illus_50mm(data: _Data) -> _Outcome:
    illus = data.illus
    assert illus is not None
    if not all(p in illus.runs for p in PAPER_POLICIES):
        return _na("all three policies in the illustration")
    alpha, where = {}, []
    for p in PAPER_POLICIES:
        k, b = _nearest_step(illus.runs[p], illus.target, ILLUS_NEAR)
        alpha[p] = float(np.asarray(illus.runs[p].steps["alpha"], dtype=float)[k])
        where.append(f"{p} {alpha[p]:.3f} (step {k}, {1000 * b:.1f} mm)")
    parts = _Parts()
    for p in ("negative", "bell"):
        parts.case(f"{p} below {HALF_CONTROL:g}", alpha[p] < HALF_CONTROL)
    parts.case(f"positive above {HALF_CONTROL:g}", alpha["positive"] > HALF_CONTROL)
    for p in ("negative", "bell"):
        parts.case(f"positive above {p}", alpha["positive"] > alpha[p])
    ev = (f"alpha at the step nearest {1000 * ILLUS_NEAR:g} mm from the target: "
          f"{', '.join(where)}; {_count(parts.holds)} checks hold")
    if parts.failing():
        ev += f"; not: {_list(parts.failing())}"
    return parts.outcome(ev, "", alpha)


def _check_illus_stuck_trail(data: _Data) -> _Outcome:
    illus = data.illus
    assert illus is not None
    run = illus.runs.get("positive")
    if run is None:
        return _na("the positive policy in the illustration")
    if run.outcome != "stuck":
        return _Outcome("no", f"positive: {run.outcome} after {run.duration:.2f} s",
                        "The positive policy's illustration run did not end stuck: there is no "
                        "stall window.", {"outcome": run.outcome})
    n = len(run.F)
    t = np.asarray(run.steps["t"], dtype=float) if "t" in run.steps else np.arange(n) * data.dt
    # the final stall window: the last W seconds, from the step the stall began
    window = t >= run.duration - data.stuck_window - _EPS
    F = np.asarray(run.F, dtype=float)[window]
    trail = [bool(f <= -1.0 + _EPS) for f in F]
    if not trail:
        return _na(f"steps in the positive run's last {data.stuck_window:g} s")
    ev = (f"positive stuck after {run.duration:.2f} s; F = -1 at {_count(trail)} steps of its "
          f"final stall window (the last W = {data.stuck_window:g} s; F there from "
          f"{float(F.min()):.3f} to {float(F.max()):.3f})")
    return _Outcome(verdict_all(trail), ev, "", {"steps": len(trail), "at_minus_one": sum(trail)})


# --------------------------------------------------------------------------- the list


def _finding(id: str, section: str, statement: str, rule: str,
             check: Callable[[_Data], _Outcome], needs: str = "sweep") -> Finding:
    return Finding(id=id, section=section, statement=statement, rule=rule, needs=needs,
                   _check=check)


_ALL = ("yes if it holds in every case, partly if in at least half, else no")
_MOST = "yes in more than half of the cases, partly in at least a quarter, else no"
_L5_UNTESTABLE = (
    "A policy's case is untestable when it had no failure there and the tip could not stall "
    f"at the wrong bolt before re-inference: under the stall rule its alpha stays below "
    f"{STALL_ALPHA:g} $at_nominal of its target (the policy with the run's estimates), or no "
    "approach reached its wrong bolt by tau - W (W = $window s; from the run); untestable "
    "when every case is.")

FINDINGS: tuple[Finding, ...] = (
    _finding(
        "success-100-no-autonomy", SECTION_SUCCESS,
        "\"When no autonomy uncertainty was present and the intent uncertainty was not high "
        "(less than L5), three policies achieved a success rate of 100%.\"",
        f"Each policy's success rate is exactly 100 % at autonomy L0, intent L0-L4; cases: "
        f"(condition, policy) cells; {_ALL}. Labelled by construction when the run's config "
        f"makes a failure there impossible (docs/world.md: the stall rule, "
        f"stuck_nominal_radius <= the success radius, and no arrival at a wrong bolt by "
        f"tau - W below L5).",
        _check_all_100_no_autonomy),
    _finding(
        "success-100-negative-bell-with-autonomy", SECTION_SUCCESS,
        "\"The negative and bell-shaped policies continued to have a success rate of 100% "
        "when the autonomy uncertainty increased from L1 to L5.\" (intent < L5)",
        f"Negative and bell success rates exactly 100 % at autonomy L1-L5, intent L0-L4; "
        f"cases: (condition, policy) cells; {_ALL}. Labelled by construction when the run's "
        f"config makes a failure there impossible (the stall rule, and the negative "
        f"policy's alpha below {STALL_ALPHA:g} $at_nominal of the target and within the "
        f"offset, from the run's sigma_a).",
        _check_neg_bell_100),
    _finding(
        "success-positive-under-20", SECTION_SUCCESS,
        "\"The positive policy resulted in the robot's end-effector stuck at the nominal "
        "target due to the autonomy uncertainty and had success rates lower than 20%.\"",
        f"Per condition at autonomy L1-L5, intent L0-L4: the positive success rate is < "
        f"$paper_low % and more than {100 * MAJORITY_FAILURES:g} % of its failures are stalls "
        f"at the nominal target (outcome stuck, end_to_nominal_m $at_nominal); cases: "
        f"conditions; {_ALL}.",
        _check_positive_under_20),
    _finding(
        "success-intent-l5-lowers", SECTION_SUCCESS,
        "\"The L5 intent uncertainty undermined all three policies' success rates.\"",
        "At autonomy L0 (where all three reach 100 % below L5), each policy's success rate "
        f"at intent L5 is at least {100 * UNDERMINED:g} percentage points below its rate at "
        f"L4 (the highest lower level present; \"undermined\"); cases: policies; {_ALL}. "
        f"{_L5_UNTESTABLE}",
        _check_l5_lowers),
    _finding(
        "success-bell-best", SECTION_SUCCESS,
        "\"The bell-shaped policy had the best success rate [in] all conditions.\"",
        "In each condition the bell-shaped policy's success rate is >= the others' (ties "
        "count as best); the positive one where it is the bell-shaped policy (autonomy L0) "
        "and the negative one where both cannot fail (stall rule, autonomy L1-L5) are equal "
        f"by construction and left out; cases: conditions; {_ALL}.",
        _check_bell_best),
    _finding(
        "success-l5-bell-more-successful", SECTION_SUCCESS,
        "\"The L5 intent uncertainty undermined all three policies' success rates, but the "
        "bell-shaped policy was consistently more successful than the other policies.\"",
        "At intent L5, in each autonomy level, the bell-shaped policy's success rate is "
        "strictly above each other policy's (\"consistently\"), except that a tie is allowed "
        "and labelled by construction against positive where it is the bell-shaped policy "
        "(autonomy L0) and where both rates are 100 %; cases: (autonomy level, other "
        f"policy); {_ALL}.",
        _check_l5_bell_more),
    _finding(
        "success-l5-rises-with-autonomy", SECTION_SUCCESS,
        "\"At L5 intent uncertainty, the success rate of applying the negative and "
        "bell-shaped policies increased with the increase of the autonomy uncertainty.\"",
        "At intent L5, for the negative and bell-shaped policies: the rate at the highest "
        "autonomy level is above the rate at the lowest, and the Spearman correlation of "
        f"rate with level is > 0; cases: the two policies; {_ALL}. {_L5_UNTESTABLE}",
        _check_l5_rises_with_autonomy),
    _finding(
        "time-rises-with-uncertainty", SECTION_SUCCESS,
        "\"The completion times of applying three policies increased gradually when "
        "increasing the uncertainty levels.\"",
        "Median completion time (successes; cells with >= $min_box % success, as the paper "
        "shows) rises in more than half of the steps between adjacent levels, along intent "
        f"(fixed autonomy) and along autonomy (fixed intent); cases: (policy, direction); "
        f"{_ALL}.",
        _check_time_rises),
    _finding(
        "time-negative-faster-when-low", SECTION_SUCCESS,
        "\"When both types of uncertainty were low, using the negative policy could "
        "accomplish the task quicker, and their difference was statistically significant.\"",
        "Low = intent and autonomy L0-L1 (the paper's \"less than L2\"); in each such "
        "condition the negative policy's median completion time is below the bell-shaped "
        f"one's with p < $sig (two-sided Mann-Whitney); cases: conditions; {_ALL}.",
        _check_negative_faster_low),
    _finding(
        "time-bell-faster-22-of-36", SECTION_SUCCESS,
        "\"In 22 out of 36 uncertainty conditions, the bell-shaped policy's completion was "
        "shorter.\"",
        "Count the conditions (with both policies' times shown) where the bell-shaped "
        "median completion time is below the negative one's: yes within "
        f"{COUNT_TOLERANCE} of {PAPER_BELL_FASTER[0]} (per {PAPER_BELL_FASTER[1]} "
        "conditions, scaled to the conditions present), partly if otherwise bell is faster "
        "in more than half, else no.",
        _check_bell_faster_count),
    _finding(
        "time-bell-efficient-overall", SECTION_SUCCESS,
        "\"The bell-shaped policy was more efficient in overall.\"",
        "The median completion time over all successful approaches of all conditions is "
        "lower for the bell-shaped than for the negative policy (the paper compares these "
        "two; a pooled Mann-Whitney p is reported, not required).",
        _check_bell_efficient_overall),
    _finding(
        "time-negative-advantage-shrinks", SECTION_SUCCESS,
        "\"The negative policy's advantage becomes smaller with increases of uncertainty in "
        "either intent or autonomy [...] and eventually overpassed its.\"",
        "Cases: the intent rows and autonomy columns whose lowest level has a negative "
        "advantage (the gap, bell minus negative median completion time, > 0); a case holds "
        "when the gap is smaller at the highest level and negative (the negative policy "
        f"slower: \"eventually overpassed\"); {_ALL}; no case at all is no (the premise is "
        "absent).",
        _check_negative_advantage_shrinks),
    _finding(
        "time-larger-steps-at-high-intent", SECTION_SUCCESS,
        "\"Both policies' completion time had larger increases when the intent uncertainty "
        "rose from L3 to L4 and from L4 to L5.\"",
        "For negative and bell, the mean (over autonomy levels) increase of the median "
        "completion time at L3->L4 and at L4->L5 each exceed every earlier step's "
        f"(L0->L1, L1->L2, L2->L3); needs all six intent levels; cases: (policy, step); "
        f"{_ALL}.",
        _check_time_steps_high_intent),
    _finding(
        "help-negative-highest", SECTION_HELPFULNESS,
        "\"Generally, the negative policy had the highest helpfulness across all uncertainty "
        "conditions.\"",
        "\"Generally\" is a majority claim: the negative policy's median helpfulness is "
        f"above both others' in a condition; cases: conditions; {_MOST}.",
        _check_help_negative_highest),
    _finding(
        "help-bell-lowest-in-most", SECTION_HELPFULNESS,
        "\"The bell-shaped policy had the lowest helpfulness in most of the conditions.\"",
        "Conditions where the bell-shaped median helpfulness is <= both others' (ties "
        "count): yes in more than half of the conditions, partly in at least a quarter, "
        "else no.",
        _check_help_bell_lowest),
    _finding(
        "help-positive-equals-bell-no-autonomy", SECTION_HELPFULNESS,
        "\"When no autonomy uncertainty was presented, the positive policy and the "
        "bell-shaped policy had the same helpfulness, which was significantly lower than "
        "the negative policy.\"",
        "At autonomy L0, per intent level: negative's median above bell's with p < $sig; "
        "positive vs bell not significant (p >= $sig: \"the same\") holds by construction "
        "where the two are one policy (sigma_a = 0) and is then labelled so and left out; "
        f"cases: the checks per level; {_ALL}.",
        _check_help_positive_equals_bell),
    _finding(
        "help-autonomy-lowers", SECTION_HELPFULNESS,
        "\"While adding the autonomy uncertainty, the helpfulness of the three policies "
        "became lower.\"",
        "Each policy's median helpfulness at each autonomy level >= L1 is below its value "
        f"at L0 (same intent level); cases: (policy, condition); {_ALL}.",
        _check_help_autonomy_lowers),
    _finding(
        "help-negative-bell-gap-shrinks", SECTION_HELPFULNESS,
        "\"[With autonomy uncertainty] the difference between the negative policy and the "
        "bell-shaped policy was reducing.\"",
        "Negative minus bell median helpfulness is smaller at the highest autonomy level "
        f"than at L0, for each intent level; {_ALL}.",
        _check_help_gap_shrinks),
    _finding(
        "help-positive-bell-same-when-low", SECTION_HELPFULNESS,
        "\"When both uncertainties were low (less than L2), the helpfulness of bell-shaped "
        "and positive policies were not statistically different.\"",
        "At intent and autonomy L0-L1: positive vs bell helpfulness p >= $sig; conditions "
        f"where the two are one policy (autonomy L0) hold by construction and are left out; "
        f"{_ALL}.",
        _check_help_same_low),
    _finding(
        "help-bell-below-positive-at-higher", SECTION_HELPFULNESS,
        "\"The helpfulness of the bell-shaped policy became lower than the positive policy "
        "when increasing the uncertainties.\"",
        "In conditions with autonomy >= L1 outside the low block (intent or autonomy >= L2) "
        f"the bell-shaped median helpfulness is below the positive one's; {_ALL}.",
        _check_help_bell_below_positive),
    _finding(
        "help-autonomy-widens-spread", SECTION_HELPFULNESS,
        "\"The autonomy uncertainty greatly increased the distribution variance of the "
        "helpfulness.\"",
        f"\"Greatly\" = the mean interquartile range at autonomy L1-L5 is at least "
        f"{SPREAD_FACTOR:g} x the IQR at L0; cases: (policy, intent level); {_ALL}.",
        _check_help_spread),
    _finding(
        "friend-bell-highest-significant", SECTION_FRIENDLINESS,
        "\"Among all the uncertainty conditions, the bell-shaped policy had the highest "
        "friendliness, and its friendliness was statistically different from others.\"",
        "In each condition the bell-shaped median friendliness is above the other policy's "
        "with p < $sig, for negative everywhere and for positive at autonomy >= L1 (the "
        "paper itself says positive = bell at L0); cases: (condition, policy); "
        f"{_ALL}.",
        _check_friend_bell_highest),
    _finding(
        "friend-positive-equals-bell-no-autonomy", SECTION_FRIENDLINESS,
        "\"When no autonomy uncertainty was presented, the positive policy and the "
        "bell-shaped policy had the same friendliness. Both [...] slightly higher than the "
        "negative policy, and this difference was statistically significant.\"",
        "At autonomy L0: bell's median above negative's with p < $sig at every intent "
        f"level, and by less than {SLIGHT:g} (\"slightly\") at intent L0-L1 only (the more "
        "specific \"small but grew larger when the intent uncertainty was high\"); positive "
        "vs bell p >= $sig holds by construction where the two are one policy and is then "
        f"labelled so and left out; cases: the checks; {_ALL}.",
        _check_friend_positive_equals_bell),
    _finding(
        "friend-autonomy-drops-positive", SECTION_FRIENDLINESS,
        "\"Presence of the autonomy uncertainty could cause great drops to the positive "
        "policy's friendliness, however, continuously increasing the autonomy uncertainty "
        "only led to mild decreases.\"",
        f"Per intent level: the positive median friendliness drops by >= {GREAT:g} from "
        "autonomy L0 to the next level, and every later step's decline is smaller than "
        f"that drop; cases: the two checks per level; {_ALL}.",
        _check_friend_autonomy_drops_positive),
    _finding(
        "friend-negative-bell-flat-with-autonomy", SECTION_FRIENDLINESS,
        "\"The friendliness decreases of the negative and bell-shaped policies were hardly "
        "observable when only increasing the autonomy uncertainty at lower levels of intent "
        "uncertainty (L4 or lower).\"",
        f"For negative and bell at intent L0-L4: the median's largest decline from autonomy "
        f"L0 to any higher level is below {HARDLY:g}; cases: (policy, intent); {_ALL}.",
        _check_friend_flat_neg_bell),
    _finding(
        "friend-positive-least-friendly", SECTION_FRIENDLINESS,
        "\"This made the positive policy significantly unfriendly compared to the other "
        "policies.\" (with autonomy uncertainty)",
        "At autonomy >= L1 the positive median friendliness is below bell's and negative's, "
        "each with p < $sig (positive vs negative by an extra two-sided Mann-Whitney U); "
        f"cases: (condition, other policy); {_ALL}.",
        _check_friend_positive_least),
    _finding(
        "friend-larger-declines-at-high-intent", SECTION_FRIENDLINESS,
        "\"Three policies' friendliness had larger declines when the intent uncertainty rose "
        "from L3 to L4 and from L4 to L5.\"",
        "For each policy, the mean (over autonomy levels) decline of median friendliness at "
        "L3->L4 and at L4->L5 each exceed every earlier step's; needs all six intent "
        f"levels; cases: (policy, step); {_ALL}.",
        _check_friend_steps_high_intent),
    _finding(
        "friend-bell-advantage-grows-with-intent", SECTION_FRIENDLINESS,
        "\"When the uncertainties were low, the friendliness advantage of the bell-shaped "
        "policy was small but grew larger when the intent uncertainty was high.\"",
        f"Bell minus negative median friendliness is below {SLIGHT:g} in magnitude at the "
        "lowest condition, and larger at the highest intent level than at the lowest, for "
        f"each autonomy level; {_ALL}.",
        _check_friend_advantage_grows),
    _finding(
        "illus-positive-stuck", SECTION_ILLUSTRATION,
        "\"When using the positive policy, the approaching task failed with the end effector "
        "stuck at the nominal target.\"",
        f"The positive policy's illustration run ends stuck, closer to the nominal than to "
        f"the true target; {_ALL}.",
        _check_illus_positive_stuck, "illustration"),
    _finding(
        "illus-negative-faster-than-bell", SECTION_ILLUSTRATION,
        "\"Applying the negative and bell-shaped policies successfully accomplished the "
        "task, and the negative policy (8.1s) had a shorter completion time than the "
        "bell-shaped policy (8.8s).\"",
        f"Checks: both succeed; negative faster than bell; each time within "
        f"{100 * TIME_TOLERANCE:g} % of the paper's {PAPER_TIMES['negative']:g} s and "
        f"{PAPER_TIMES['bell']:g} s; {_ALL}.",
        _check_illus_times, "illustration"),
    _finding(
        "illus-start-step", SECTION_ILLUSTRATION,
        "\"The positive and bell-shaped policies both assigned 0 to the robotic agent [at "
        "the start] [...] the negative policy had the final motion command along the robotic "
        "agent's input, which resulted in helpfulness near 1 [...] the robotic agent's "
        "friendliness was around 0.5.\"",
        f"At the first step: positive and bell alpha = 0; negative H >= {NEAR_ONE:g}; "
        f"negative F within {AROUND:g} of {PAPER_START_F:g}; {_ALL}.",
        _check_illus_start, "illustration"),
    _finding(
        "illus-110mm-trends", SECTION_ILLUSTRATION,
        "\"From the start point to the point 110 mm away, more control power was assigned to "
        "the robotic agent by the positive and bell-shaped policy. Consequently, the robotic "
        "agent became more helpful [...] friendliness gradually reduced. In contrast, the "
        "robotic agent's helpfulness with the negative policy was reducing, but its "
        "friendliness was increasing.\"",
        f"From the first step to the step nearest {1000 * ILLUS_MID:g} mm from the target: "
        "positive and bell alpha and H rise and F falls; negative H falls and F rises; cases: "
        f"the eight trends; {_ALL}.",
        _check_illus_110mm, "illustration"),
    _finding(
        "illus-50mm-returned", SECTION_ILLUSTRATION,
        "\"When the end effector was 50 mm away from the target, it followed the robotic agent "
        "completely [...] due to the assertion of the positive policy. [...] In contrast, the "
        "negative and bell-shaped policies had returned a majority of the control power to "
        "the human operator at this close range.\"",
        f"At the step nearest {1000 * ILLUS_NEAR:g} mm from the target: negative and bell "
        f"alpha < {HALF_CONTROL:g} (a majority of the control to the human), positive alpha > "
        f"{HALF_CONTROL:g} and above both others'; cases: the five checks; {_ALL}.",
        _check_illus_50mm, "illustration"),
    _finding(
        "illus-friendliness-gap-small", SECTION_ILLUSTRATION,
        "\"The bell-shaped policy's trajectory was much closer to the human's than the "
        "negative policy [...], but their friendliness difference was only 0.1.\" "
        "(Discussion/Friendliness and Helpfulness, on Fig. 15)",
        f"Mean friendliness of bell minus negative in the illustration within "
        f"{GAP_TOLERANCE:g} of {PAPER_F_GAP:g}.",
        _check_illus_friendliness_gap, "illustration"),
    _finding(
        "help-bell-different-from-others", SECTION_DISCUSSION,
        "\"In the simulation, the bell-shaped policy's helpfulness was statistically "
        "different from others.\"",
        "A majority claim over the comparisons of bell with negative in each condition and "
        "with positive outside autonomy L0 (equal by construction there, labelled so) and "
        "outside the low block (intent and autonomy L0-L1, where the more specific \"not "
        "statistically different\" stands); a comparison holds when helpfulness differs "
        f"with p < $sig; {_MOST}.",
        _check_help_bell_different),
    _finding(
        "illus-stuck-trail-minus-one", SECTION_DISCUSSION,
        "\"During this stuck time, the friendliness kept measuring -1 according to the "
        "definition as the friendliness trail shown in Fig. 15b.\"",
        "In the illustration, every step of the positive policy's final stall window (the "
        f"last W = $window s before it ended stuck) has F = -1; cases: those steps; {_ALL}; "
        "no when it did not end stuck.",
        _check_illus_stuck_trail, "illustration"),
)
"""Every finding, in the paper's order."""


def finding_ids() -> list[str]:
    """The ids of `FINDINGS`, in order."""
    return [f.id for f in FINDINGS]


def evaluate_findings(metrics: pd.DataFrame, compare: CompareResult,
                      illustration: Illustration | None,
                      findings: Sequence[Finding] = FINDINGS,
                      config: Config | None = None, world: World | None = None
                      ) -> list[FindingResult]:
    """Evaluate every finding on one table, its compare result and the illustration.

    `config` gives the run's trial rules (stuck rule, window, radii: the untestable
    checks and the by-construction derivations); default the documented defaults.
    `world` gives the run's estimates (its manifest's calibration); default the table's
    recorded `sigma_n`/`sigma_a`, else what the config gives (`world_for`).
    """
    data = _Data(metrics, compare, illustration, config, world)
    return [f._result(data) for f in findings]
