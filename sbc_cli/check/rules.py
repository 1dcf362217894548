"""The findings' shared vocabulary: verdicts, outcomes, cases, the finding record, formatting.

Every finding of `sbc check`, simulated or experimental, is a `Finding`: an
id, the paper's statement and section, its rule text and a check that turns
a `View` of the data into an `Outcome` (verdict, evidence, explanation,
details, what holds by construction); `Finding.result` makes the
`FindingResult` that the JSON, the text table and the report show. The
verdict rules of docs/findings.md live here once: `verdict_all` (a claim
over a set of cases: yes when every case holds, partly from one half),
`verdict_most` (a majority claim: yes above one half, partly from one
quarter), and `Parts`, a finding's cases sorted into evidence,
by-construction and untestable ones. The number formats every evidence
text uses are here too, so one measure reads the same in every finding.
This module must not know a particular finding, read files or print.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from string import Template
from typing import Any

import numpy as np

from sbc_cli.check.construction import Derivation, Fixed
from sbc_cli.config import Config

__all__ = [
    "NOT_REPRODUCED",
    "TESTED",
    "VERDICTS",
    "Cases",
    "Finding",
    "FindingResult",
    "Outcome",
    "Parts",
    "View",
    "all_cases",
    "case_outcome",
    "claim",
    "cond_label",
    "count",
    "listing",
    "num",
    "pct",
    "pct_whole",
    "pval",
    "template_rule",
    "verdict_all",
    "verdict_most",
]

VERDICTS: tuple[str, ...] = ("yes", "partly", "no", "untestable", "n/a")
"""Every verdict a finding can get, in report order."""
NOT_REPRODUCED: frozenset[str] = frozenset({"no", "partly", "untestable"})
"""The verdicts that `sbc check --strict` counts as not reproduced."""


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


# --------------------------------------------------------------------------- formatting


def cond_label(i: int, a: int) -> str:
    """A simulated condition's label, "i2_a3"."""
    return f"i{i}_a{a}"


def pct(r: float) -> str:
    """A rate in percent, one decimal ("97.5 %"), whole at the ends ("0 %", "100 %")."""
    return "-" if not math.isfinite(r) else f"{100 * r:.0f} %" if r in (0.0, 1.0) \
        else f"{100 * r:.1f} %"


def pct_whole(r: float) -> str:
    """A rate in whole percent ("38 %"): the experiment's few approaches per cell."""
    return "-" if not math.isfinite(r) else f"{100 * r:.0f} %"


def num(v: float | None, spec: str = ".3f") -> str:
    """A measured value, "-" when there is none."""
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def pval(p: float) -> str:
    """A p value, "no test" when none could be made."""
    return "no test" if not math.isfinite(p) else f"p={p:.2g}"


def listing(items: Sequence[str], limit: int = 6) -> str:
    """Items joined by commas, the ones beyond `limit` counted."""
    if len(items) <= limit:
        return ", ".join(items)
    return ", ".join(items[:limit]) + f", ... ({len(items) - limit} more)"


def count(holds: Sequence[bool]) -> str:
    """"k/n": how many of the cases hold."""
    return f"{sum(bool(h) for h in holds)}/{len(holds)}"


