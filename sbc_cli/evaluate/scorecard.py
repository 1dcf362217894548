"""The scorecard of `sbc evaluate`: where each policy stands against the reference.

From a per-approach metrics table of one sweep (every policy run from the
same sets) this module computes, without reading files:

- the headline per policy, overall and per uncertainty block (intent low /
  high x autonomy low / high, the paper's grouping of its experiment; the six
  simulated levels split into halves): success rate with its Wilson interval,
  median completion time (successes), median helpfulness and friendliness,
  each with its difference to the reference;
- per condition and measure the paired test (Wilcoxon signed-rank on the
  per-set differences, `sbc_cli.stats.paired`) beside the paper's unpaired
  Mann-Whitney U (`sbc_cli.stats.compare`), each Holm-corrected over the
  conditions of its (policy, measure), and the wins, ties and losses;
- per block of conditions and measure the paired test stratified by
  condition (`stratified_signed_rank`: the per-set differences of every
  condition of the block), Holm-corrected over the blocks of its (policy,
  measure), with the mean per-set difference and its interval: the test that
  has power with few sets;
- the smallest p each test can reach with the run's sets and the sets a
  condition needs to reach significance ("not enough sets" otherwise);
- the CI gate of `--fail-if-worse`.

The paper's claims re-asked of a policy are `sbc_cli.evaluate.claims`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from sbc_cli.config import Config
from sbc_cli.errors import ConfigError
from sbc_cli.stats.compare import compare
from sbc_cli.stats.paired import (
    BETTER,
    CORRECTIONS,
    PairedTest,
    SetTable,
    StratifiedTest,
    min_attainable_p,
    paired_tests,
    sets_needed,
    stratified_tests,
    tally,
)

__all__ = ["MEASURES", "GATE_MEASURES", "DEFAULT_MARGINS", "Block", "BlockTest", "blocks",
           "Headline", "Scorecard", "GateFailure", "score", "parse_gate", "parse_margins"]

MEASURES: tuple[str, ...] = ("success", "completion_time", "helpfulness", "friendliness")
GATE_MEASURES: tuple[str, ...] = ("success", "completion_time", "friendliness")
"""Measures a gate can fail on: those with a better direction (helpfulness has none)."""
DEFAULT_MARGINS: dict[str, float] = {"success": 0.05, "completion_time": 0.5,
                                     "friendliness": 0.05}
"""Overall margins of the gate (our choice): 5 points of success rate, 0.5 s of median
completion time (ten 20 Hz control steps), 0.05 of median friendliness (half the paper's
own example of a small friendliness gap, 0.1)."""
UNITS = {"success": "points", "completion_time": "s", "friendliness": "",
         "helpfulness": ""}


@dataclass(frozen=True)
class Block:
    """A group of conditions: intent low/high x autonomy low/high, or all."""

    name: str
    label: str
    intent: tuple[int, ...]
    autonomy: tuple[int, ...]

    def mask(self, table: pd.DataFrame) -> pd.Series:
        return table["intent_level"].isin(self.intent) & table["autonomy_level"].isin(
            self.autonomy)


def blocks(config: Config) -> list[Block]:
    """All conditions, then the four blocks; each level list split in halves (low first)."""
    n_i, n_a = len(config.trial.intent_levels_s), len(config.trial.autonomy_levels_m)
    lo_i, hi_i = tuple(range((n_i + 1) // 2)), tuple(range((n_i + 1) // 2, n_i))
    lo_a, hi_a = tuple(range((n_a + 1) // 2)), tuple(range((n_a + 1) // 2, n_a))

    def span(levels: tuple[int, ...]) -> str:
        return f"L{levels[0]}-L{levels[-1]}" if levels else "none"

    out = [Block("all", "all conditions", tuple(range(n_i)), tuple(range(n_a)))]
    for iname, il in (("low", lo_i), ("high", hi_i)):
        for aname, al in (("low", lo_a), ("high", hi_a)):
            if il and al:
                out.append(Block(f"{iname[0].upper()}{aname[0].upper()}",
                                 f"intent {iname} ({span(il)}) x autonomy {aname} ({span(al)})",
                                 il, al))
    return out


@dataclass(frozen=True)
class BlockTest:
    """One policy against the reference over one block's conditions, for one measure: the
    stratified paired test, Holm-adjusted over the blocks, and whether it can reach the
    significance level with the run's sets."""

    policy: str
    block: str
    measure: str
    test: StratifiedTest
    p_adjusted: float
    family: int  # the blocks of one (policy, measure): Holm's family
    alpha: float
    sets: int

    @property
    def reachable(self) -> bool:
        """The smallest p this test can give passes Holm's first (strictest) step."""
        return math.isfinite(self.test.min_p) and self.test.min_p * self.family < self.alpha

    @property
    def significant(self) -> bool:
        return math.isfinite(self.p_adjusted) and self.p_adjusted < self.alpha and \
            self.test.direction != 0

    @property
    def worse(self) -> bool:
        """Significantly worse than the reference (a measure with a better direction)."""
        return self.significant and self.test.direction * BETTER.get(self.measure, 0) < 0

    @property
    def verdict(self) -> str:
        """"better", "worse", "above"/"below" (helpfulness), "no significant difference",
        "not enough sets" or "no pairs" (a block without data)."""
        if not self.test.n_pairs:
            return "no pairs"
        if not self.reachable:
            return "not enough sets"
        if not self.significant:
            return "no significant difference"
        better = BETTER.get(self.measure, 0)
        if not better:
            return "above" if self.test.direction > 0 else "below"
        return "better" if self.test.direction * better > 0 else "worse"

    def text(self) -> str:
        """"success -24.6 points [-27.1, -22.0], p=1e-40 (all): worse"."""
        scale, unit = (100.0, " points") if self.measure == "success" else \
            (1.0, f" {UNITS[self.measure]}".rstrip())
        t = self.test
        return (f"{self.measure} {scale * t.mean_difference:+.3g}{unit} "
                f"[{scale * t.ci_low:+.3g}, {scale * t.ci_high:+.3g}], p={t.p:.2g} "
                f"(adjusted {self.p_adjusted:.2g}; {self.block}): {self.verdict}")

    def to_json(self) -> dict[str, Any]:
        result: dict[str, Any] = _plain({
            "policy": self.policy, "block": self.block, "measure": self.measure,
            **self.test.to_json(), "p_adjusted": self.p_adjusted, "family": self.family,
            "reachable": self.reachable,
            "sets_needed": sets_needed(self.test.strata, self.alpha / self.family, True),
            "verdict": self.verdict})
        return result


