"""The experiment findings whose logic is their own: hand-written checks of the sessions.

The findings that compare policies per condition are data
(`sbc_cli.check.predicates`, listed in `sbc_cli.check.experiment`); these
are the others: mean gaps and ranges over the conditions, claims with
untestable cases (sample sizes too small for the threshold), the
questionnaire portions pooled or per condition, the comparison with a
simulation at the experiment's levels, and `Trend`, the generic predicate
of a policy's measure between conditions that differ in one uncertainty.
Each takes the `ExpView` of `sbc_cli.check.exp_view` and returns an
`Outcome`. This module evaluates; it must not read files, run anything or
print.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from sbc_cli.check.exp_view import ExpCell, ExpView
from sbc_cli.check.levels import levels_rows, rate
from sbc_cli.check.rules import (
    Cases,
    Outcome,
    all_cases,
    case_outcome,
    num,
    pct_whole,
    pval,
    verdict_most,
)
from sbc_cli.check.tolerances import (
    CLOSE,
    GREATLY,
    LOW_MARGIN,
    PAPER_BELL_OVER_NEGATIVE,
    PAPER_POLICIES,
    PAPER_POSITIVE_LOW,
)
from sbc_cli.stats.experiment import SCORE_MEASURES
from sbc_cli.stats.groups import kruskal_wallis
from sbc_cli.stats.ranks import min_mann_whitney_p

__all__ = [
    "Trend", "falls", "rises", "bell_greatly_over_positive", "bell_over_negative", "bell_stable",
    "friend_bell_best", "friend_bell_stable", "help_negative_falls", "help_spread",
    "negative_slower", "portion", "positive_as_low", "positive_not_as_low",
    "quest_bell_highest", "quest_bell_similar", "quest_negative_low_autonomy",
    "quest_negative_moderate", "quest_order", "quest_positive_hh_lowest",
    "quest_positive_significant",
]

def falls(low: float, high: float) -> bool:
    """The value at the higher uncertainty is below the value at the lower one."""
    return high < low


def rises(low: float, high: float) -> bool:
    """The value at the higher uncertainty is above the value at the lower one."""
    return high > low


@dataclass(frozen=True)
class Trend:
    """A policy's measure from each condition to the one with `axis` uncertainty raised
    (the pairs of `ExpView.steps`): every pair must satisfy `holds(low, high)`, the values
    at the lower and the higher uncertainty."""

    policy: str
    axis: str
    measure: str
    holds: Callable[[float, float], bool]
    what: str
    fmt: Callable[[float], str]

    def __call__(self, v: ExpView) -> Outcome:
        pairs = v.steps(self.axis)
        if not pairs:
            return v.na(f"two conditions that differ only in {self.axis} uncertainty")
        cases = []
        for lo, hi in pairs:
            a, b = v.value(lo, self.policy, self.measure), v.value(hi, self.policy, self.measure)
            cases.append((f"{lo} {self.fmt(a)} -> {hi} {self.fmt(b)}", self.holds(a, b)))
        return all_cases(self.what, cases)


# --------------------------------------------------------------------------- success and time



def _one(verdict: str) -> Cases:
    """A single claim with a graded verdict: one case of evidence, holding when yes."""
    return Cases(evidence=1, holding=int(verdict == "yes"))


def _with_untestable(out: Outcome, n: int) -> Outcome:
    """`out` with n untestable cases counted beside its evidence."""
    cases = out.cases if out.cases is not None else Cases()
    return dataclasses.replace(out, cases=dataclasses.replace(cases, untestable=n))


def _mean_gap(v: ExpView, other: str) -> float:
    return float(np.mean([v.cell(c, "bell").rate - v.cell(c, other).rate
                          for c in v.conditions]))


def bell_over_negative(v: ExpView) -> Outcome:
    if not v.conditions:
        return v.na("conditions with all three policies")
    gap = _mean_gap(v, "negative")
    top = CLOSE * PAPER_BELL_OVER_NEGATIVE
    verdict = "yes" if 0 < gap <= top else "partly" if gap > top else "no"
    ev = (f"bell minus negative success rate, mean over {len(v.conditions)} conditions: "
          f"{100 * gap:+.1f} points (paper +{100 * PAPER_BELL_OVER_NEGATIVE:g})")
    expl = "" if verdict == "yes" else (
        f"the gap is above {100 * top:g} points: negative is not close to bell" if gap > top
        else "bell is not above negative on average")
    return Outcome(verdict, ev, expl, {"mean_gap": gap}, cases=_one(verdict))


def bell_greatly_over_positive(v: ExpView) -> Outcome:
    if not v.conditions:
        return v.na("conditions with all three policies")
    gap = _mean_gap(v, "positive")
    verdict = "yes" if gap >= GREATLY else "partly" if gap > 0 else "no"
    ev = (f"bell minus positive success rate, mean over {len(v.conditions)} conditions: "
          f"{100 * gap:+.1f} points")
    expl = "" if verdict == "yes" else f"the gap is below {100 * GREATLY:g} points"
    return Outcome(verdict, ev, expl, {"mean_gap": gap}, cases=_one(verdict))


def positive_as_low(v: ExpView) -> Outcome:
    if not v.conditions:
        return v.na("conditions with all three policies")
    limit = PAPER_POSITIVE_LOW + LOW_MARGIN
    rates = {c: v.cell(c, "positive").rate for c in v.conditions}
    low = [c for c, r in rates.items() if r <= limit]
    lowest = [c for c in v.conditions
              if rates[c] <= min(v.cell(c, p).rate for p in ("negative", "bell"))]
    k = len(low)
    verdict = "yes" if k >= 2 and len(lowest) == len(v.conditions) else \
        "partly" if k >= 1 or len(lowest) == len(v.conditions) else "no"
    ev = ("positive's success rate: " + ", ".join(f"{c} {pct_whole(r)}" for c, r in rates.items())
          + f"; <= {pct_whole(limit)} in {k} condition(s); the lowest of the three in "
          f"{len(lowest)}/{len(v.conditions)}")
    return Outcome(verdict, ev, "" if verdict == "yes" else
                   f"{k} condition(s) at or below {pct_whole(limit)} (need 2); lowest in "
                   f"{len(lowest)} of {len(v.conditions)}", {"low": k},
                   cases=Cases(evidence=2, holding=int(k >= 2)
                               + int(len(lowest) == len(v.conditions))))



def negative_slower(v: ExpView) -> Outcome:
    conds = [c for c in v.conditions if v.cell(c, "negative").n_time and
             v.cell(c, "bell").n_time]
    if not conds:
        return v.na("successes of the negative and bell-shaped policies")
    testable = [c for c in conds if v.testable(c, "completion_time", "negative", v.t_sig)]
    if not testable:
        return Outcome("untestable", "too few successes for a Mann-Whitney p below "
                       f"{v.t_sig:g} in any condition",
                       "sample sizes: " + ", ".join(
                           f"{c} {v.cell(c, 'negative').n_time} vs {v.cell(c, 'bell').n_time}"
                           for c in conds), cases=Cases(untestable=len(conds)))
    cases = []
    for c in testable:
        n, b, p = v.cell(c, "negative").time, v.cell(c, "bell").time, \
            v.p(c, "completion_time", "negative")
        cases.append((f"{c}: negative {num(n, '.1f')} s vs bell {num(b, '.1f')} s, {pval(p)}",
                      n > b and math.isfinite(p) and p < v.t_sig))
    return _with_untestable(all_cases("negative slower than bell and significantly so", cases),
                            len(conds) - len(testable))


def _spread(v: ExpView, policy: str, value: Callable[[ExpCell], float]) -> float:
    vals = [value(v.cell(c, policy)) for c in v.conditions]
    vals = [x for x in vals if math.isfinite(x)]
    return max(vals) - min(vals) if len(vals) > 1 else math.nan


def bell_stable(v: ExpView) -> Outcome:
    if len(v.conditions) < 2:
        return v.na("two conditions with all three policies")
    cases = []
    for name, value, unit in (("success rate", lambda c: c.rate, 100.0),
                              ("median completion time", lambda c: c.time, 1.0)):
        b = _spread(v, "bell", value)
        for p in ("positive", "negative"):
            o = _spread(v, p, value)
            cases.append((f"{name} range over conditions: bell {num(unit * b, '.1f')} vs {p} "
                          f"{num(unit * o, '.1f')}", math.isfinite(b) and math.isfinite(o)
                          and b <= o))
    return all_cases("bell's range over the conditions the smallest", cases)



# --------------------------------------------------------------------------- helpfulness



def help_spread(v: ExpView) -> Outcome:
    if len(v.conditions) < 2:
        return v.na("two conditions with all three policies")
    r = {p: _spread(v, p, lambda c: c.help) for p in PAPER_POLICIES}
    text = ", ".join(f"{p} {num(x)}" for p, x in r.items())
    return all_cases(f"range of the median helpfulness over conditions ({text})", [
        ("bell's the smallest", r["bell"] <= min(r["positive"], r["negative"])),
        ("negative's the largest", r["negative"] >= max(r["positive"], r["bell"]))])


def help_negative_falls(v: ExpView) -> Outcome:
    pairs = v.steps("intent") + v.steps("autonomy")
    if not pairs:
        return v.na("conditions that differ in one uncertainty")
    h = {c: v.cell(c, "negative").help for c in v.conditions}
    cases = [(f"{lo} {num(h[lo])} -> {hi} {num(h[hi])}", h[hi] < h[lo]) for lo, hi in pairs]
    both = [c for c in v.conditions if all(c in (hi for _, hi in v.steps(a))
                                           for a in ("intent", "autonomy"))]
    if both:
        c = both[0]
        cases.append((f"lowest at {c} (both high)", h[c] <= min(h.values())))
    return all_cases("negative's median helpfulness falls with either uncertainty", cases)



# --------------------------------------------------------------------------- friendliness


def friend_bell_best(v: ExpView) -> Outcome:
    if not v.conditions:
        return v.na("conditions with all three policies")
    cases = []
    untestable = []
    for c in v.conditions:
        f = {p: v.cell(c, p).friend for p in PAPER_POLICIES}
        ps = {p: v.p(c, "friendliness", p) for p in ("positive", "negative")}
        if not all(v.testable(c, "friendliness", p, v.t_sig) for p in ps):
            untestable.append(c)
            continue
        ok = f["bell"] >= max(f["positive"], f["negative"]) and all(
            math.isfinite(p) and p < v.t_sig for p in ps.values())
        cases.append((f"{c}: bell {num(f['bell'])} vs positive {num(f['positive'])} "
                      f"({pval(ps['positive'])}), negative {num(f['negative'])} "
                      f"({pval(ps['negative'])})", ok))
    if not cases:
        return Outcome("untestable", f"too few approaches for p < {v.t_sig:g} in "
                       f"{', '.join(untestable)}", "more approaches per condition are needed",
                       cases=Cases(untestable=len(untestable)))
    return _with_untestable(all_cases("bell the most friendly, significantly against both",
                                      cases), len(untestable))



def friend_bell_stable(v: ExpView) -> Outcome:
    if len(v.conditions) < 2:
        return v.na("two conditions with all three policies")
    r = {p: _spread(v, p, lambda c: c.friend) for p in PAPER_POLICIES}
    return all_cases("range of the median friendliness over conditions", [
        (f"bell {num(r['bell'])} vs {p} {num(r[p])}", r["bell"] <= r[p])
        for p in ("positive", "negative")])



# --------------------------------------------------------------------------- questionnaires


def portion(m: str) -> str:
    return m.replace("_score", " portion")


def _pooled_medians(v: ExpView, measure: str) -> dict[str, float] | None:
    """Each policy's median score over all conditions, or None when one has none."""
    med = {p: float(np.median(x)) if len(x := v.pooled(p, measure)) else math.nan
           for p in PAPER_POLICIES}
    return med if all(math.isfinite(x) for x in med.values()) else None


