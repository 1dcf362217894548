"""The paper's claims about the bell-shaped policy, re-asked of any policy of a run.

Each claim is a sentence of the paper about the bell-shaped policy that
makes sense for any arbitration policy; it is evaluated for every policy of
the run (the bell-shaped one included, so its own answer stands beside the
others'), with the verdicts and the accounting of `sbc check`
(`sbc_cli.check.rules`): a claim's cases are evidence, certain (the run's
world fixes their answer: two policies that are one function, a rate no
approach can lower; shown, never counted) or untestable (impossible by
construction, or a test that cannot reach the significance level with the
run's sets: "not enough sets"); the verdict rests on the evidence alone,
"yes" in every case, "partly" in at least half, "no" otherwise, "n/a" when
the data is not there. Claims of significance use the run's significance
level (`stats.sim_thresholds[1]`); "worse" uses the paired test with Holm's
correction (`sbc_cli.stats.paired`). This module reads tables only.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from sbc_cli.check.construction import Derivation, Fixed, World
from sbc_cli.check.predicates import Versus, above, at_least
from sbc_cli.check.rules import Cases, Outcome, Parts, View, claim, listing
from sbc_cli.stats.paired import BETTER, SetTable, min_attainable_p, paired_tests
from sbc_cli.stats.ranks import mann_whitney

__all__ = ["CLAIMS", "NOT_ENOUGH_SETS", "Claim", "ClaimResult", "ask_claims"]

NOT_ENOUGH_SETS = "not enough sets"
"""How a claim whose tests cannot reach the significance level with the run's sets reads."""


@dataclass(frozen=True)
class Claim:
    """One claim: its id, the paper's sentence and its section, the rule."""

    id: str
    quote: str
    section: str
    rule: str
    evaluate: Callable[[str, _ClaimView, list[str]], Outcome]
    cases: str = "conditions"
    """What a case is, for the counts."""


@dataclass
class ClaimResult:
    """One claim asked of one policy."""

    claim: str
    policy: str
    verdict: str
    cases: int
    held: int
    evidence: str
    certain: int = 0
    untestable: int = 0
    cases_text: str = ""
    construction: list[str] = field(default_factory=list)

    @property
    def shown(self) -> str:
        """The verdict as the page shows it: "not enough sets" for an untestable claim whose
        tests could not reach the significance level."""
        if self.verdict == "untestable" and NOT_ENOUGH_SETS in self.evidence:
            return NOT_ENOUGH_SETS
        return self.verdict

    def to_json(self) -> dict[str, Any]:
        return {**self.__dict__, "shown": self.shown}


class _ClaimView(View):
    """The run's rows grouped once by (intent, autonomy, policy), its per-set table and
    world, as the check engine's `View`."""

    def __init__(self, table: pd.DataFrame, measures: list[str], alpha: float,
                 world: World | None):
        cols = ["success", "completion_time", "helpfulness", "friendliness"]
        self.table = table
        self.t_sig = alpha
        self.world = world
        self.groups = {(int(i), int(a), str(p)): g[cols] for (i, a, p), g in
                       table.groupby(["intent_level", "autonomy_level", "policy"], sort=True)}
        self.conditions = sorted({(i, a) for i, a, _ in self.groups})
        self.sets = SetTable(table, measures)
        self.n_sets = int(table.groupby(["intent_level", "autonomy_level"])["set"].nunique()
                          .min()) if len(table) else 0

    def cell(self, cond: tuple[int, int], policy: str) -> pd.DataFrame:
        return self.groups.get((*cond, policy), _EMPTY)

    def na(self, what: str) -> Outcome:
        return Outcome("n/a", what)

    def label(self, cond: Any) -> str:
        return f"i{cond[0]}_a{cond[1]}"

    def value(self, cond: Any, policy: str, measure: str) -> float:
        rows = self.cell(cond, policy)
        if measure == "rate":
            s = rows["success"].astype(bool)
            return float(s.mean()) if len(s) else math.nan
        v = rows[measure].astype(float).dropna()
        return float(v.median()) if len(v) else math.nan

    def pair_p(self, cond: Any, measure: str, x: str, y: str) -> float:
        a = self.cell(cond, x)[measure].astype(float).dropna()
        b = self.cell(cond, y)[measure].astype(float).dropna()
        return mann_whitney(a, b).p if len(a) and len(b) else math.nan

    def fixed(self, cond: Any, policy: str, measure: str) -> Fixed:
        if self.world is None:
            return Fixed.bounds(measure)
        return self.world.fixed(int(cond[0]), int(cond[1]), policy, measure)

    def identical(self, cond: Any, x: str, y: str) -> Derivation | None:
        return None if self.world is None else self.world.identical(int(cond[1]), x, y)