@dataclass
class Headline:
    """One policy in one block: its measures and their differences to the reference."""

    policy: str
    block: str
    approaches: int
    success: float
    success_ci: tuple[float, float]
    completion_time: float
    helpfulness: float
    friendliness: float
    delta: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        result: dict[str, Any] = _plain({
            "policy": self.policy, "block": self.block, "approaches": self.approaches,
            "success": self.success, "success_ci": list(self.success_ci),
            "completion_time": self.completion_time, "helpfulness": self.helpfulness,
            "friendliness": self.friendliness, "delta_to_reference": self.delta})
        return result


@dataclass
class GateFailure:
    """Why one policy fails the gate on one measure."""

    policy: str
    measure: str
    conditions: list[str]
    overall_delta: float
    margin: float
    blocks: list[str] = field(default_factory=list)

    @property
    def text(self) -> str:
        parts = []
        if self.blocks:
            parts.append(f"worse with significance over the conditions of {', '.join(self.blocks)} "
                         "(stratified paired test)")
        if self.conditions:
            parts.append(f"worse with significance in {', '.join(self.conditions)}")
        if math.isfinite(self.overall_delta) and self.overall_delta < -self.margin:
            unit = UNITS[self.measure]
            worse = -self.overall_delta * (100 if self.measure == "success" else 1)
            margin = self.margin * (100 if self.measure == "success" else 1)
            parts.append(f"worse overall by {worse:.3g} {unit} (margin {margin:g} {unit})"
                         .replace("  ", " "))
        return f"{self.policy}: {self.measure} " + "; ".join(parts)