def quest_bell_highest(v: ExpView) -> Outcome:
    if not len(v.ed.scores):
        return v.na("questionnaires")
    cases = []
    for m in SCORE_MEASURES:
        med = _pooled_medians(v, m)
        if med is None:
            continue
        cases.append((f"{portion(m)}: " + ", ".join(f"{p} {x:g}" for p, x in med.items()),
                      med["bell"] >= max(med["positive"], med["negative"])))
    if not cases:
        return v.na("questionnaires of all three policies")
    return all_cases("bell's median score the highest (all conditions pooled)", cases)


def _per_condition_p(v: ExpView, policy: str, lo: float, hi: float, what: str) -> Outcome:
    """A majority claim over (condition, portion): lo <= p < hi, bell vs `policy`.

    A case whose sample sizes cannot give p < hi is untestable; with none testable the
    finding is.
    """
    conds = [c for c in v.scored("bell") if c in v.scored(policy)]
    if not conds:
        return v.na(f"questionnaires of the bell-shaped and the {policy} policy in one condition")
    cases, untestable = [], []
    for c in conds:
        for m in SCORE_MEASURES:
            a, b = v.samples[(c, policy, m)], v.samples[(c, "bell", m)]
            if min_mann_whitney_p(len(a), len(b)) >= hi:
                untestable.append(f"{c} {portion(m)} {len(a)} vs {len(b)}")
                continue
            p = v.p(c, m, policy)
            cases.append((f"{c} {portion(m)}: {pval(p)}", math.isfinite(p) and lo <= p < hi))
    if not cases:
        return Outcome("untestable", f"too few questionnaires for p < {hi:g}: "
                       f"{', '.join(untestable)}",
                       "the smallest possible Mann-Whitney p is not below the threshold",
                       cases=Cases(untestable=len(untestable)))
    out = case_outcome(verdict_most(sum(h for _, h in cases), len(cases)), what, cases)
    if untestable:
        out = Outcome(out.verdict, out.evidence + "; untestable (sample sizes): "
                      + ", ".join(untestable), out.explanation,
                      {**out.details, "untestable": untestable})
        out = _with_untestable(dataclasses.replace(
            out, cases=Cases(evidence=len(cases), holding=sum(h for _, h in cases))),
            len(untestable))
    return out