def jsonable(v: Any) -> Any:
    """Details as JSON: numpy scalars to Python, NaN and infinities to None."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(float(v)) else None
    return v


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Cases:
    """How much a verdict rests on: its cases of evidence (and how many hold), the certain
    ones (fixed by the world's construction: shown, never counted) and the untestable ones
    (the world makes their claim impossible, or the run lacks a precondition)."""

    evidence: int = 0
    holding: int = 0
    certain: int = 0
    untestable: int = 0
    noun: str = "cases"

    @property
    def total(self) -> int:
        return self.evidence + self.certain + self.untestable

    def text(self, verdict: str) -> str:
        """"yes on 1 of 36 conditions (1 holds); 35 certain by construction"."""
        if not self.total:
            return f"{verdict}: no case"
        head = (f"{verdict} on {self.evidence} of {self.total} {self.noun} "
                f"({self.holding} {'holds' if self.holding == 1 else 'hold'})"
                if self.evidence else f"{verdict}, with no case of evidence among the "
                f"{self.total} {self.noun}")
        tail = [f"{self.certain} certain by construction"] if self.certain else []
        tail += [f"{self.untestable} untestable"] if self.untestable else []
        return "; ".join([head, *tail])

    def to_dict(self) -> dict[str, Any]:
        return {"evidence": self.evidence, "holding": self.holding, "certain": self.certain,
                "untestable": self.untestable, "noun": self.noun}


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
        cases: how many cases of evidence the verdict rests on, how many are certain.
        stability: the share of resamples of the run's sets that give the same verdict
            (`sbc_cli.check.resample`), None when not resampled.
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
    cases: Cases = field(default_factory=Cases)
    stability: Stability | None = None

    @property
    def cases_text(self) -> str:
        """The verdict with its evidence: "yes on 1 of 36 conditions (1 holds); 35 certain
        by construction"."""
        return self.cases.text(self.verdict)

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
                "explanation": self.explanation, "details": jsonable(self.details),
                "by_construction": self.by_construction,
                "by_construction_parts": list(self.construction),
                "cases": self.cases.to_dict(), "cases_text": self.cases_text,
                "stability": None if self.stability is None else self.stability.to_dict()}

    @property
    def construction_label(self) -> str:
        """"by construction", "part by construction" or "" (text table and report)."""
        if self.by_construction:
            return "by construction"
        return "part by construction" if self.construction else ""


@dataclass(frozen=True)
class Stability:
    """How sure a verdict is: the share of resamples of the run's sets (the paired unit)
    that give the same verdict."""

    same: int
    resamples: int
    threshold: float
    note: str = ""

    @property
    def share(self) -> float:
        return self.same / self.resamples if self.resamples else math.nan

    @property
    def fragile(self) -> bool:
        return self.resamples > 0 and self.share < self.threshold

    def text(self, verdict: str) -> str:
        if not self.resamples:
            return f"not resampled ({self.note})" if self.note else "not resampled"
        mark = f"; fragile (under {100 * self.threshold:g} %)" if self.fragile else ""
        return f"{verdict} in {100 * self.share:.0f} % of {self.resamples} resamples{mark}"

    def to_dict(self) -> dict[str, Any]:
        return {"same": self.same, "resamples": self.resamples,
                "share": jsonable(self.share), "threshold": self.threshold,
                "fragile": self.fragile, "note": self.note}


@dataclass(frozen=True)
class Outcome:
    """What a finding's check says: the verdict and its evidence, before the rule text."""

    verdict: str
    evidence: str
    explanation: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    by_construction: bool = False
    construction: tuple[str, ...] = ()
    cases: Cases | None = None


TESTED = {"time": "completion_time", "help": "helpfulness", "friend": "friendliness"}
"""A view's cell attribute -> the per-approach measure its significance test compares."""


class View:
    """The data a finding's check reads: per-condition cells, tests, the config.

    `SimData` (simulations) and `ExpView` (experiments) are the two; the generic
    predicates of `sbc_cli.check.predicates` read them through `value`, `pair_p`
    and `label`, so one predicate serves both.
    """

    t_sig: float
    """"Significant" is p below this."""
    config: Config

    def significant(self, p: float) -> bool:
        return math.isfinite(p) and p < self.t_sig

    def same(self, p: float) -> bool:
        """Not significantly different (a test was possible)."""
        return math.isfinite(p) and p >= self.t_sig

    def na(self, what: str) -> Outcome:
        """The n/a outcome of a finding whose data is absent."""
        raise NotImplementedError

    def lacks(self, needs: str) -> Outcome | None:
        """The n/a outcome when the data a finding `needs` is absent, else None."""
        raise NotImplementedError

    def rule_text(self, rule: str | Callable[[Config], str]) -> str:
        """The rule with the values it is evaluated with filled in."""
        raise NotImplementedError

    def label(self, cond: Any) -> str:
        raise NotImplementedError

    def value(self, cond: Any, policy: str, measure: str) -> float:
        """The policy's value of a measure in the condition (a rate or a median)."""
        raise NotImplementedError

    def pair_p(self, cond: Any, measure: str, x: str, y: str) -> float:
        """The two-sided p of policy x against policy y on the measure, NaN without one."""
        raise NotImplementedError

    def fixed(self, cond: Any, policy: str, measure: str) -> Fixed:
        """What the run's world fixes of the policy's measure in the condition (default:
        only the measure's own bounds)."""
        return Fixed.bounds(measure)

    def identical(self, cond: Any, x: str, y: str) -> Derivation | None:
        """Why policies x and y are one function in the condition, or None (default)."""
        return None