@dataclass
class Scorecard:
    """Everything the scorecard page and JSON show."""

    reference: str
    policies: list[str]  # evaluated, in the run's order (reference excluded)
    all_policies: list[str]
    blocks: list[Block]
    headline: list[Headline]
    paired: list[PairedTest]
    unpaired: pd.DataFrame
    tallies: dict[tuple[str, str], dict[str, Any]]
    alpha: float
    sets: int
    conditions: list[str]
    gate: list[GateFailure] = field(default_factory=list)
    gate_measures: tuple[str, ...] = ()
    correction: str = "holm"
    margins: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    block_tests: list[BlockTest] = field(default_factory=list)

    @property
    def condition_family(self) -> int:
        """Holm's family of a per-condition test: the conditions (1 without correction)."""
        return len(self.conditions) if self.correction == "holm" else 1

    @property
    def conditions_reachable(self) -> bool:
        """Whether a single condition's paired test can reach the level after Holm."""
        floor = min_attainable_p(self.sets)
        return bool(self.sets) and floor * self.condition_family < self.alpha

    @property
    def condition_sets_needed(self) -> int | None:
        """The sets a condition needs for its paired test to reach the level after Holm."""
        return sets_needed(1, self.alpha / self.condition_family, False)

    def block_test(self, policy: str, block: str, measure: str) -> BlockTest | None:
        for t in self.block_tests:
            if (t.policy, t.block, t.measure) == (policy, block, measure):
                return t
        return None

    def gate_parts(self) -> list[str]:
        """What each part of the gate could test with the run's sets."""
        if not self.gate_measures:
            return []
        cond = ("per condition: " + ("can reach significance" if self.conditions_reachable
                else f"not enough sets ({self.sets} per condition; "
                     f"{self.condition_sets_needed} needed after {self.correction_text})"))
        blocked = [f"{t.policy} {t.measure} {t.block}" for t in self.block_tests
                   if t.measure in self.gate_measures and not t.reachable]
        block = ("per block (stratified): " + ("can reach significance in every block"
                 if not blocked else "not enough sets in " + ", ".join(blocked)))
        return [block, cond, "overall margins: " + ", ".join(
            f"{m} {self.margins.get(m, 0.0):g}" for m in self.gate_measures)]

    @property
    def gate_failed(self) -> bool:
        return bool(self.gate)

    @property
    def correction_text(self) -> str:
        """How the p values were adjusted, for captions: "Holm over the 36 conditions"."""
        if self.correction == "holm":
            return f"Holm's correction over the {len(self.conditions)} conditions"
        return "no correction for the conditions"

    def to_json(self) -> dict[str, Any]:
        return {
            "reference": self.reference, "policies": self.policies,
            "all_policies": self.all_policies, "sets": self.sets,
            "conditions": self.conditions,
            "significance": {"alpha": self.alpha, "correction": self.correction,
                             "family": "the conditions of one (policy, measure)",
                             "paired_test": "Wilcoxon signed-rank on per-set differences "
                                            "(scipy.stats.wilcoxon, two-sided)",
                             "unpaired_test": "Mann-Whitney U on approaches "
                                              "(scipy.stats.mannwhitneyu, two-sided)",
                             "min_attainable_paired_p": _plain(min_attainable_p(self.sets)),
                             "conditions_reachable": self.conditions_reachable,
                             "condition_sets_needed": self.condition_sets_needed,
                             "block_test": "Wilcoxon signed-rank stratified by condition on "
                                           "the per-set differences of a block's conditions "
                                           "(normal approximation, two-sided), Holm over the "
                                           "blocks of one (policy, measure); mean per-set "
                                           "difference with a 95 % normal interval"},
            "block_tests": [t.to_json() for t in self.block_tests],
            "blocks": [{"name": b.name, "label": b.label, "intent_levels": list(b.intent),
                        "autonomy_levels": list(b.autonomy)} for b in self.blocks],
            "headline": [h.to_json() for h in self.headline],
            "wins_ties_losses": [
                {"policy": p, "measure": m, **{k: v for k, v in t.items()},
                 "better": {1: "higher", -1: "lower", 0: "none"}[BETTER.get(m, 0)]}
                for (p, m), t in self.tallies.items()],
            "paired": [t.to_json() for t in self.paired],
            "unpaired": _records(self.unpaired),
            "gate": {"measures": list(self.gate_measures), "margins": self.margins,
                     "failed": self.gate_failed, "parts": self.gate_parts(),
                     "failures": [{"policy": g.policy, "measure": g.measure,
                                   "blocks": g.blocks, "conditions": g.conditions,
                                   "overall_delta": _plain(g.overall_delta),
                                   "margin": g.margin, "text": g.text} for g in self.gate]},
            "notes": self.notes,
        }


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(float(v)) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def _records(df: pd.DataFrame) -> list[dict[str, Any]]:
    return [_plain(r) for r in df.to_dict(orient="records")]


