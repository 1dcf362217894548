"""Generic predicates: a finding that compares policies per condition, written as data.

Most of the paper's statements compare one policy's measure with other
policies' in each condition of a filter: "the negative policy had the
highest helpfulness", "the bell-shaped policy's friendliness was
statistically different from others". Such a finding is a `PerCondition`:
which conditions (`where`), one or more `Versus` comparisons evaluated in
each (the subject policy, the others, the measure, the relation and the
significance test, and which comparisons hold by construction or are left
out), and how the cases become an outcome (`Summary`, the simulation
findings' evidence form, or `Holds`, the experiment findings'). The
predicates read a `View` (`sbc_cli.check.rules`) through `value`, `pair_p`
and `label`, so they serve simulations and experiments alike. Findings whose
logic is unusual stay hand-written functions; this module knows no finding
and must not read files or print.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from sbc_cli.check.construction import Fixed
from sbc_cli.check.rules import (
    Outcome,
    Parts,
    View,
    case_outcome,
    count,
    listing,
    verdict_all,
)

__all__ = ["Case", "Holds", "PerCondition", "Relation", "Summary", "Tally", "Versus", "above",
           "at_least", "at_most", "below", "less_than_by"]


@dataclass(frozen=True)
class Relation:
    """mine R theirs, a condition on the difference mine - theirs that holds on a half-line
    (d > 0, d <= 0, d < 0.1, ...), so that over intervals of the two values it holds for
    every value when it holds at both ends of the difference's range, and for none when it
    fails at both."""

    name: str
    on_difference: Callable[[float], bool]

    def __call__(self, mine: float, theirs: float) -> bool:
        return bool(self.on_difference(mine - theirs))

    def over(self, mine: Fixed, theirs: Fixed) -> tuple[bool, bool]:
        """(holds for every value, holds for none) of two values in these intervals."""
        lo = self.on_difference(mine.lo - theirs.hi)
        hi = self.on_difference(mine.hi - theirs.lo)
        return bool(lo and hi), bool(not lo and not hi)


above = Relation("above", lambda d: d > 0)
below = Relation("below", lambda d: d < 0)
at_least = Relation("at least", lambda d: d >= 0)
at_most = Relation("at most", lambda d: d <= 0)


def less_than_by(x: float) -> Relation:
    """mine - theirs < x."""
    return Relation(f"less than {x:g} above", lambda d: d < x)


@dataclass(frozen=True)
class Case:
    """One comparison in one condition: the subject's value against another policy's (or,
    compared with all others at once, against their extreme), with the test's p."""

    view: Any  # the View (Any: the checks read their own view's attributes)
    cond: Any
    other: str  # the other policy; "" when compared with the others' extreme
    mine: float
    theirs: float
    values: dict[str, float] = field(default_factory=dict)  # the others compared, in order
    p: float = math.nan  # NaN without a test

    @property
    def label(self) -> str:
        return str(self.view.label(self.cond))

    @property
    def i(self) -> int:
        """A simulated condition's intent level."""
        return int(self.cond[0])

    @property
    def a(self) -> int:
        """A simulated condition's autonomy level."""
        return int(self.cond[1])