def template_rule(rule: str, **values: str) -> str:
    """A rule text's `$name` placeholders filled in (the others left as they are)."""
    return Template(rule).safe_substitute(values)


@dataclass(frozen=True)
class Finding:
    """One qualitative finding of the paper and how to evaluate it.

    Attributes:
        id: stable, kebab-case identifier (experiment findings start with "exp-").
        section: the paper's section, "Section/Subsection".
        statement: the paper's statement, quoted or closely paraphrased.
        rule: the verdict rule with its thresholds: a text whose `$name`
            placeholders the view fills in (simulations), or a function of the
            config (experiments).
        needs: what data it needs: "sweep", "illustration" or "experiment".
    """

    id: str
    section: str
    statement: str
    rule: str | Callable[[Config], str]
    needs: str
    check: Callable[[Any], Outcome] = field(repr=False, compare=False)
    cases: str = "cases"
    """What a case is, for the counts ("conditions", "(condition, policy) cells", ...)."""

    def result(self, view: View) -> FindingResult:
        """Evaluate on one view of the data."""
        out = view.lacks(self.needs) or self.check(view)
        if out.verdict not in VERDICTS:  # pragma: no cover - a programming error
            raise ValueError(f"finding {self.id}: bad verdict {out.verdict!r}")
        explanation = "" if out.verdict == "yes" else out.explanation
        cases = out.cases if out.cases is not None else Cases()
        return FindingResult(id=self.id, statement=self.statement, section=self.section,
                             rule=view.rule_text(self.rule), verdict=out.verdict,
                             evidence=out.evidence, explanation=explanation,
                             details=out.details, by_construction=out.by_construction,
                             construction=out.construction,
                             cases=dataclasses.replace(cases, noun=self.cases))


# --------------------------------------------------------------------------- cases


