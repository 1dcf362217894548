"""The paper's experiment findings as data, evaluated on experiment sessions.

Each `ExperimentFinding` is one statement of the paper's "Results of the
Experiments" (and of the Discussion where it speaks of the experiments):
an id, the statement, a rule generated from the parameters it uses (the
experiment thresholds `stats.exp_thresholds`, the condition table of
`[experiment]`, and the module constants below), and an evaluation over the
`ExperimentData` of `sbc_cli.stats.experiment`. Results are the
simulation findings' `FindingResult`s, so `sbc check`, its JSON and the
report list both kinds alike.

The verdict rules are those of the simulation findings (docs/findings.md):
a claim over a set of cases is "yes" when it holds in all of them, "partly"
in at least half, "no" otherwise; "most" is more than half. "Significant"
is p < exp_thresholds[1] (the paper's circle, 0.05) and "highly
significant" p < exp_thresholds[0] (its dot, 0.01), two-sided Mann-Whitney
U against the bell-shaped policy per condition. Medians compare the
policies. "Low" and "high" uncertainty are the smaller and larger wrong-
target period and autonomy offset among the configured conditions. A
claim whose test cannot reach its threshold with the sample sizes present
(the smallest possible Mann-Whitney p is not below it) is "untestable".
The comparison with simulations uses rows at the experiment's own levels:
the inputs' when they hold them, else the small simulation `sbc check` runs
(`sbc_cli.check.levels`) and hands in. This module evaluates; it must not
read files, run anything or print.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from scipy.special import comb

from sbc_cli.check.levels import LEVELS_SEED, LEVELS_SETS, LevelsRun, levels_rows, rate
from sbc_cli.check.rules import VERDICTS, FindingResult, verdict_all, verdict_most
from sbc_cli.check.tolerances import PAPER_POLICIES, SLIGHT
from sbc_cli.config import Config
from sbc_cli.stats.experiment import SCORE_MEASURES, ExperimentData
from sbc_cli.stats.groups import kruskal_wallis

__all__ = [
    "EXPERIMENT_FINDINGS",
    "ExperimentFinding",
    "evaluate_experiment_findings",
    "experiment_finding_ids",
    "min_mannwhitney_p",
]

SECTION_SUCCESS = "Results of the Experiments/Success Rate and Completion Time"
SECTION_HELPFULNESS = "Results of the Experiments/Helpfulness"
SECTION_FRIENDLINESS = "Results of the Experiments/Friendliness"
SECTION_QUESTIONNAIRE = "Results of the Experiments/Questionnaires"
SECTION_DISCUSSION = "Discussion/Simulations and Experiments"

UNTESTABLE = "untestable" if "untestable" in VERDICTS else "n/a"
"""The verdict of a claim the data cannot test (the lead's verdict where it exists)."""

PAPER_BELL_OVER_NEGATIVE = 0.06
"""The paper: bell's success rate "was higher by 6% than the negative policy on average"."""
CLOSE = 2.0
"""A margin "by 6 %" reproduces up to CLOSE times the paper's 6 points (negative stays close)."""
GREATLY = 0.20
""""Greatly higher": at least 20 points (the gap the paper hides boxes at in simulations)."""
PAPER_POSITIVE_LOW = 0.37
"""The paper: the positive policy's success rate was "as low as 37%" in two settings."""
LOW_MARGIN = 0.10
"""A rate counts as "as low as 37 %" up to 10 points above it."""
SMALL = SLIGHT
"""A "small" friendliness change: below the simulation findings' `SLIGHT` (0.1)."""
PAPER_NEGATIVE_HIGHEST = (3, 4)
"""The paper: the negative policy had the highest helpfulness "in three uncertainty
conditions" of four."""
POLICIES = PAPER_POLICIES


# --------------------------------------------------------------------------- the data view


def min_mannwhitney_p(n1: int, n2: int) -> float:
    """The smallest two-sided p an exact Mann-Whitney U test of n1 vs n2 values can give."""
    if n1 < 1 or n2 < 1:
        return 1.0
    return min(1.0, 2.0 / float(comb(n1 + n2, n1, exact=True)))


@dataclass(frozen=True)
class _Cell:
    n: int
    rate: float
    time: float
    n_time: int
    help: float
    friend: float


def _bool(s: pd.Series) -> np.ndarray:
    return s.map(lambda v: str(v).strip().lower() in ("true", "1", "1.0")).to_numpy(dtype=bool)


class _View:
    """Per-condition, per-policy summaries and test lookups shared by the findings."""

    def __init__(self, ed: ExperimentData, config: Config, sim: pd.DataFrame | None,
                 levels: LevelsRun | None = None):
        self.ed = ed
        self.config = config
        self.t_strong, self.t_sig = (float(t) for t in config.stats.exp_thresholds)
        self.sim = sim
        self.levels = levels
        self.cells: dict[tuple[str, str], _Cell] = {}
        self.samples: dict[tuple[str, str, str], np.ndarray] = {}
        rows = ed.rows
        if len(rows):
            for (c, p), g in rows.groupby(["condition", "policy"], sort=False):
                ok = _bool(g["success"])
                t = pd.to_numeric(g["completion_time"], errors="coerce")[ok].dropna()
                h = pd.to_numeric(g["helpfulness"], errors="coerce").dropna()
                f = pd.to_numeric(g["friendliness"], errors="coerce").dropna()
                key = (str(c), str(p))
                self.cells[key] = _Cell(len(g), float(ok.mean()), _med(t), len(t), _med(h),
                                        _med(f))
                still = pd.to_numeric(g["standstill_s"], errors="coerce").dropna() \
                    if "standstill_s" in g.columns else pd.Series(dtype=float)
                for m, v in (("completion_time", t), ("helpfulness", h), ("friendliness", f),
                             ("standstill_s", still)):
                    self.samples[(*key, m)] = v.to_numpy(dtype=float)
        for (c, p), g in (ed.scores.groupby(["condition", "policy"], sort=False)
                          if len(ed.scores) else []):
            for m in SCORE_MEASURES:
                self.samples[(str(c), str(p), m)] = \
                    pd.to_numeric(g[m], errors="coerce").dropna().to_numpy(dtype=float)
        self.tests: dict[tuple[str, str, str], float] = {}
        for cmp in (ed.compare, ed.score_compare):
            if cmp is not None and len(cmp.tests):
                for r in cmp.tests.to_dict(orient="records"):
                    v = r.get("p_adjusted")
                    self.tests[(str(r["condition"]), str(r["measure"]), str(r["policy"]))] = \
                        float(v) if v is not None and not pd.isna(v) else math.nan
        self.conditions = [c for c in ed.conditions
                           if all((c, p) in self.cells for p in POLICIES)]
        self.score_conditions = [c for c in ed.conditions if all(
            len(self.samples.get((c, p, SCORE_MEASURES[0]), [])) for p in POLICIES)]

    def cell(self, c: str, p: str) -> _Cell:
        return self.cells[(c, p)]

    def p(self, c: str, measure: str, policy: str) -> float:
        return self.tests.get((c, measure, policy), math.nan)

    def testable(self, c: str, measure: str, policy: str, threshold: float) -> bool:
        a = self.samples.get((c, policy, measure), np.empty(0))
        b = self.samples.get((c, "bell", measure), np.empty(0))
        return min_mannwhitney_p(len(a), len(b)) < threshold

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


def _med(v: pd.Series) -> float:
    return float(v.median()) if len(v) else math.nan


# --------------------------------------------------------------------------- formatting


@dataclass(frozen=True)
class _Outcome:
    verdict: str
    evidence: str
    explanation: str = ""
    details: dict[str, Any] = field(default_factory=dict)


def _pct(r: float) -> str:
    return "-" if not math.isfinite(r) else f"{100 * r:.0f} %"


def _f(v: float, spec: str = ".3f") -> str:
    return "-" if not math.isfinite(v) else format(v, spec)


def _pv(p: float) -> str:
    return "no test" if not math.isfinite(p) else f"p={p:.2g}"


def _count(holds: Sequence[bool]) -> str:
    return f"{sum(bool(h) for h in holds)}/{len(holds)}"


def _na(what: str) -> _Outcome:
    return _Outcome("n/a", f"no data: {what}", f"the experiment data lacks {what}")


def _cases(verdict: str, what: str, cases: list[tuple[str, bool]]) -> _Outcome:
    """The outcome of a claim over named cases: evidence lists them, the failures explain."""
    holds = [h for _, h in cases]
    failed = [name for name, h in cases if not h]
    ev = f"{what}: holds in {_count(holds)} (" + "; ".join(name for name, _ in cases) + ")"
    expl = ("did not hold: " + "; ".join(failed)) if failed else ""
    return _Outcome(verdict, ev, expl, {"cases": len(cases), "holding": sum(holds)})


def _all(what: str, cases: list[tuple[str, bool]]) -> _Outcome:
    return _cases(verdict_all([h for _, h in cases]), what, cases)


# --------------------------------------------------------------------------- success and time


def _check_bell_most_successful(v: _View) -> _Outcome:
    if not v.conditions:
        return _na("conditions with all three policies")
    cases = []
    for c in v.conditions:
        b = v.cell(c, "bell").rate
        best = max(v.cell(c, p).rate for p in ("positive", "negative"))
        cases.append((f"{c}: bell {_pct(b)}, best other {_pct(best)}", b >= best))
    return _all("bell's success rate >= both others'", cases)


def _mean_gap(v: _View, other: str) -> float:
    return float(np.mean([v.cell(c, "bell").rate - v.cell(c, other).rate
                          for c in v.conditions]))


def _check_bell_over_negative(v: _View) -> _Outcome:
    if not v.conditions:
        return _na("conditions with all three policies")
    gap = _mean_gap(v, "negative")
    top = CLOSE * PAPER_BELL_OVER_NEGATIVE
    verdict = "yes" if 0 < gap <= top else "partly" if gap > top else "no"
    ev = (f"bell minus negative success rate, mean over {len(v.conditions)} conditions: "
          f"{100 * gap:+.1f} points (paper +{100 * PAPER_BELL_OVER_NEGATIVE:g})")
    expl = "" if verdict == "yes" else (
        f"the gap is above {100 * top:g} points: negative is not close to bell" if gap > top
        else "bell is not above negative on average")
    return _Outcome(verdict, ev, expl, {"mean_gap": gap})


def _check_bell_greatly_over_positive(v: _View) -> _Outcome:
    if not v.conditions:
        return _na("conditions with all three policies")
    gap = _mean_gap(v, "positive")
    verdict = "yes" if gap >= GREATLY else "partly" if gap > 0 else "no"
    ev = (f"bell minus positive success rate, mean over {len(v.conditions)} conditions: "
          f"{100 * gap:+.1f} points")
    expl = "" if verdict == "yes" else f"the gap is below {100 * GREATLY:g} points"
    return _Outcome(verdict, ev, expl, {"mean_gap": gap})


def _check_positive_as_low(v: _View) -> _Outcome:
    if not v.conditions:
        return _na("conditions with all three policies")
    limit = PAPER_POSITIVE_LOW + LOW_MARGIN
    rates = {c: v.cell(c, "positive").rate for c in v.conditions}
    low = [c for c, r in rates.items() if r <= limit]
    lowest = [c for c in v.conditions
              if rates[c] <= min(v.cell(c, p).rate for p in ("negative", "bell"))]
    k = len(low)
    verdict = "yes" if k >= 2 and len(lowest) == len(v.conditions) else \
        "partly" if k >= 1 or len(lowest) == len(v.conditions) else "no"
    ev = ("positive's success rate: " + ", ".join(f"{c} {_pct(r)}" for c, r in rates.items())
          + f"; <= {_pct(limit)} in {k} condition(s); the lowest of the three in "
          f"{len(lowest)}/{len(v.conditions)}")
    return _Outcome(verdict, ev, "" if verdict == "yes" else
                    f"{k} condition(s) at or below {_pct(limit)} (need 2); lowest in "
                    f"{len(lowest)} of {len(v.conditions)}", {"low": k})


def _check_positive_fast(v: _View) -> _Outcome:
    conds = [c for c in v.conditions if all(v.cell(c, p).n_time for p in POLICIES)]
    if not conds:
        return _na("conditions where every policy has a success")
    cases = []
    for c in conds:
        t = {p: v.cell(c, p).time for p in POLICIES}
        cases.append((f"{c}: positive {_f(t['positive'], '.1f')} s, negative "
                      f"{_f(t['negative'], '.1f')} s, bell {_f(t['bell'], '.1f')} s",
                      t["positive"] <= min(t["negative"], t["bell"])))
    return _all("positive's median completion time the lowest", cases)


def _check_negative_slower(v: _View) -> _Outcome:
    conds = [c for c in v.conditions if v.cell(c, "negative").n_time and
             v.cell(c, "bell").n_time]
    if not conds:
        return _na("successes of the negative and bell-shaped policies")
    testable = [c for c in conds if v.testable(c, "completion_time", "negative", v.t_sig)]
    if not testable:
        return _Outcome(UNTESTABLE, "too few successes for a Mann-Whitney p below "
                        f"{v.t_sig:g} in any condition",
                        "sample sizes: " + ", ".join(
                            f"{c} {v.cell(c, 'negative').n_time} vs {v.cell(c, 'bell').n_time}"
                            for c in conds))
    cases = []
    for c in testable:
        n, b, p = v.cell(c, "negative").time, v.cell(c, "bell").time, \
            v.p(c, "completion_time", "negative")
        cases.append((f"{c}: negative {_f(n, '.1f')} s vs bell {_f(b, '.1f')} s, {_pv(p)}",
                      n > b and math.isfinite(p) and p < v.t_sig))
    return _all("negative slower than bell and significantly so", cases)


def _spread(v: _View, policy: str, value: Callable[[_Cell], float]) -> float:
    vals = [value(v.cell(c, policy)) for c in v.conditions]
    vals = [x for x in vals if math.isfinite(x)]
    return max(vals) - min(vals) if len(vals) > 1 else math.nan


def _check_bell_stable(v: _View) -> _Outcome:
    if len(v.conditions) < 2:
        return _na("two conditions with all three policies")
    cases = []
    for name, value, unit in (("success rate", lambda c: c.rate, 100.0),
                              ("median completion time", lambda c: c.time, 1.0)):
        b = _spread(v, "bell", value)
        for p in ("positive", "negative"):
            o = _spread(v, p, value)
            cases.append((f"{name} range over conditions: bell {_f(unit * b, '.1f')} vs {p} "
                          f"{_f(unit * o, '.1f')}", math.isfinite(b) and math.isfinite(o)
                          and b <= o))
    return _all("bell's range over the conditions the smallest", cases)


def _trend(v: _View, policy: str, axis: str, value: Callable[[_Cell], float], up: bool,
           what: str, fmt: Callable[[float], str] = _pct) -> _Outcome:
    pairs = v.steps(axis)
    if not pairs:
        return _na(f"two conditions that differ only in {axis} uncertainty")
    cases = []
    for lo, hi in pairs:
        a, b = value(v.cell(lo, policy)), value(v.cell(hi, policy))
        cases.append((f"{lo} {fmt(a)} -> {hi} {fmt(b)}", b > a if up else b < a))
    return _all(f"{policy}'s {what} {'rises' if up else 'falls'} with {axis} uncertainty",
                cases)


def _check_positive_low_autonomy(v: _View) -> _Outcome:
    return _trend(v, "positive", "autonomy", lambda c: c.rate, up=False, what="success rate")


def _check_negative_intent(v: _View) -> _Outcome:
    return _trend(v, "negative", "intent", lambda c: c.rate, up=False, what="success rate")


# --------------------------------------------------------------------------- helpfulness


def _highest(v: _View, policy: str, value: Callable[[_Cell], float], lowest: bool = False
             ) -> list[tuple[str, bool]]:
    cases = []
    for c in v.conditions:
        mine = value(v.cell(c, policy))
        others = [value(v.cell(c, p)) for p in POLICIES if p != policy]
        ok = mine <= min(others) if lowest else mine >= max(others)
        cases.append((f"{c}: {policy} {_f(mine)}, others "
                      + "/".join(_f(o) for o in others), ok))
    return cases


def _check_help_negative_highest_three(v: _View) -> _Outcome:
    if not v.conditions:
        return _na("conditions with all three policies")
    cases = _highest(v, "negative", lambda c: c.help)
    k, n = sum(h for _, h in cases), len(cases)
    want, of = PAPER_NEGATIVE_HIGHEST
    expected = want * n / of
    off = abs(k - expected)  # exactly three of four: yes; one off (two or four): partly
    verdict = "yes" if off <= 0.5 else "partly" if off <= 1.0 else "no"
    return _cases(verdict, f"negative's median helpfulness the highest (ties count) in {k} of "
                  f"{n} conditions (paper: {want} of {of}, {expected:g} here)", cases)


def _not_significant(v: _View, measure: str, policy: str) -> list[tuple[str, bool]]:
    return [(f"{c}: {_pv(v.p(c, measure, policy))}",
             math.isfinite(v.p(c, measure, policy)) and v.p(c, measure, policy) >= v.t_sig)
            for c in v.conditions]


def _check_help_negative_mostly_same(v: _View) -> _Outcome:
    if not v.conditions:
        return _na("conditions with all three policies")
    cases = _not_significant(v, "helpfulness", "negative")
    k = sum(h for _, h in cases)
    return _cases(verdict_most(k, len(cases)), "negative vs bell helpfulness not significant",
                  cases)


def _check_help_positive_same(v: _View) -> _Outcome:
    if not v.conditions:
        return _na("conditions with all three policies")
    return _all("positive vs bell helpfulness not significant",
                _not_significant(v, "helpfulness", "positive"))


def _check_help_spread(v: _View) -> _Outcome:
    if len(v.conditions) < 2:
        return _na("two conditions with all three policies")
    r = {p: _spread(v, p, lambda c: c.help) for p in POLICIES}
    text = ", ".join(f"{p} {_f(x)}" for p, x in r.items())
    return _all(f"range of the median helpfulness over conditions ({text})", [
        ("bell's the smallest", r["bell"] <= min(r["positive"], r["negative"])),
        ("negative's the largest", r["negative"] >= max(r["positive"], r["bell"]))])


def _check_help_negative_falls(v: _View) -> _Outcome:
    pairs = v.steps("intent") + v.steps("autonomy")
    if not pairs:
        return _na("conditions that differ in one uncertainty")
    h = {c: v.cell(c, "negative").help for c in v.conditions}
    cases = [(f"{lo} {_f(h[lo])} -> {hi} {_f(h[hi])}", h[hi] < h[lo]) for lo, hi in pairs]
    both = [c for c in v.conditions if all(c in (hi for _, hi in v.steps(a))
                                           for a in ("intent", "autonomy"))]
    if both:
        c = both[0]
        cases.append((f"lowest at {c} (both high)", h[c] <= min(h.values())))
    return _all("negative's median helpfulness falls with either uncertainty", cases)


def _check_help_positive_low_autonomy(v: _View) -> _Outcome:
    return _trend(v, "positive", "autonomy", lambda c: c.help, up=False,
                  what="median helpfulness", fmt=_f)


# --------------------------------------------------------------------------- friendliness


def _check_friend_bell_best(v: _View) -> _Outcome:
    if not v.conditions:
        return _na("conditions with all three policies")
    cases = []
    untestable = []
    for c in v.conditions:
        f = {p: v.cell(c, p).friend for p in POLICIES}
        ps = {p: v.p(c, "friendliness", p) for p in ("positive", "negative")}
        if not all(v.testable(c, "friendliness", p, v.t_sig) for p in ps):
            untestable.append(c)
            continue
        ok = f["bell"] >= max(f["positive"], f["negative"]) and all(
            math.isfinite(p) and p < v.t_sig for p in ps.values())
        cases.append((f"{c}: bell {_f(f['bell'])} vs positive {_f(f['positive'])} "
                      f"({_pv(ps['positive'])}), negative {_f(f['negative'])} "
                      f"({_pv(ps['negative'])})", ok))
    if not cases:
        return _Outcome(UNTESTABLE, f"too few approaches for p < {v.t_sig:g} in "
                        f"{', '.join(untestable)}", "more approaches per condition are needed")
    return _all("bell the most friendly, significantly against both", cases)


def _check_friend_negative_least(v: _View) -> _Outcome:
    if not v.conditions:
        return _na("conditions with all three policies")
    return _all("negative's median friendliness the lowest",
                _highest(v, "negative", lambda c: c.friend, lowest=True))


def _check_friend_bell_stable(v: _View) -> _Outcome:
    if len(v.conditions) < 2:
        return _na("two conditions with all three policies")
    r = {p: _spread(v, p, lambda c: c.friend) for p in POLICIES}
    return _all("range of the median friendliness over conditions", [
        (f"bell {_f(r['bell'])} vs {p} {_f(r[p])}", r["bell"] <= r[p])
        for p in ("positive", "negative")])


def _check_friend_positive_autonomy(v: _View) -> _Outcome:
    return _trend(v, "positive", "autonomy", lambda c: c.friend, up=False,
                  what="median friendliness", fmt=_f)


def _check_friend_positive_intent(v: _View) -> _Outcome:
    return _trend(v, "positive", "intent", lambda c: c.friend, up=True,
                  what="median friendliness", fmt=_f)


def _check_friend_negative_autonomy(v: _View) -> _Outcome:
    pairs = v.steps("autonomy")
    if not pairs:
        return _na("two conditions that differ only in autonomy uncertainty")
    cases = []
    for lo, hi in pairs:
        a, b = v.cell(lo, "negative").friend, v.cell(hi, "negative").friend
        cases.append((f"{lo} {_f(a)} -> {hi} {_f(b)}", 0 < b - a < SMALL))
    return _all(f"negative's median friendliness rises a little (by less than {SMALL:g}) "
                "with autonomy uncertainty", cases)


# --------------------------------------------------------------------------- questionnaires


def _portion(m: str) -> str:
    return m.replace("_score", " portion")


def _pooled_medians(v: _View, measure: str) -> dict[str, float] | None:
    """Each policy's median score over all conditions, or None when one has none."""
    med = {p: float(np.median(x)) if len(x := v.pooled(p, measure)) else math.nan
           for p in POLICIES}
    return med if all(math.isfinite(x) for x in med.values()) else None


def _check_quest_bell_highest(v: _View) -> _Outcome:
    if not len(v.ed.scores):
        return _na("questionnaires")
    cases = []
    for m in SCORE_MEASURES:
        med = _pooled_medians(v, m)
        if med is None:
            continue
        cases.append((f"{_portion(m)}: " + ", ".join(f"{p} {x:g}" for p, x in med.items()),
                      med["bell"] >= max(med["positive"], med["negative"])))
    if not cases:
        return _na("questionnaires of all three policies")
    return _all("bell's median score the highest (all conditions pooled)", cases)


def _per_condition_p(v: _View, policy: str, lo: float, hi: float, what: str) -> _Outcome:
    """A majority claim over (condition, portion): lo <= p < hi, bell vs `policy`.

    A case whose sample sizes cannot give p < hi is untestable; with none testable the
    finding is.
    """
    conds = [c for c in v.scored("bell") if c in v.scored(policy)]
    if not conds:
        return _na(f"questionnaires of the bell-shaped and the {policy} policy in one condition")
    cases, untestable = [], []
    for c in conds:
        for m in SCORE_MEASURES:
            a, b = v.samples[(c, policy, m)], v.samples[(c, "bell", m)]
            if min_mannwhitney_p(len(a), len(b)) >= hi:
                untestable.append(f"{c} {_portion(m)} {len(a)} vs {len(b)}")
                continue
            p = v.p(c, m, policy)
            cases.append((f"{c} {_portion(m)}: {_pv(p)}", math.isfinite(p) and lo <= p < hi))
    if not cases:
        return _Outcome(UNTESTABLE, f"too few questionnaires for p < {hi:g}: "
                        f"{', '.join(untestable)}",
                        "the smallest possible Mann-Whitney p is not below the threshold")
    out = _cases(verdict_most(sum(h for _, h in cases), len(cases)), what, cases)
    if untestable:
        out = _Outcome(out.verdict, out.evidence + "; untestable (sample sizes): "
                       + ", ".join(untestable), out.explanation,
                       {**out.details, "untestable": untestable})
    return out


def _check_quest_negative_moderate(v: _View) -> _Outcome:
    return _per_condition_p(v, "negative", v.t_strong, v.t_sig,
                            f"bell vs negative scores moderately different ({v.t_strong:g} <= "
                            f"p < {v.t_sig:g}) per condition and portion")


def _check_quest_positive_significant(v: _View) -> _Outcome:
    return _per_condition_p(v, "positive", 0.0, v.t_strong,
                            f"bell vs positive scores different with p < {v.t_strong:g} per "
                            "condition and portion")


def _check_quest_bell_similar(v: _View) -> _Outcome:
    conds = v.scored("bell")
    if len(conds) < 2:
        return _na("questionnaires of the bell-shaped policy in two conditions")
    cases = []
    for m in SCORE_MEASURES:
        r = kruskal_wallis([v.samples[(c, "bell", m)] for c in conds])
        cases.append((f"{_portion(m)}: Kruskal-Wallis H {_f(r.statistic, '.2f')}, {_pv(r.p)} "
                      f"over {len(conds)} conditions (n {'/'.join(map(str, r.sizes))})",
                      r.tested and r.p >= v.t_sig))
    return _all(f"bell's scores not significantly different across conditions (p >= "
                f"{v.t_sig:g})", cases)


def _check_quest_positive_hh_lowest(v: _View) -> _Outcome:
    conds, hh = v.scored("positive"), v.highest()
    if hh is None or hh not in conds or len(conds) < 2:
        return _na("questionnaires of the positive policy in the high-high condition and "
                   "another")
    cases = []
    for m in SCORE_MEASURES:
        med = {c: float(np.median(v.samples[(c, "positive", m)])) for c in conds}
        others = {c: x for c, x in med.items() if c != hh}
        cases.append((f"{_portion(m)}: {hh} {med[hh]:g}, "
                      + ", ".join(f"{c} {x:g}" for c, x in others.items()),
                      med[hh] <= min(others.values())))
    return _all(f"positive's median score in {hh} the lowest of its conditions (ties count)",
                cases)


def _check_quest_negative_low_autonomy(v: _View) -> _Outcome:
    pairs = v.steps("autonomy", v.scored("negative"))
    if not pairs:
        return _na("questionnaires of the negative policy in two conditions that differ only "
                   "in autonomy uncertainty")
    cases = []
    for lo, hi in pairs:
        for m in SCORE_MEASURES:
            a = float(np.median(v.samples[(lo, "negative", m)]))
            b = float(np.median(v.samples[(hi, "negative", m)]))
            cases.append((f"{_portion(m)}: {lo} {a:g} vs {hi} {b:g}", a > b))
    return _all("negative's median score higher at the low autonomy offset than at the high "
                "one", cases)


def _check_quest_positive_lowest(v: _View) -> _Outcome:
    if not v.score_conditions:
        return _na("questionnaires of all three policies in one condition")
    cases = []
    for c in v.score_conditions:
        for m in SCORE_MEASURES:
            med = {p: float(np.median(v.samples[(c, p, m)])) for p in POLICIES}
            cases.append((f"{c} {_portion(m)}: positive {med['positive']:g}, others "
                          f"{med['negative']:g}/{med['bell']:g}",
                          med["positive"] <= min(med["negative"], med["bell"])))
    return _all("positive's median score the lowest", cases)


def _check_quest_order(v: _View) -> _Outcome:
    if not len(v.ed.scores):
        return _na("questionnaires")
    cases = []
    for m in SCORE_MEASURES:
        med = _pooled_medians(v, m)
        if med is not None:
            cases.append((f"{_portion(m)}: bell {med['bell']:g}, negative "
                          f"{med['negative']:g}, positive {med['positive']:g}",
                          med["bell"] > med["negative"] > med["positive"]))
    if not cases:
        return _na("questionnaires of all three policies")
    return _all("median scores in the order bell > negative > positive (pooled)", cases)


# --------------------------------------------------------------------------- with simulations


def _levels_sim(v: _View) -> tuple[dict[str, pd.DataFrame], str]:
    """Simulated rows at the experiment's levels by condition, and where they came from
    (or, with no rows, why there are none)."""
    if v.sim is not None and (rows := levels_rows(v.sim, v.config)):
        return rows, "the inputs' simulation at the experiment's levels"
    run = v.levels
    if run is None:
        return {}, ("a simulation at the experiment's levels (sbc check runs one when the "
                    "inputs hold none)")
    if run.error:
        return {}, f"a simulation at the experiment's levels (it failed: {run.error})"
    got = levels_rows(run.rows, v.config)
    return got, (f"a simulation sbc check ran at the experiment's levels ({run.sets} sets, "
                 f"seed {run.seed}, {len(run.rows)} approaches, {run.elapsed_s:.1f} s)")


def _check_positive_not_as_low(v: _View) -> _Outcome:
    if not v.conditions:
        return _na("conditions with all three policies")
    sim, source = _levels_sim(v)
    conds = [c for c in v.conditions if c in sim]
    if not conds:
        return _na(source)
    cases = []
    for c in conds:
        mine = v.cell(c, "positive").rate
        others = {p: v.cell(c, p).rate for p in ("negative", "bell")}
        simulated = rate(sim[c], "positive")
        cases.append((f"{c}: positive {_pct(mine)} the lowest (negative "
                      f"{_pct(others['negative'])}, bell {_pct(others['bell'])})",
                      mine <= min(others.values())))
        cases.append((f"{c}: positive {_pct(mine)} above the simulated {_pct(simulated)}",
                      math.isfinite(simulated) and mine > simulated))
    return _all(f"positive's success rate per condition in the experiments, against {source}",
                cases)


def _check_positive_more_standstill(v: _View) -> _Outcome:
    conds = [c for c in v.conditions
             if all(len(v.samples.get((c, p, "standstill_s"), [])) for p in POLICIES)]
    if not conds:
        return _na("the standstill time (standstill_s) of every policy's approaches")
    cases = []
    for c in conds:
        med = {p: float(np.median(v.samples[(c, p, "standstill_s")])) for p in POLICIES}
        cases.append((f"{c}: positive {med['positive']:.2f} s, negative {med['negative']:.2f} "
                      f"s, bell {med['bell']:.2f} s",
                      med["positive"] > max(med["negative"], med["bell"])))
    k = sum(h for _, h in cases)
    return _cases(verdict_most(k, len(cases)), "positive's median standstill time per "
                  "approach above both others'", cases)


# --------------------------------------------------------------------------- the findings


@dataclass(frozen=True)
class ExperimentFinding:
    """One experiment finding of the paper and how to evaluate it.

    Attributes:
        id: stable, kebab-case identifier (all start with "exp-").
        section: the paper's section, "Section/Subsection".
        statement: the paper's statement, quoted or closely paraphrased.
        rule: the verdict rule as text, generated from the config it is evaluated with.
    """

    id: str
    section: str
    statement: str
    rule: Callable[[Config], str] = field(repr=False, compare=False)
    check: Callable[[_View], _Outcome] = field(repr=False, compare=False)

    def result(self, view: _View) -> FindingResult:
        """Evaluate on one view of the experiment data."""
        if view.ed.empty:
            out = _Outcome("n/a", "no experiment data",
                           "experiment sessions (a condition label) or questionnaires are "
                           "needed")
        else:
            out = self.check(view)
        return FindingResult(id=self.id, statement=self.statement, section=self.section,
                             rule=self.rule(view.config), verdict=out.verdict,
                             evidence=out.evidence,
                             explanation="" if out.verdict == "yes" else out.explanation,
                             details=out.details)


_ALL = "cases: {}; yes if it holds in every case, partly if in at least half, else no"
_MOST = "cases: {}; yes in more than half, partly in at least a quarter, else no"


def _sig(c: Config) -> str:
    return f"p < {c.stats.exp_thresholds[1]:g}"


def _strong(c: Config) -> str:
    return f"p < {c.stats.exp_thresholds[0]:g}"


def _conds(c: Config) -> str:
    return ", ".join(c.experiment.conditions)


def _f_(fid: str, section: str, statement: str, rule: Callable[[Config], str],
        check: Callable[[_View], _Outcome]) -> ExperimentFinding:
    return ExperimentFinding(fid, section, statement, rule, check)


EXPERIMENT_FINDINGS: tuple[ExperimentFinding, ...] = (
    _f_("exp-bell-most-successful", SECTION_SUCCESS,
        "\"It is evident that the bell-shaped policy is the most effective arbitration policy "
        "among all uncertainty conditions. Overall, the bell-shaped policy had the highest "
        "success rate.\"",
        lambda c: "In each condition the bell-shaped policy's success rate is >= both others' "
                  "(ties count); " + _ALL.format("conditions"),
        _check_bell_most_successful),
    _f_("exp-bell-above-negative", SECTION_SUCCESS,
        "\"[The bell-shaped policy's success rate] was higher by 6% than the negative policy "
        "on average ... The success rate of the negative policy was close to the bell-shaped "
        "policy.\"",
        lambda c: "Mean over conditions of bell minus negative success rate: yes when above 0 "
                  f"and at most {100 * CLOSE * PAPER_BELL_OVER_NEGATIVE:g} points ({CLOSE:g} "
                  f"times the paper's {100 * PAPER_BELL_OVER_NEGATIVE:g}), partly when larger, "
                  "no when <= 0.",
        _check_bell_over_negative),
    _f_("exp-bell-greatly-above-positive", SECTION_SUCCESS,
        "\"[The bell-shaped policy's success rate] was greatly higher than the positive "
        "policy.\"",
        lambda c: f"Mean over conditions of bell minus positive success rate: yes at >= "
                  f"{100 * GREATLY:g} points, partly when above 0, else no.",
        _check_bell_greatly_over_positive),
    _f_("exp-positive-as-low-as-37", SECTION_SUCCESS,
        "\"The positive policy failed a lot during the experiment, and in two settings, it had "
        "a success rate that was low as 37%.\"",
        lambda c: "Yes when the positive policy's success rate is the lowest of the three in "
                  f"every condition and at most {100 * (PAPER_POSITIVE_LOW + LOW_MARGIN):g} % "
                  f"(the paper's {100 * PAPER_POSITIVE_LOW:g} % plus {100 * LOW_MARGIN:g} "
                  "points) in at least two; partly when one of the two holds; else no.",
        _check_positive_as_low),
    _f_("exp-positive-fast-when-successful", SECTION_SUCCESS,
        "\"The successful trials of using the positive policy had a very low completion "
        "time.\"",
        lambda c: "In each condition the positive policy's median completion time (successes "
                  "only) is <= both others'; " + _ALL.format("conditions with successes of "
                                                             "every policy"),
        _check_positive_fast),
    _f_("exp-negative-slower-significant", SECTION_SUCCESS,
        "\"[The negative policy's] completion time was much longer than the bell-shaped "
        "policy, and their difference was statistically significant.\"",
        lambda c: "In each condition the negative policy's median completion time is above "
                  f"the bell-shaped one's with {_sig(c)} (two-sided Mann-Whitney U, successes "
                  "only); untestable where the sample sizes cannot reach it; "
                  + _ALL.format("conditions"),
        _check_negative_slower),
    _f_("exp-bell-stable", SECTION_SUCCESS,
        "\"The bell-shaped policy stably functioned well in four uncertainty conditions, as "
        "its accuracy and completion time had small variances.\"",
        lambda c: "The range over the conditions of the bell-shaped policy's success rate and "
                  "of its median completion time are each <= the positive's and the "
                  "negative's; " + _ALL.format("2 measures x 2 policies"),
        _check_bell_stable),
    _f_("exp-positive-lower-with-high-autonomy", SECTION_SUCCESS,
        "\"The positive policy had a lower success rate when the autonomy uncertainty was "
        "high.\"",
        lambda c: "The positive policy's success rate is lower at the high autonomy offset "
                  "than at the low one, at each wrong-target period (conditions "
                  f"{_conds(c)}); " + _ALL.format("pairs of conditions"),
        _check_positive_low_autonomy),
    _f_("exp-negative-lower-with-high-intent", SECTION_SUCCESS,
        "\"The negative policy was sensitive to the increase of intent uncertainty.\"",
        lambda c: "The negative policy's success rate is lower at the long wrong-target period "
                  "than at the short one, at each autonomy offset; "
                  + _ALL.format("pairs of conditions"),
        _check_negative_intent),
    _f_("exp-help-negative-highest", SECTION_HELPFULNESS,
        "\"The negative policy had the highest helpfulness in three uncertainty "
        "conditions.\"",
        lambda c: "Count the conditions where the negative policy's median helpfulness is >= "
                  f"both others' (ties count): yes for exactly {PAPER_NEGATIVE_HIGHEST[0]} of "
                  f"{PAPER_NEGATIVE_HIGHEST[1]} (scaled to the conditions present), partly one "
                  "off, else no.",
        _check_help_negative_highest_three),
    _f_("exp-help-negative-mostly-not-significant", SECTION_HELPFULNESS,
        "\"However, their differences were not statistically significant in most uncertainty "
        "conditions.\"",
        lambda c: f"Negative vs bell-shaped helpfulness is not significant ({_sig(c)} fails) in "
                  "most conditions: yes above one half, partly from one quarter, else no.",
        _check_help_negative_mostly_same),
    _f_("exp-help-positive-same-as-bell", SECTION_HELPFULNESS,
        "\"The helpfulness of the positive and bell-shaped policies was close and not "
        "statistically different.\"",
        lambda c: f"Positive vs bell-shaped helpfulness not significant ({_sig(c)} fails) in "
                  "each condition; " + _ALL.format("conditions"),
        _check_help_positive_same),
    _f_("exp-help-bell-stable-negative-varies", SECTION_HELPFULNESS,
        "\"The bell-shaped policy's helpfulness was relatively stable, while the negative "
        "policy varied the most.\"",
        lambda c: "Range over the conditions of each policy's median helpfulness: the "
                  "bell-shaped one's the smallest and the negative one's the largest; "
                  + _ALL.format("the two claims"),
        _check_help_spread),
    _f_("exp-help-negative-falls", SECTION_HELPFULNESS,
        "\"The negative policy's helpfulness was decreasing when increasing either type of "
        "uncertainty, and reached its lowest when both types of uncertainty were high.\"",
        lambda c: "The negative policy's median helpfulness falls from each condition to the "
                  "one with one uncertainty raised, and is lowest where both are high; "
                  + _ALL.format("pairs of conditions, and the lowest"),
        _check_help_negative_falls),
    _f_("exp-help-positive-higher-low-autonomy", SECTION_HELPFULNESS,
        "\"The positive policy's helpfulness was higher when the autonomy uncertainty was "
        "low.\"",
        lambda c: "The positive policy's median helpfulness is higher at the low autonomy "
                  "offset than at the high one, at each wrong-target period; "
                  + _ALL.format("pairs of conditions"),
        _check_help_positive_low_autonomy),
    _f_("exp-friend-bell-most-friendly", SECTION_FRIENDLINESS,
        "\"The bell-shaped policy was the most friendly across all uncertainty conditions, and "
        "its friendliness advantage is apparent and statistically significant.\"",
        lambda c: "In each condition the bell-shaped policy's median friendliness is >= both "
                  f"others' and both differences have {_sig(c)}; untestable where the sample "
                  "sizes cannot reach it; " + _ALL.format("conditions"),
        _check_friend_bell_best),
    _f_("exp-friend-negative-least", SECTION_FRIENDLINESS,
        "\"In contrast, the negative policy was the most unfriendly.\" (the Discussion: the "
        "positive policy's friendliness was higher than the negative one)",
        lambda c: "In each condition the negative policy's median friendliness is <= both "
                  "others'; " + _ALL.format("conditions"),
        _check_friend_negative_least),
    _f_("exp-friend-bell-stable", SECTION_FRIENDLINESS,
        "\"The distribution of the bell-shaped policy's friendliness did not change much with "
        "varying uncertainty conditions.\"",
        lambda c: "Range over the conditions of the bell-shaped policy's median friendliness "
                  "<= the positive's and the negative's; " + _ALL.format("the two policies"),
        _check_friend_bell_stable),
    _f_("exp-friend-positive-falls-autonomy", SECTION_FRIENDLINESS,
        "\"The positive policy's friendliness decreased when autonomy uncertainty was "
        "increased.\"",
        lambda c: "The positive policy's median friendliness is lower at the high autonomy "
                  "offset than at the low one, at each wrong-target period; "
                  + _ALL.format("pairs of conditions"),
        _check_friend_positive_autonomy),
    _f_("exp-friend-positive-rises-intent", SECTION_FRIENDLINESS,
        "\"There was a friendliness increase for the positive policy when intent uncertainty "
        "was higher.\"",
        lambda c: "The positive policy's median friendliness is higher at the long "
                  "wrong-target period than at the short one, at each autonomy offset; "
                  + _ALL.format("pairs of conditions"),
        _check_friend_positive_intent),
    _f_("exp-friend-negative-rises-autonomy", SECTION_FRIENDLINESS,
        "\"There was a small friendliness increase for the negative policy when the autonomy "
        "uncertainty was higher.\"",
        lambda c: "The negative policy's median friendliness is higher at the high autonomy "
                  f"offset than at the low one by less than {SMALL:g} (small), at each "
                  "wrong-target period; " + _ALL.format("pairs of conditions"),
        _check_friend_negative_autonomy),
    _f_("exp-quest-bell-highest", SECTION_QUESTIONNAIRE,
        "\"It is apparent that the bell-shaped policy had the highest scores.\"",
        lambda c: "Over all conditions, the bell-shaped policy's median score is >= both "
                  "others' for the positive portion and for the (reverse-scored) negative "
                  f"portion (statements {list(c.experiment.positive_statements)} positive); "
                  + _ALL.format("the two portions"),
        _check_quest_bell_highest),
    _f_("exp-quest-moderately-different-from-negative", SECTION_QUESTIONNAIRE,
        "\"Its score distribution was moderately different from the negative policy.\"",
        lambda c: "\"Moderately\" is the paper's circle marker: per condition and portion, "
                  f"bell-shaped vs negative scores with {c.stats.exp_thresholds[0]:g} <= p < "
                  f"{c.stats.exp_thresholds[1]:g} (two-sided Mann-Whitney U, as Fig. 14 marks "
                  "each condition); a majority claim (" + _MOST.format(
                      "(condition, portion)") + "); a case whose sample sizes cannot reach "
                  f"{_sig(c)} is untestable",
        _check_quest_negative_moderate),
    _f_("exp-quest-significantly-different-from-positive", SECTION_QUESTIONNAIRE,
        "\"[Its score distribution was] significantly different from the positive policy.\"",
        lambda c: "Per condition and portion, bell-shaped vs positive scores with "
                  f"{_strong(c)} (two-sided Mann-Whitney U, the paper's solid dot); a majority "
                  "claim (" + _MOST.format("(condition, portion)") + "); a case whose sample "
                  f"sizes cannot reach {_strong(c)} is untestable",
        _check_quest_positive_significant),
    _f_("exp-quest-positive-lowest", SECTION_QUESTIONNAIRE,
        "\"The positive policy had the lowest score in all the uncertainty conditions.\"",
        lambda c: "In each condition the positive policy's median score is <= both others', "
                  "for each portion; " + _ALL.format("conditions x portions"),
        _check_quest_positive_lowest),
    _f_("exp-quest-order", "Discussion/Overall Evaluations",
        "\"The bell-shaped had the highest subjective scores followed by the negative policy "
        "then the positive policy.\"",
        lambda c: "Over all conditions, median scores strictly in the order bell-shaped > "
                  "negative > positive, for each portion; " + _ALL.format("the two portions"),
        _check_quest_order),
    _f_("exp-quest-bell-similar-across-conditions", SECTION_QUESTIONNAIRE,
        "\"The score distributions of the bell-shaped policy in various uncertainty "
        "conditions were similar.\"",
        lambda c: "Per portion, a Kruskal-Wallis test of the bell-shaped policy's scores over "
                  f"the conditions ({_conds(c)}) is not significant (p >= "
                  f"{c.stats.exp_thresholds[1]:g}); " + _ALL.format("the two portions"),
        _check_quest_bell_similar),
    _f_("exp-quest-positive-hh-lowest", SECTION_QUESTIONNAIRE,
        "\"The positive policy had consistently low scores in three uncertainty conditions, "
        "and its score in the condition of high intent and high autonomy uncertainties was "
        "the lowest.\"",
        lambda c: "Per portion, the positive policy's median score in the condition with the "
                  "longer wrong-target period and the larger offset is <= its median in each "
                  "other condition (ties count); " + _ALL.format("the two portions"),
        _check_quest_positive_hh_lowest),
    _f_("exp-quest-negative-higher-low-autonomy", SECTION_QUESTIONNAIRE,
        "\"It seems that the negative policy was evaluated higher when the autonomy "
        "uncertainty was low.\"",
        lambda c: "The negative policy's median score is higher at the small autonomy offset "
                  "than at the large one, at each wrong-target period and for each portion; "
                  + _ALL.format("(pair of conditions, portion)"),
        _check_quest_negative_low_autonomy),
    _f_("exp-positive-not-as-low-as-simulated", SECTION_DISCUSSION,
        "\"In experiments, the positive policy still had the lowest success rates, but they "
        "were not that low as in the simulations.\"",
        lambda c: "Per experiment condition: the positive policy's success rate is <= both "
                  "others' and above its rate in a simulation at the same wrong-target period "
                  "and offset under the simulation's trial rules (periods "
                  f"{', '.join(f'{t:g}' for t in sorted(set(c.experiment.condition_intent_s)))} "
                  "s, offsets "
                  f"{', '.join(f'{o:g}' for o in sorted(set(c.experiment.condition_autonomy_m)))}"
                  " m): the inputs' rows at those levels, else a simulation sbc check runs "
                  f"({LEVELS_SETS} sets, seed {LEVELS_SEED}); "
                  + _ALL.format("(condition, claim)"),
        _check_positive_not_as_low),
    _f_("exp-positive-more-standstill", SECTION_DISCUSSION,
        "\"In addition, there were more standstill moments when using the positive policy in "
        "experiments.\"",
        lambda c: "Per condition, the median standstill time of an approach (standstill_s: "
                  "the human input and the command both at most metrics.zero_speed = "
                  f"{c.metrics.zero_speed:g} m/s, where F = 1) is higher for the positive "
                  "policy than for each other; "
                  "a claim about most conditions (" + _MOST.format("conditions") + ")",
        _check_positive_more_standstill),
)
"""Every experiment finding, in the paper's order."""


def experiment_finding_ids() -> list[str]:
    """The ids of `EXPERIMENT_FINDINGS`, in order."""
    return [f.id for f in EXPERIMENT_FINDINGS]


def evaluate_experiment_findings(ed: ExperimentData, config: Config,
                                 simulation: pd.DataFrame | None = None,
                                 findings: Sequence[ExperimentFinding] = EXPERIMENT_FINDINGS,
                                 levels: LevelsRun | None = None) -> list[FindingResult]:
    """Evaluate every experiment finding on the experiment data.

    `simulation` are the inputs' simulated rows; `levels` the simulation `sbc check` ran
    at the experiment's levels when those rows hold none (`sbc_cli.check.levels`).
    """
    view = _View(ed, config, simulation, levels)
    return [f.result(view) for f in findings]
