"""The paper's claims about the bell-shaped policy, re-asked of any policy of a run.

Each claim is a sentence of the paper about the bell-shaped policy that
makes sense for any arbitration policy; it is evaluated for every policy of
the run (the bell-shaped one included, so its own answer stands beside the
others'), with the verdict vocabulary of `sbc check`: "yes" in every case,
"partly" in at least half, "no" otherwise, "n/a" when the data is not
there. Claims of significance use the run's significance level
(`stats.sim_thresholds[1]`); "worse" uses the paired test with Holm's
correction (`sbc_cli.stats.paired`). This module reads tables only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pandas as pd

from sbc_cli.stats.paired import BETTER, SetTable, paired_tests
from sbc_cli.stats.ranks import mann_whitney

__all__ = ["CLAIMS", "Claim", "ClaimResult", "ask_claims"]


@dataclass(frozen=True)
class Claim:
    """One claim: its id, the paper's sentence and its section, the rule."""

    id: str
    quote: str
    section: str
    rule: str
    evaluate: Callable[[str, _Cells, list[str], float], tuple[list[bool], str]]


@dataclass
class ClaimResult:
    """One claim asked of one policy."""

    claim: str
    policy: str
    verdict: str
    cases: int
    held: int
    evidence: str

    def to_json(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _verdict(holds: list[bool]) -> str:
    if not holds:
        return "n/a"
    k = sum(holds)
    return "yes" if k == len(holds) else ("partly" if 2 * k >= len(holds) else "no")


class _Cells:
    """The run's rows grouped once by (intent, autonomy, policy), with the per-set table."""

    def __init__(self, table: pd.DataFrame, measures: list[str]):
        cols = ["success", "completion_time", "helpfulness", "friendliness"]
        self.table = table
        self.groups = {(int(i), int(a), str(p)): g[cols] for (i, a, p), g in
                       table.groupby(["intent_level", "autonomy_level", "policy"], sort=True)}
        self.conditions = sorted({(i, a) for i, a, _ in self.groups})
        self.sets = SetTable(table, measures)

    def cell(self, cond: tuple[int, int], policy: str) -> pd.DataFrame:
        return self.groups.get((*cond, policy), _EMPTY)


_EMPTY = pd.DataFrame({c: pd.Series(dtype=float) for c in
                       ("success", "completion_time", "helpfulness", "friendliness")})


def _most_successful(p: str, cells: _Cells, others: list[str],
                     alpha: float) -> tuple[list[bool], str]:
    holds, beaten = [], []
    for c in cells.conditions:
        rate = cells.cell(c, p)["success"].astype(bool).mean()
        best = max(cells.cell(c, o)["success"].astype(bool).mean() for o in others)
        holds.append(bool(rate >= best))
        if rate < best:
            beaten.append(f"i{c[0]}_a{c[1]} ({100 * rate:.1f} % < {100 * best:.1f} %)")
    return holds, ("beaten in " + ", ".join(beaten[:6]) + (" ..." if len(beaten) > 6 else "")
                   if beaten else "never beaten")


def _most_friendly(p: str, cells: _Cells, others: list[str],
                   alpha: float) -> tuple[list[bool], str]:
    holds, fails = [], []
    for c in cells.conditions:
        x = cells.cell(c, p)["friendliness"].astype(float).dropna()
        ok = len(x) > 0
        for o in others:
            y = cells.cell(c, o)["friendliness"].astype(float).dropna()
            if not (len(x) and len(y)):
                ok = False
                continue
            pv = mann_whitney(x, y).p
            ok &= bool(x.median() > y.median() and pv < alpha)
        holds.append(ok)
        if not ok:
            fails.append(f"i{c[0]}_a{c[1]}")
    return holds, (f"not in {len(fails)} condition(s): " + ", ".join(fails[:6])
                   + (" ..." if len(fails) > 6 else "") if fails else "in every condition")


def _pooled_time(cells: _Cells, policy: str) -> float:
    t = cells.table
    rows = t[(t["policy"] == policy) & t["success"].astype(bool)]
    v = rows["completion_time"].astype(float).dropna()
    return float(v.median()) if len(v) else math.nan


def _efficient_overall(p: str, cells: _Cells, others: list[str],
                       alpha: float) -> tuple[list[bool], str]:
    mine = _pooled_time(cells, p)
    holds, parts = [], []
    for o in others:
        theirs = _pooled_time(cells, o)
        if math.isfinite(mine) and math.isfinite(theirs):
            holds.append(mine < theirs)
            parts.append(f"{o} {theirs:.2f} s")
    return holds, f"median over all successes {mine:.2f} s; " + ", ".join(parts)


def _never_worse(p: str, cells: _Cells, others: list[str],
                 alpha: float) -> tuple[list[bool], str]:
    holds, worse = [], []
    measures = [m for m, b in BETTER.items() if b]
    for o in others:
        for t in paired_tests(cells.sets, o, [p], measures):
            bad = math.isfinite(t.p_adjusted) and t.p_adjusted < alpha and \
                t.direction * BETTER[t.measure] < 0
            holds.append(not bad)
            if bad:
                worse.append(f"{t.measure} vs {o} in {t.condition}")
    return holds, ("significantly worse: " + "; ".join(worse[:6])
                   + (" ..." if len(worse) > 6 else "") if worse else "never significantly "
                   "worse")


def _less_helpful_more_friendly(p: str, cells: _Cells, others: list[str],
                                alpha: float) -> tuple[list[bool], str]:
    if p == "negative":
        return [], "the claim compares a policy with the negative one, not with itself"
    if "negative" not in others:
        return [], "the negative policy is not in the run"
    holds = []
    for c in cells.conditions:
        a, b = cells.cell(c, p), cells.cell(c, "negative")
        holds.append(bool(a["helpfulness"].median() < b["helpfulness"].median()
                          and a["friendliness"].median() > b["friendliness"].median()))
    return holds, f"less helpful and more friendly than negative in {sum(holds)} of " \
                  f"{len(holds)} conditions"


CLAIMS: tuple[Claim, ...] = (
    Claim("most-successful-every-condition",
          "the bell-shaped policy had the best success rate all conditions",
          "Results of the Simulations/Success Rate and Completion Time",
          "In each condition the policy's success rate is >= every other policy's in the "
          "run (ties count as best); cases: conditions.", _most_successful),
    Claim("most-friendly-significant",
          "Among all the uncertainty conditions, the bell-shaped policy had the highest "
          "friendliness, and its friendliness was statistically different from others",
          "Results of the Simulations/Friendliness",
          "In each condition the policy's median friendliness is above every other "
          "policy's with a two-sided Mann-Whitney p below the significance level; cases: "
          "conditions.", _most_friendly),
    Claim("more-efficient-overall",
          "The bell-shaped policy was more efficient in overall",
          "Results of the Simulations/Success Rate and Completion Time",
          "The median completion time over all successful approaches is below every other "
          "policy's; cases: the other policies.", _efficient_overall),
    Claim("never-worse",
          "The new arbitration model outperformed or performed equivalently to the current "
          "policies in all the uncertainty combinations across all the measures",
          "Conclusion",
          "Against every other policy, no condition where success, completion time or "
          "friendliness is worse with a paired p below the significance level after Holm's "
          "correction over the conditions; cases: (other policy, measure, condition).",
          _never_worse),
    Claim("less-helpful-more-friendly",
          "while using the bell-shaped policy, the robotic agent was less helpful yet more "
          "friendly",
          "Discussion/Policy Evaluation",
          "Against the negative policy: median helpfulness lower and median friendliness "
          "higher in the condition; a majority claim is not made, every condition is a "
          "case.", _less_helpful_more_friendly),
)
"""The claims re-asked, in the order of the scorecard."""


def ask_claims(table: pd.DataFrame, policies: list[str], alpha: float) -> list[ClaimResult]:
    """Every claim asked of every policy of the run."""
    out = []
    cells = _Cells(table, [m for m, b in BETTER.items() if b])
    for claim in CLAIMS:
        for p in policies:
            others = [o for o in policies if o != p]
            if not others:
                continue
            holds, evidence = claim.evaluate(p, cells, others, alpha)
            out.append(ClaimResult(claim.id, p, _verdict(holds), len(holds), sum(holds),
                                   evidence))
    return out