@dataclass
class Parts:
    """A finding's cases sorted into evidence, certain and untestable ones.

    A certain case (the world's construction fixes its answer, docs/findings.md
    "Evidence and certainty") is shown, grouped by its reason, but carries no
    evidence; an untestable one is impossible by construction (its claim holds
    for no value the world allows) or lacks a physical precondition of the run.
    A certain case whose observed values the world says cannot occur is
    counted as evidence and named (`contradicted`): the derivation does not
    describe these data. The verdict rests on the evidence cases; with none
    left it is "untestable" when some case was, else "yes" by construction.
    """

    evidence: list[tuple[str, bool]] = field(default_factory=list)
    untestable: list[str] = field(default_factory=list)
    contradicted: list[str] = field(default_factory=list)
    _built: dict[str, list[str]] = field(default_factory=dict)
    _impossible: dict[str, list[str]] = field(default_factory=dict)
    _certain: dict[str, set[str]] = field(default_factory=dict)
    _lacking: dict[str, list[str]] = field(default_factory=dict)

    def case(self, name: str, holds: bool) -> None:
        self.evidence.append((name, bool(holds)))

    def construct(self, name: str, reason: str, counted: bool = True) -> None:
        """A certain case: shown with its reason, never counted as evidence; with
        `counted` False a certain part of an evidence case (shown only)."""
        self._built.setdefault(reason, []).append(name)
        if counted:
            self._certain.setdefault(reason, set()).add(name)

    def impossible(self, name: str, reason: str) -> None:
        """A case whose claim the world makes impossible: untestable, with its reason."""
        self._impossible.setdefault(reason, []).append(name)

    def lacking(self, name: str, reason: str) -> None:
        """A case the run cannot test (a precondition it lacks, such as the sets a test
        needs): untestable, grouped with the others of the same reason."""
        self._lacking.setdefault(reason, []).append(name)

    def contradict(self, name: str, holds: bool) -> None:
        """A case the world fixes but the data contradict: evidence, and named."""
        self.case(name, holds)
        self.contradicted.append(name)

    @property
    def construction(self) -> tuple[str, ...]:
        return tuple(f"{listing(names, 8)}: {reason}" for reason, names in self._built.items())

    @property
    def certain(self) -> int:
        """The certain cases (a condition's case counted once, whatever its reasons)."""
        return len(set().union(*self._certain.values())) if self._certain else 0

    @property
    def untestable_all(self) -> list[str]:
        """The untestable cases' reasons: the run's lacking preconditions, then the cases
        impossible by construction."""
        return (self.untestable
                + [f"{listing(names, 8)}: {reason}" for reason, names in self._lacking.items()]
                + [f"{listing(names, 8)}: impossible by construction, {reason}"
                   for reason, names in self._impossible.items()])

    @property
    def n_untestable(self) -> int:
        return len(self.untestable) + sum(len(n) for n in self._impossible.values()) + \
            sum(len(n) for n in self._lacking.values())

    @property
    def holds(self) -> list[bool]:
        return [h for _, h in self.evidence]

    @property
    def names(self) -> list[str]:
        return [name for name, _ in self.evidence]

    def failing(self) -> list[str]:
        return [name for name, h in self.evidence if not h]

    def verdict(self, most: bool = False) -> tuple[str, bool]:
        holds = self.holds
        if holds:
            return (verdict_most(sum(holds), len(holds)) if most else verdict_all(holds)), False
        if self.n_untestable:
            return "untestable", False
        return ("yes", True) if self._certain else ("n/a", False)

    @property
    def cases(self) -> Cases:
        return Cases(evidence=len(self.evidence), holding=sum(self.holds),
                     certain=self.certain, untestable=self.n_untestable)

    def outcome(self, evidence: str, explanation: str = "", details: dict[str, Any] | None = None,
                most: bool = False, verdict: str | None = None) -> Outcome:
        """The outcome of these cases; `verdict` overrides the all/most rule (a count
        rule), and is then still untestable or by construction without evidence."""
        rule_verdict, whole = self.verdict(most)
        if verdict is not None and self.evidence:
            rule_verdict = verdict
        untestable = self.untestable_all
        if untestable and rule_verdict != "untestable":
            evidence += "; not testable: " + listing(untestable, 4)
        if self.contradicted:
            evidence += ("; the world's construction fixes, but the data contradict: "
                         + listing(self.contradicted, 4) + " (counted as evidence)")
        if rule_verdict == "untestable":
            explanation = "Untestable in this run: " + "; ".join(untestable) + "."
        info = {**(details or {}), "evidence_cases": len(self.evidence),
                "holding": sum(self.holds), "certain_cases": self.certain,
                "untestable": untestable}
        return Outcome(rule_verdict, evidence, explanation, info, by_construction=whole,
                       construction=self.construction, cases=self.cases)


def claim(holds: Sequence[bool], evidence: str, explanation: str = "",
          details: dict[str, Any] | None = None, verdict: str | None = None) -> Outcome:
    """A claim whose every case is evidence (the world fixes none of them): `verdict_all`
    of the cases, or the given verdict (a count or majority rule)."""
    v = verdict if verdict is not None else verdict_all(holds)
    return Outcome(v, evidence, explanation, dict(details or {}),
                   cases=Cases(evidence=len(holds), holding=sum(bool(h) for h in holds)))


def case_outcome(verdict: str, what: str, cases: list[tuple[str, bool]]) -> Outcome:
    """A claim over named cases, every case listed: "what: holds in k/n (case; ...)", the
    failing ones as the explanation (the experiment findings' form)."""
    holds = [h for _, h in cases]
    failed = [name for name, h in cases if not h]
    ev = f"{what}: holds in {count(holds)} (" + "; ".join(name for name, _ in cases) + ")"
    expl = ("did not hold: " + "; ".join(failed)) if failed else ""
    return Outcome(verdict, ev, expl, {"cases": len(cases), "holding": sum(holds)},
                   cases=Cases(evidence=len(cases), holding=sum(holds)))


def all_cases(what: str, cases: list[tuple[str, bool]]) -> Outcome:
    """`case_outcome` of a claim over every case (`verdict_all`)."""
    return case_outcome(verdict_all([h for _, h in cases]), what, cases)