_EMPTY = pd.DataFrame({c: pd.Series(dtype=float) for c in
                       ("success", "completion_time", "helpfulness", "friendliness")})


def _per_condition(view: _ClaimView, versus: Versus, what: str) -> Outcome:
    parts = Parts()
    for c in view.conditions:
        versus.add(view, c, parts)
    failing = parts.failing()
    ev = (f"{what}: not in {len(failing)} condition(s): {listing(failing)}" if failing
          else f"{what}: in every condition of evidence")
    return parts.outcome(ev)


def _most_successful(p: str, view: _ClaimView, others: list[str]) -> Outcome:
    return _per_condition(view, Versus(
        p, "rate", tuple(others), holds=at_least, against="max",
        name=lambda k: f"{k.label} ({100 * k.mine:.1f} % vs {100 * k.theirs:.1f} %)"),
        "success rate >= every other's")


def _most_friendly(p: str, view: _ClaimView, others: list[str]) -> Outcome:
    return _per_condition(view, Versus(
        p, "friendliness", tuple(others), holds=above, test="significant", against="all",
        name=lambda k: k.label), "median friendliness above every other's, significantly")


def _pooled_time(view: _ClaimView, policy: str) -> float:
    t = view.table
    rows = t[(t["policy"] == policy) & t["success"].astype(bool)]
    v = rows["completion_time"].astype(float).dropna()
    return float(v.median()) if len(v) else math.nan


def _efficient_overall(p: str, view: _ClaimView, others: list[str]) -> Outcome:
    mine = _pooled_time(view, p)
    holds, parts = [], []
    for o in others:
        theirs = _pooled_time(view, o)
        if math.isfinite(mine) and math.isfinite(theirs):
            holds.append(mine < theirs)
            parts.append(f"{o} {theirs:.2f} s")
    return claim(holds, f"median over all successes {mine:.2f} s; " + ", ".join(parts))


def _never_worse(p: str, view: _ClaimView, others: list[str]) -> Outcome:
    """Per (other, measure, condition): not worse with a Holm-adjusted paired p below the
    level; untestable where no paired test of one condition can reach it."""
    parts = Parts()
    measures = [m for m, b in BETTER.items() if b]
    family = max(1, len(view.conditions))
    floor = min_attainable_p(view.n_sets)
    reach = math.isfinite(floor) and floor * family < view.t_sig
    for o in others:
        for t in paired_tests(view.sets, o, [p], measures):
            i, a = (int(x[1:]) for x in t.condition.split("_"))
            name = f"{t.measure} vs {o} in {t.condition}"
            same = view.identical((i, a), p, o)
            fixed = [view.fixed((i, a), q, "rate") for q in (p, o)] \
                if t.measure == "success" else []
            if same is not None or (fixed and all(f.exact and f.lo == 1.0 for f in fixed)):
                parts.construct(name, "equal by construction: " + (
                    same.reason if same is not None else "both rates fixed at 100 %"))
            elif not reach:
                parts.lacking(name, f"{NOT_ENOUGH_SETS}: {view.n_sets} per condition give "
                                 f"a smallest paired p of {floor:.2g}, not below "
                                 f"{view.t_sig:g} / {family} (Holm)")
            else:
                bad = math.isfinite(t.p_adjusted) and t.p_adjusted < view.t_sig and \
                    t.direction * BETTER[t.measure] < 0
                parts.case(name, not bad)
    worse = parts.failing()
    ev = ("significantly worse: " + listing(worse) if worse else
          "never significantly worse" if parts.evidence else
          NOT_ENOUGH_SETS if not reach else "no case of evidence")
    return parts.outcome(ev)