@dataclass(frozen=True)
class Versus:
    """The subject policy's measure against other policies' in one condition.

    `against` "each" makes one case per other policy (tested when `test` is
    "significant" or "same", p < or >= the view's threshold); "max" or "min"
    one case against the largest or smallest of the others' values (no test;
    the relation holds against the extreme exactly when it holds against each);
    "all" one case per condition that holds when every other's comparison does
    (each with its test).
    `holds(mine, theirs)` is the relation (None: the test alone decides); an
    other policy that `skip` names is left out by the rule.

    Each comparison is first asked of the run's world (`certainty`): certain
    when the world fixes its answer (two policies that are one function: a tie
    the rule allows; or a relation that holds for every value the world lets
    the two sides take), shown and never counted; impossible (untestable) when
    it holds for none of them; else evidence. A certain comparison whose
    observed values the world says cannot occur is counted as evidence.
    """

    subject: str
    measure: str
    others: tuple[str, ...]
    name: Callable[[Case], str]
    holds: Relation | None = None
    test: str | None = None
    against: str = "each"
    skip: Callable[[Case], bool] | None = None

    def add(self, view: View, cond: Any, parts: Parts) -> None:
        """This comparison's cases in `cond`, into `parts`."""
        mine = view.value(cond, self.subject, self.measure)
        left: dict[str, Case] = {}
        built: list[tuple[str, str]] = []
        contradicted = False
        for other in self.others:
            k = Case(view, cond, other, mine, view.value(cond, other, self.measure),
                     p=view.pair_p(cond, self.measure, self.subject, other)
                     if self.test else math.nan)
            status, reason, agrees = self.certainty(view, k)
            if status == "impossible" and agrees:
                # against the extreme every other must hold: one impossible makes the case so
                parts.impossible(self.name(k) if self.against == "each" else k.label, reason)
                return
            if status == "certain" and agrees:
                built.append((f"{k.label} vs {k.other}", reason))
            elif self.skip is None or not self.skip(k):
                if self.against == "each":
                    record = parts.case if status == "evidence" else parts.contradict
                    record(self.name(k), self._holds(view, k))
                else:
                    left[other] = k
                    contradicted |= status != "evidence"
        whole = self.against != "each" and not left
        for name, reason in built:
            # against the extreme, a certain other is a part of the condition's case: counted
            # once, as the case, only when every other is certain
            parts.construct(name if not whole else self._label(view, cond), reason,
                            counted=self.against == "each" or whole)
        if not left:
            return
        record = parts.contradict if contradicted else parts.case
        values = {o: k.theirs for o, k in left.items()}
        if self.against == "all":
            k = Case(view, cond, "", mine, math.nan, values)
            record(self.name(k), all(self._holds(view, c) for c in left.values()))
            return
        # the builtin max/min over the others in their order (a NaN first stays)
        extreme = max(values.values()) if self.against == "max" else min(values.values())
        k = Case(view, cond, "", mine, extreme, values)
        record(self.name(k), self._holds(view, k))

    @staticmethod
    def _label(view: View, cond: Any) -> str:
        return str(view.label(cond))

    def certainty(self, view: View, k: Case) -> tuple[str, str, bool]:
        """("certain" | "impossible" | "evidence", why, whether the observed values agree
        with what the world fixes)."""
        same = view.identical(k.cond, self.subject, k.other)
        if same is not None:  # one function, the same draws: every value equal
            agrees = k.mine == k.theirs or (math.isnan(k.mine) and math.isnan(k.theirs))
            return "certain", "equal by construction (a tie the rule allows): " + \
                same.reason, agrees
        if self.holds is None:
            return "evidence", "", True
        mine = view.fixed(k.cond, self.subject, self.measure)
        theirs = view.fixed(k.cond, k.other, self.measure)
        if not (mine.derived or theirs.derived):
            return "evidence", "", True
        agrees = mine.contains(k.mine) and theirs.contains(k.theirs)
        reason = "; ".join(dict.fromkeys(
            f.reason for f in (mine, theirs) if f.derived))
        if mine.exact and theirs.exact and mine.lo == theirs.lo:
            return "certain", f"both fixed at {mine.lo:g} (a tie the rule allows): " + \
                reason, agrees
        every, none = self.holds.over(mine, theirs)
        if every and self.test is None:
            return "certain", f"\"{self.holds.name}\" holds for every value the world " \
                "allows: " + reason, agrees
        if none:
            return "impossible", f"\"{self.holds.name}\" holds for no value the world " \
                "allows: " + reason, agrees
        return "evidence", "", True

    def _holds(self, view: View, k: Case) -> bool:
        ok = self.holds is None or self.holds(k.mine, k.theirs)
        if self.test == "significant":
            ok = ok and view.significant(k.p)
        elif self.test == "same":
            ok = ok and view.same(k.p)
        return ok


@dataclass(frozen=True)
class Tally:
    """What the report of a `PerCondition` reads: the view, the conditions, the cases."""

    view: Any
    conds: list[Any]
    parts: Parts

    @property
    def count(self) -> str:
        return count(self.parts.holds)

    @property
    def names(self) -> list[str]:
        return self.parts.names


@dataclass(frozen=True)
class Summary:
    """The simulation findings' outcome: `evidence(tally)`, then "; <failing> <the failing
    cases>" when `failing` is given and some fail.

    `most` makes it a majority claim; `counted` puts the case counts in the details
    (`Parts.outcome`), else the details are only `details(tally)` (the outcome's `cases`
    count them either way); `when_none` makes
    the finding n/a (with that text) when no evidence case is left.
    """

    evidence: Callable[[Tally], str]
    failing: str = ""
    most: bool = False
    counted: bool = True
    explain: Callable[[Tally], str] | None = None
    details: Callable[[Tally], dict[str, Any]] | None = None
    when_none: str = ""

    def __call__(self, t: Tally) -> Outcome:
        if self.when_none and not t.parts.evidence:
            result: Outcome = t.view.na(self.when_none)
            return result
        ev = self.evidence(t)
        if self.failing and t.parts.failing():
            ev += f"; {self.failing} {listing(t.parts.failing())}"
        expl = self.explain(t) if self.explain is not None else ""
        details = self.details(t) if self.details is not None else {}
        out = t.parts.outcome(ev, expl, details, most=self.most)
        if self.counted:
            return out
        return dataclasses.replace(out, details=details)


@dataclass(frozen=True)
class Holds:
    """The experiment findings' outcome: "what: holds in k/n (every case)", the verdict from
    `claim(k, n)` (default: a claim over every case)."""

    what: str | Callable[[Tally], str]
    claim: Callable[[int, int], str] | None = None

    def __call__(self, t: Tally) -> Outcome:
        holds = t.parts.holds
        verdict = verdict_all(holds) if self.claim is None else \
            self.claim(sum(holds), len(holds))
        what = self.what if isinstance(self.what, str) else self.what(t)
        return case_outcome(verdict, what, t.parts.evidence)


@dataclass(frozen=True)
class PerCondition:
    """A claim over conditions: in each condition `where` selects, every `Versus` gives its
    cases, in order; n/a (with `missing`) when no condition is selected."""

    where: Callable[[Any], list[Any]]
    versus: tuple[Versus, ...]
    missing: str
    report: Callable[[Tally], Outcome]

    def __call__(self, view: View) -> Outcome:
        conds = self.where(view)
        if not conds:
            return view.na(self.missing)
        parts = Parts()
        for cond in conds:
            for v in self.versus:
                v.add(view, cond, parts)
        return self.report(Tally(view, conds, parts))