def quest_negative_moderate(v: ExpView) -> Outcome:
    return _per_condition_p(v, "negative", v.t_strong, v.t_sig,
                            f"bell vs negative scores moderately different ({v.t_strong:g} <= "
                            f"p < {v.t_sig:g}) per condition and portion")


def quest_positive_significant(v: ExpView) -> Outcome:
    return _per_condition_p(v, "positive", 0.0, v.t_strong,
                            f"bell vs positive scores different with p < {v.t_strong:g} per "
                            "condition and portion")


def quest_bell_similar(v: ExpView) -> Outcome:
    conds = v.scored("bell")
    if len(conds) < 2:
        return v.na("questionnaires of the bell-shaped policy in two conditions")
    cases = []
    for m in SCORE_MEASURES:
        r = kruskal_wallis([v.samples[(c, "bell", m)] for c in conds])
        cases.append((f"{portion(m)}: Kruskal-Wallis H {num(r.statistic, '.2f')}, {pval(r.p)} "
                      f"over {len(conds)} conditions (n {'/'.join(map(str, r.sizes))})",
                      r.tested and r.p >= v.t_sig))
    return all_cases(f"bell's scores not significantly different across conditions (p >= "
                f"{v.t_sig:g})", cases)


def quest_positive_hh_lowest(v: ExpView) -> Outcome:
    conds, hh = v.scored("positive"), v.highest()
    if hh is None or hh not in conds or len(conds) < 2:
        return v.na("questionnaires of the positive policy in the high-high condition and "
                   "another")
    cases = []
    for m in SCORE_MEASURES:
        med = {c: float(np.median(v.samples[(c, "positive", m)])) for c in conds}
        others = {c: x for c, x in med.items() if c != hh}
        cases.append((f"{portion(m)}: {hh} {med[hh]:g}, "
                      + ", ".join(f"{c} {x:g}" for c, x in others.items()),
                      med[hh] <= min(others.values())))
    return all_cases(f"positive's median score in {hh} the lowest of its conditions (ties count)",
                cases)