def _less_helpful_more_friendly(p: str, view: _ClaimView, others: list[str]) -> Outcome:
    if p == "negative":
        return Outcome("n/a", "the claim compares a policy with the negative one, not with "
                       "itself", cases=Cases())
    if "negative" not in others:
        return Outcome("n/a", "the negative policy is not in the run", cases=Cases())
    holds = []
    for c in view.conditions:
        a, b = view.cell(c, p), view.cell(c, "negative")
        holds.append(bool(a["helpfulness"].median() < b["helpfulness"].median()
                          and a["friendliness"].median() > b["friendliness"].median()))
    return claim(holds, f"less helpful and more friendly than negative in {sum(holds)} of "
                        f"{len(holds)} conditions")


CLAIMS: tuple[Claim, ...] = (
    Claim("most-successful-every-condition",
          "the bell-shaped policy had the best success rate all conditions",
          "Results of the Simulations/Success Rate and Completion Time",
          "In each condition the policy's success rate is >= every other policy's in the "
          "run (ties count as best); cases: conditions; comparisons the run's world fixes "
          "(a rate no approach can lower, two policies that are one function) are certain.",
          _most_successful),
    Claim("most-friendly-significant",
          "Among all the uncertainty conditions, the bell-shaped policy had the highest "
          "friendliness, and its friendliness was statistically different from others",
          "Results of the Simulations/Friendliness",
          "In each condition the policy's median friendliness is above every other "
          "policy's with a two-sided Mann-Whitney p below the significance level; cases: "
          "conditions (a policy that is one function with this one there: certain).",
          _most_friendly),
    Claim("more-efficient-overall",
          "The bell-shaped policy was more efficient in overall",
          "Results of the Simulations/Success Rate and Completion Time",
          "The median completion time over all successful approaches is below every other "
          "policy's; cases: the other policies.", _efficient_overall, "other policies"),
    Claim("never-worse",
          "The new arbitration model outperformed or performed equivalently to the current "
          "policies in all the uncertainty combinations across all the measures",
          "Conclusion",
          "Against every other policy, no condition where success, completion time or "
          "friendliness is worse with a paired p below the significance level after Holm's "
          "correction over the conditions; cases: (other policy, measure, condition); "
          "where no single condition's paired test can reach the level with the run's sets, "
          "the cases are untestable (not enough sets), never \"not worse\".", _never_worse,
          "(other policy, measure, condition) cases"),
    Claim("less-helpful-more-friendly",
          "while using the bell-shaped policy, the robotic agent was less helpful yet more "
          "friendly",
          "Discussion/Policy Evaluation",
          "Against the negative policy: median helpfulness lower and median friendliness "
          "higher in the condition; a majority claim is not made, every condition is a "
          "case.", _less_helpful_more_friendly),
)
"""The claims re-asked, in the order of the scorecard."""


def ask_claims(table: pd.DataFrame, policies: list[str], alpha: float,
               world: World | None = None) -> list[ClaimResult]:
    """Every claim asked of every policy of the run; `world` (the run's, `world_for`) makes
    the certain cases certain, without it every case is evidence."""
    out = []
    view = _ClaimView(table, [m for m, b in BETTER.items() if b], alpha, world)
    for c in CLAIMS:
        for p in policies:
            others = [o for o in policies if o != p]
            if not others:
                continue
            got = c.evaluate(p, view, others)
            cases = dataclasses.replace(got.cases if got.cases is not None else Cases(),
                                        noun=c.cases)
            out.append(ClaimResult(c.id, p, got.verdict, cases.evidence, cases.holding,
                                   got.evidence, cases.certain, cases.untestable,
                                   cases.text(got.verdict), list(got.construction)))
    return out