def parse_gate(text: str | None) -> tuple[str, ...]:
    """``"success,friendliness"`` -> the measures; raises ConfigError for others."""
    if not text:
        return ()
    aliases = {"time": "completion_time"}
    out = []
    for raw in text.split(","):
        name = aliases.get(raw.strip(), raw.strip())
        if name == "helpfulness":
            raise ConfigError("--fail-if-worse: helpfulness has no better direction (the "
                              "paper: more help is not always better); gate on success, "
                              "completion_time or friendliness")
        if name not in GATE_MEASURES:
            raise ConfigError(f"--fail-if-worse: unknown measure {raw.strip()!r}; use "
                              f"{', '.join(GATE_MEASURES)}")
        out.append(name)
    return tuple(dict.fromkeys(out))


def parse_margins(text: str | None) -> dict[str, float]:
    """``"success=0.1,completion_time=1"`` over DEFAULT_MARGINS; raises ConfigError."""
    margins = dict(DEFAULT_MARGINS)
    for item in (text or "").split(","):
        if not item.strip():
            continue
        key, eq, value = item.partition("=")
        key = {"time": "completion_time"}.get(key.strip(), key.strip())
        if not eq or key not in margins:
            raise ConfigError(f"--margin: expected MEASURE=VALUE with MEASURE one of "
                              f"{', '.join(margins)}, got {item.strip()!r}")
        try:
            v = float(value)
        except ValueError:
            raise ConfigError(f"--margin {key}: {value!r} is not a number") from None
        if not (math.isfinite(v) and v >= 0):
            raise ConfigError(f"--margin {key}: must be a finite number >= 0, got {value}")
        margins[key] = v
    return margins


def _median(v: pd.Series) -> float:
    v = pd.to_numeric(v, errors="coerce").dropna()
    return float(v.median()) if len(v) else math.nan


def _headline(table: pd.DataFrame, config: Config, reference: str, policies: list[str],
              block_list: list[Block]) -> list[Headline]:
    out: list[Headline] = []
    data = table.copy()
    data["__block"] = ""
    rows: list[pd.DataFrame] = []
    for b in block_list:
        part = data[b.mask(data)].copy()
        part["__block"] = b.name
        rows.append(part)
    stacked = pd.concat(rows, ignore_index=True)
    rates = compare(stacked, measures=("friendliness",), group_by=("__block",),
                    reference=reference).success
    ci = {(r["__block"], r["policy"]): (r["rate"], (r["ci_low"], r["ci_high"]))
          for r in rates.to_dict(orient="records")}
    for b in block_list:
        part = stacked[stacked["__block"] == b.name]
        for p in [reference, *policies]:
            rows_p = part[part["policy"] == p]
            ok = rows_p["success"].fillna(False).astype(bool)
            rate, interval = ci.get((b.name, p), (math.nan, (math.nan, math.nan)))
            out.append(Headline(p, b.name, int(len(rows_p)), float(rate), interval,
                                _median(rows_p.loc[ok, "completion_time"]),
                                _median(rows_p["helpfulness"]),
                                _median(rows_p["friendliness"])))
    by = {(h.block, h.policy): h for h in out}
    for h in out:
        ref = by.get((h.block, reference))
        if ref is not None:
            h.delta = {m: getattr(h, m) - getattr(ref, m) for m in MEASURES}
    return out