def quest_negative_low_autonomy(v: ExpView) -> Outcome:
    pairs = v.steps("autonomy", v.scored("negative"))
    if not pairs:
        return v.na("questionnaires of the negative policy in two conditions that differ only "
                   "in autonomy uncertainty")
    cases = []
    for lo, hi in pairs:
        for m in SCORE_MEASURES:
            a = float(np.median(v.samples[(lo, "negative", m)]))
            b = float(np.median(v.samples[(hi, "negative", m)]))
            cases.append((f"{portion(m)}: {lo} {a:g} vs {hi} {b:g}", a > b))
    return all_cases("negative's median score higher at the low autonomy offset than at the high "
                "one", cases)



def quest_order(v: ExpView) -> Outcome:
    if not len(v.ed.scores):
        return v.na("questionnaires")
    cases = []
    for m in SCORE_MEASURES:
        med = _pooled_medians(v, m)
        if med is not None:
            cases.append((f"{portion(m)}: bell {med['bell']:g}, negative "
                          f"{med['negative']:g}, positive {med['positive']:g}",
                          med["bell"] > med["negative"] > med["positive"]))
    if not cases:
        return v.na("questionnaires of all three policies")
    return all_cases("median scores in the order bell > negative > positive (pooled)", cases)


# --------------------------------------------------------------------------- with simulations


def _levels_sim(v: ExpView) -> tuple[dict[str, pd.DataFrame], str]:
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


def positive_not_as_low(v: ExpView) -> Outcome:
    if not v.conditions:
        return v.na("conditions with all three policies")
    sim, source = _levels_sim(v)
    conds = [c for c in v.conditions if c in sim]
    if not conds:
        return v.na(source)
    cases = []
    for c in conds:
        mine = v.cell(c, "positive").rate
        others = {p: v.cell(c, p).rate for p in ("negative", "bell")}
        simulated = rate(sim[c], "positive")
        cases.append((f"{c}: positive {pct_whole(mine)} the lowest (negative "
                      f"{pct_whole(others['negative'])}, bell {pct_whole(others['bell'])})",
                      mine <= min(others.values())))
        cases.append((f"{c}: positive {pct_whole(mine)} above the simulated {pct_whole(simulated)}",
                      math.isfinite(simulated) and mine > simulated))
    return all_cases(f"positive's success rate per condition in the experiments, against {source}",
                cases)



