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

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from string import Template
from typing import Any

import numpy as np

from sbc_cli.config import Config

__all__ = [
    "NOT_REPRODUCED",
    "TESTED",
    "VERDICTS",
    "Finding",
    "FindingResult",
    "Outcome",
    "Parts",
    "View",
    "all_cases",
    "case_outcome",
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
                "explanation": self.explanation, "details": jsonable(self.details),
                "by_construction": self.by_construction,
                "by_construction_parts": list(self.construction)}

    @property
    def construction_label(self) -> str:
        """"by construction", "part by construction" or "" (text table and report)."""
        if self.by_construction:
            return "by construction"
        return "part by construction" if self.construction else ""


@dataclass(frozen=True)
class Outcome:
    """What a finding's check says: the verdict and its evidence, before the rule text."""

    verdict: str
    evidence: str
    explanation: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    by_construction: bool = False
    construction: tuple[str, ...] = ()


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

    def result(self, view: View) -> FindingResult:
        """Evaluate on one view of the data."""
        out = view.lacks(self.needs) or self.check(view)
        if out.verdict not in VERDICTS:  # pragma: no cover - a programming error
            raise ValueError(f"finding {self.id}: bad verdict {out.verdict!r}")
        explanation = "" if out.verdict == "yes" else out.explanation
        return FindingResult(id=self.id, statement=self.statement, section=self.section,
                             rule=view.rule_text(self.rule), verdict=out.verdict,
                             evidence=out.evidence, explanation=explanation,
                             details=out.details, by_construction=out.by_construction,
                             construction=out.construction)


# --------------------------------------------------------------------------- cases


@dataclass
class Parts:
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
        return tuple(f"{listing(names, 8)}: {reason}" for reason, names in self._built.items())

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
        if self.untestable:
            return "untestable", False
        return ("yes", True) if self._built else ("n/a", False)

    def outcome(self, evidence: str, explanation: str = "", details: dict[str, Any] | None = None,
                most: bool = False) -> Outcome:
        verdict, whole = self.verdict(most)
        if self.untestable and verdict != "untestable":
            evidence += "; not testable: " + listing(self.untestable, 4)
        if verdict == "untestable":
            explanation = "Untestable in this run: " + "; ".join(self.untestable) + "."
        info = {**(details or {}), "evidence_cases": len(self.evidence),
                "holding": sum(self.holds), "untestable": list(self.untestable)}
        return Outcome(verdict, evidence, explanation, info, by_construction=whole,
                       construction=self.construction)


def case_outcome(verdict: str, what: str, cases: list[tuple[str, bool]]) -> Outcome:
    """A claim over named cases, every case listed: "what: holds in k/n (case; ...)", the
    failing ones as the explanation (the experiment findings' form)."""
    holds = [h for _, h in cases]
    failed = [name for name, h in cases if not h]
    ev = f"{what}: holds in {count(holds)} (" + "; ".join(name for name, _ in cases) + ")"
    expl = ("did not hold: " + "; ".join(failed)) if failed else ""
    return Outcome(verdict, ev, expl, {"cases": len(cases), "holding": sum(holds)})


def all_cases(what: str, cases: list[tuple[str, bool]]) -> Outcome:
    """`case_outcome` of a claim over every case (`verdict_all`)."""
    return case_outcome(verdict_all([h for _, h in cases]), what, cases)