def _unpaired(table: pd.DataFrame, config: Config, reference: str,
              policies: list[str], correction: str) -> pd.DataFrame:
    """Mann-Whitney U per condition, corrected over the conditions of each (policy, measure)."""
    frames = []
    for p in policies:
        for m in MEASURES[1:]:
            sub = table[table["policy"].isin([p, reference])]
            res = compare(sub, measures=(m,), reference=reference,
                          thresholds=config.stats.sim_thresholds,
                          correction="holm" if correction == "holm" else None)
            frames.append(res.tests)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def score(table: pd.DataFrame, config: Config, reference: str = "bell",
          policies: Sequence[str] | None = None, gate: Sequence[str] = (),
          margins: dict[str, float] | None = None, correction: str = "holm") -> Scorecard:
    """The scorecard of a sweep's per-approach table (docs/evaluate.md).

    Args:
        table: rows with intent_level, autonomy_level, set, policy and the measures.
        config: the run's config (levels, significance level).
        reference: the policy every other one is scored against.
        policies: the evaluated policies (default: every other policy in the table).
        gate: measures on which a policy worse than the reference fails the gate.
        margins: the gate's overall margins (default DEFAULT_MARGINS).
        correction: "holm" (default) over the conditions of each (policy, measure),
            or "none".
    """
    if correction not in CORRECTIONS:
        raise ConfigError(f"--correction must be one of {', '.join(CORRECTIONS)}, "
                          f"got {correction!r}")
    present = [str(p) for p in dict.fromkeys(table["policy"].astype(str))]
    if reference not in present:
        raise ConfigError(f"reference policy {reference!r} is not in the run "
                          f"(policies: {', '.join(present)})")
    evaluated = [p for p in (policies or present) if p != reference]
    alpha = float(config.stats.sim_thresholds[1])
    block_list = blocks(config)
    set_table = SetTable(table, MEASURES)
    paired = paired_tests(set_table, reference, evaluated, MEASURES, _label, correction)
    sets = int(table.groupby(["intent_level", "autonomy_level"])["set"].nunique().min()) \
        if len(table) else 0
    conds = sorted({(int(i), int(a)) for i, a in
                    table[["intent_level", "autonomy_level"]].itertuples(index=False)})
    card = Scorecard(reference=reference, policies=evaluated, all_policies=present,
                     blocks=block_list,
                     headline=_headline(table, config, reference, evaluated, block_list),
                     paired=paired,
                     unpaired=_unpaired(table, config, reference, evaluated, correction),
                     tallies=tally(paired, alpha), alpha=alpha, sets=sets,
                     conditions=[_label(i, a) for i, a in conds], gate_measures=tuple(gate),
                     correction=correction,
                     margins=dict(margins or DEFAULT_MARGINS),
                     block_tests=_block_tests(set_table, reference, evaluated, block_list,
                                              alpha, sets, correction))
    if sets and not card.conditions_reachable:
        card.notes.append(
            f"Not enough sets per condition: with {sets} sets the smallest paired p of one "
            f"condition is {min_attainable_p(sets):.2g}; after {card.correction_text} no "
            f"condition can reach p < {alpha:g} ({card.condition_sets_needed} sets are "
            "needed), so the grid marks no condition and its ties say nothing. The tests "
            "over each block's conditions (stratified by condition) can, and drive the "
            "gate.")
    card.gate = _gate(card, gate)
    return card


def _block_tests(sets: SetTable, reference: str, policies: Sequence[str],
                 block_list: list[Block], alpha: float, n_sets: int,
                 correction: str) -> list[BlockTest]:
    """Per (policy, measure) the stratified paired test of every block, Holm over them."""
    groups = [(b.name, b.intent, b.autonomy) for b in block_list]
    return [BlockTest(p, g, m, t, q, family, alpha, n_sets) for p, g, m, t, q, family in
            stratified_tests(sets, reference, policies, MEASURES, groups, correction)]


def _label(i: int, a: int) -> str:
    return f"i{i}_a{a}"


def _gate(card: Scorecard, gate: Sequence[str]) -> list[GateFailure]:
    """A policy fails on a measure when it is worse with significance over a block's
    conditions (the stratified test) or in a condition, or worse overall than the margin."""
    out = []
    overall = {h.policy: h for h in card.headline if h.block == "all"}
    for p in card.policies:
        for m in gate:
            losses = card.tallies.get((p, m), {}).get("losses", [])
            worse = [t.block for t in card.block_tests
                     if (t.policy, t.measure) == (p, m) and t.worse]
            sign = BETTER[m]
            delta = overall[p].delta.get(m, math.nan) * sign  # > 0 is better
            margin = card.margins.get(m, 0.0)
            if worse or losses or (math.isfinite(delta) and delta < -margin):
                out.append(GateFailure(p, m, list(losses), delta, margin, worse))
    return out
