"""The one rule engine of `sbc check` (issue 17): generic predicates, pinned outputs.

The findings that compare policies per condition are data evaluated by the
predicates of `sbc_cli.check.predicates`; their evidence texts were
pre-registered with the findings, so these tests pin them, character for
character, on tables small enough that every number is checked by hand (5
fully separated values against 5 give the exact two-sided Mann-Whitney
p = 2 / C(10, 5) = 0.0079, 4 against 4 give 2 / C(8, 4) = 0.029, identical
samples p = 1). They also hold the engine to its own rules: every
statistical test goes through `sbc_cli.stats` (the size rule of every
library function is in tests/test_layers.py).
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import mannwhitneyu, spearmanr
from test_check import make_table

from sbc_cli.check import check
from sbc_cli.check.construction import Derivation, Fixed, world_for
from sbc_cli.check.experiment import evaluate_experiment_findings
from sbc_cli.check.predicates import Case, PerCondition, Summary, Versus, above, below
from sbc_cli.check.rules import Outcome, View
from sbc_cli.check.simulation import evaluate_findings
from sbc_cli.config import Config
from sbc_cli.stats.compare import compare
from sbc_cli.stats.experiment import experiment_analysis
from sbc_cli.stats.ranks import mann_whitney, min_mann_whitney_p, spearman

ROOT = Path(__file__).resolve().parents[1]
CFG = Config()
P5 = "p=0.0079"  # 2 / 252: five separated values against five, exact
AT_L0 = ("at autonomy L0 sigma_a = 0, so conf_au = 1 at every d > 0 and the bell-shaped "
         "alpha is the positive one; both run from the same draws")


# ---- the statistics every finding uses -------------------------------------------------

def test_rank_tests_are_scipys_with_the_degenerate_cases_explicit():
    rng = np.random.default_rng(0)
    x, y = rng.normal(0, 1, 30), rng.normal(0.5, 1, 40)
    ref = mannwhitneyu(x, y, alternative="two-sided")
    got = mann_whitney(x, y)
    assert (got.U, got.p) == (float(ref.statistic), float(ref.pvalue))
    assert mann_whitney(np.arange(5.0), np.arange(5.0) + 10).p == pytest.approx(2 / 252)
    assert min_mann_whitney_p(4, 4) == pytest.approx(2 / 70) and min_mann_whitney_p(0, 3) == 1
    assert spearman([0, 1, 2, 3], [0.3, 0.2, 0.9, 1.0]) == pytest.approx(
        float(spearmanr([0, 1, 2, 3], [0.3, 0.2, 0.9, 1.0]).statistic))
    assert math.isnan(spearman([0, 1, 2], [1.0, 1.0, 1.0]))  # no variation: no correlation
    assert math.isnan(spearman([3], [1.0]))


def test_mann_whitney_is_scipys_to_the_bit_on_random_and_tied_samples():
    """The normal approximation computed in stats/ranks.py (scipy's formula, its order)
    gives scipy's U and p exactly, the exact method is scipy's own call."""
    rng = np.random.default_rng(7)
    for k in range(600):
        n1, n2 = (int(v) for v in rng.integers(1, 90, 2))
        x, y = [(rng.normal(0, 1, n1), rng.normal(0.3, 1, n2)),
                (rng.integers(0, 5, n1).astype(float), rng.integers(0, 6, n2).astype(float)),
                (np.round(rng.normal(8, 1, n1), 2), np.round(rng.normal(8.1, 1, n2), 2)),
                (np.ones(n1), np.ones(n2))][k % 4]
        ref = mannwhitneyu(x, y, alternative="two-sided")
        got = mann_whitney(x, y)
        assert (got.U, got.p) == (float(ref.statistic), float(ref.pvalue)), (k, n1, n2)


def test_check_runs_no_test_of_its_own():
    """Every statistical test of the findings goes through sbc_cli.stats."""
    for path in (ROOT / "sbc_cli" / "check").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert not node.module.startswith("scipy"), (path.name, node.module)
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith("scipy") for a in node.names), path.name


# ---- the predicates on a stub view -----------------------------------------------------

class _Stub(View):
    """Two conditions with fixed values; p is 0.001 against bell, else NaN."""

    t_sig = 0.01
    VALUES = {("c1", "bell"): 0.5, ("c1", "positive"): 0.4, ("c1", "negative"): math.nan,
              ("c2", "bell"): 0.5, ("c2", "positive"): 0.6, ("c2", "negative"): 0.5}

    def na(self, what: str) -> Outcome:
        return Outcome("n/a", f"no data: {what}")

    def label(self, cond: object) -> str:
        return str(cond)

    def value(self, cond: object, policy: str, measure: str) -> float:
        return self.VALUES[(str(cond), policy)]

    def pair_p(self, cond: object, measure: str, x: str, y: str) -> float:
        return 0.001 if "bell" in (x, y) else math.nan


def _spec(**versus: object) -> PerCondition:
    return PerCondition(lambda v: ["c1", "c2"], missing="both conditions",
                        versus=(Versus("bell", "m", ("positive", "negative"),
                                       name=lambda k: f"{k.label}/{k.other or 'all'}",
                                       **versus),),
                        report=Summary(lambda t: f"{t.count}", failing="not in"))


class _OneFunction(_Stub):
    """c2's bell and negative are one function (both 0.5): a tie the rule allows."""

    def identical(self, cond: object, x: str, y: str) -> Derivation | None:
        return Derivation(True, "equal") if cond == "c2" and {x, y} == {"bell", "negative"} \
            else None


class _FixedRates(_Stub):
    """c1's bell rate fixed at 0.5 and its positive at 0.4 by the world: decided there."""

    def fixed(self, cond: object, policy: str, measure: str) -> Fixed:
        if cond == "c1" and policy in ("bell", "positive"):
            return Fixed.at({"bell": 0.5, "positive": 0.4}[policy], f"{policy} fixed")
        return Fixed.bounds("rate")


def test_each_other_policy_is_one_case_unless_certain_or_skipped():
    out = _spec(holds=above, test="significant",
                skip=lambda k: k.cond == "c1" and k.other == "negative")(_OneFunction())
    # c1/positive holds (0.5 > 0.4, p 0.001); c2/positive fails (0.5 < 0.6); c2/negative is
    # one function with bell (certain), c1/negative skipped: the verdict rests on the others
    assert out.evidence == "1/2; not in c2/positive" and out.verdict == "partly"
    assert out.construction == ("c2 vs negative: equal by construction (a tie the rule "
                                "allows): equal",) and not out.by_construction
    assert out.details == {"evidence_cases": 2, "holding": 1, "certain_cases": 1,
                           "untestable": []}
    assert (out.cases.evidence, out.cases.certain) == (2, 1)


def test_values_the_world_fixes_decide_a_comparison():
    # c1: bell fixed at 0.5 above positive fixed at 0.4: "above" holds for every value the
    # world allows (certain); "below" for none (impossible: untestable)
    up = _spec(holds=above, skip=lambda k: k.other == "negative")(_FixedRates())
    assert (up.cases.evidence, up.cases.certain, up.cases.untestable) == (1, 1, 0)
    assert up.construction[0].startswith('c1 vs positive: "above" holds for every value')
    down = _spec(holds=below, skip=lambda k: k.other == "negative")(_FixedRates())
    assert (down.cases.evidence, down.cases.certain, down.cases.untestable) == (1, 0, 1)
    assert 'impossible by construction, "below" holds for no value' in down.evidence
    # a test on top of a relation the world decides is still evidence (its p is not fixed)
    tested = _spec(holds=above, test="significant",
                   skip=lambda k: k.other == "negative")(_FixedRates())
    assert (tested.cases.evidence, tested.cases.certain) == (2, 0)
    # the world fixing values the data contradict: counted as evidence, and said so
    _FixedRates.VALUES = {**_Stub.VALUES, ("c1", "bell"): 0.45}
    try:
        odd = _spec(holds=above, skip=lambda k: k.other == "negative")(_FixedRates())
    finally:
        _FixedRates.VALUES = _Stub.VALUES
    assert (odd.cases.evidence, odd.cases.certain) == (2, 0)
    assert "the data contradict: c1/positive" in odd.evidence


def test_against_the_others_extreme_is_one_case_per_condition():
    out = _spec(holds=above, against="max")(_Stub())
    # c1: max(0.4, nan) is 0.4 (the builtin keeps the first), 0.5 > 0.4 holds;
    # c2: max(0.6, 0.5) = 0.6, fails
    assert out.evidence == "1/2; not in c2/all"
    only = PerCondition(lambda v: [], missing="both conditions", versus=(),
                        report=Summary(lambda t: ""))(_Stub())
    assert only.verdict == "n/a" and only.evidence == "no data: both conditions"


def test_cases_read_their_condition():
    k = Case(_Stub(), (3, 4), "bell", 1.0, 0.0)
    assert (k.i, k.a, k.label) == (3, 4, "(3, 4)")


# ---- simulation findings: pinned on a hand-checked table -------------------------------

def _world(i: int, a: int, p: str) -> dict[str, float]:
    """Negative most helpful, faster and less friendly than bell; positive = bell at a0."""
    help_ = {"negative": 0.6, "bell": 0.3, "positive": 0.3 if a == 0 else 0.32}[p]
    friend = {"bell": 0.9, "negative": 0.85,
              "positive": 0.9 if a == 0 else (0.87 if i == 1 else 0.5)}[p]
    return {"help": help_, "friend": friend, "time": 11.0 if p == "negative" else 12.0}


@pytest.fixture(scope="module")
def sim() -> dict[str, object]:
    t = make_table(_world, intents=(0, 1), autonomies=(0, 1), n=5)
    res = evaluate_findings(t, compare(t), None, config=CFG, world=world_for(CFG, None, t))
    return {r.id: r for r in res}


def test_comparisons_of_policies_per_condition_are_pinned(sim):
    r = sim["help-negative-highest"]
    assert (r.verdict, r.evidence) == (
        "yes", "negative's median helpfulness above both others' in 4/4 conditions")
    assert r.details == {"evidence_cases": 4, "holding": 4, "certain_cases": 0,
                         "untestable": []}
    r = sim["time-negative-faster-when-low"]
    assert r.verdict == "yes" and r.details == {} and r.explanation == ""
    assert r.evidence == "negative faster and significant in 4/4: " + "; ".join(
        f"{c} neg 11.00 s vs bell 12.00 s ({P5})" for c in ("i0_a0", "i0_a1", "i1_a0", "i1_a1"))
    # positive vs negative is the extra test (mann_whitney), positive vs bell the compare's
    r = sim["friend-positive-least-friendly"]
    assert (r.verdict, r.details) == ("partly", {})
    assert r.evidence == (
        "positive less friendly than bell and negative, significantly (positive vs negative: "
        f"an extra two-sided Mann-Whitney U), in 3/4 comparisons; not in i1_a1 pos 0.870 vs "
        f"negative 0.850 ({P5})")


def test_by_construction_parts_of_comparisons_are_pinned(sim):
    r = sim["help-bell-different-from-others"]
    assert (r.verdict, r.by_construction) == ("yes", False)
    # bell vs negative in all four; vs positive equal by construction at a0, and the low
    # block leaves a1 out
    assert r.evidence == ("bell's helpfulness different from the other policy's with p < 0.01 "
                          "in 4/4 comparisons")
    assert r.construction == ("i0_a0 vs positive, i1_a0 vs positive: equal by construction "
                              f"(a tie the rule allows): {AT_L0}",)
    assert (r.cases.evidence, r.cases.certain) == (4, 2)
    r = sim["friend-positive-equals-bell-no-autonomy"]
    assert r.verdict == "yes"
    assert r.evidence == ("autonomy L0: bell significantly above negative at every intent "
                          "level, by less than 0.1 at L0-L1 (and positive = bell where not by "
                          "construction), in 4/4 checks")
    assert r.construction == ("i0_a0 vs bell, i1_a0 vs bell: equal by construction (a tie "
                              f"the rule allows): {AT_L0}",)
    r = sim["help-positive-bell-same-when-low"]
    assert r.verdict == "no"
    assert r.evidence == ("positive vs bell helpfulness not significant in 0/2 conditions not "
                          f"equal by construction: i0_a1 positive vs bell {P5}, i1_a1 positive "
                          f"vs bell {P5}")


# ---- experiment findings: pinned on hand-made sessions ---------------------------------

CONDS = {"LL": (5.0, 0.01), "LH": (5.0, 0.03), "HL": (10.0, 0.01), "HH": (10.0, 0.03)}
POSITIVE_OK = {"LL": 3, "LH": 1, "HL": 3, "HH": 2}  # of 4 approaches


def _sessions() -> pd.DataFrame:
    rows = []
    for c, (tau, off) in CONDS.items():
        for p in ("positive", "negative", "bell"):
            for k in range(4):
                ok = k < (POSITIVE_OK[c] if p == "positive" else 3 if p == "negative" else 4)
                rows.append({"source": f"{c}_{p}_{k}.mcap", "participant": f"P{k}",
                             "condition": c, "policy": p, "trial": 0, "success": ok,
                             "completion_time": 10.0 + k if ok else math.nan,
                             "helpfulness": {"negative": 0.6}.get(p, 0.2) + 0.01 * k,
                             "friendliness": 0.5 + 0.01 * k + (0.05 if c[1] == "H" else 0),
                             "intent_tau_s": tau, "autonomy_offset_m": off})
    return pd.DataFrame(rows)


def test_experiment_comparisons_and_trends_are_pinned():
    ed = experiment_analysis(_sessions(), CFG)
    res = {r.id: r for r in evaluate_experiment_findings(ed, CFG)}
    r = res["exp-bell-most-successful"]
    assert (r.verdict, r.evidence) == (
        "yes", "bell's success rate >= both others': holds in 4/4 (LL: bell 100 %, best "
        "other 75 %; LH: bell 100 %, best other 75 %; HL: bell 100 %, best other 75 %; HH: "
        "bell 100 %, best other 75 %)")
    assert r.details == {"cases": 4, "holding": 4}
    r = res["exp-help-positive-same-as-bell"]  # identical samples: p = 1 everywhere
    assert r.evidence == ("positive vs bell helpfulness not significant: holds in 4/4 (LL: p=1; "
                          "LH: p=1; HL: p=1; HH: p=1)")
    r = res["exp-help-negative-highest"]  # all four, the paper says three: one off
    assert r.verdict == "partly" and r.evidence.startswith(
        "negative's median helpfulness the highest (ties count) in 4 of 4 conditions (paper: "
        "3 of 4, 3 here): holds in 4/4 (LL: negative 0.615, others 0.215/0.215;")
    r = res["exp-positive-lower-with-high-autonomy"]
    assert (r.verdict, r.evidence) == (
        "yes", "positive's success rate falls with autonomy uncertainty: holds in 2/2 (LL 75 % "
        "-> LH 25 %; HL 75 % -> HH 50 %)")
    r = res["exp-friend-negative-rises-autonomy"]  # +0.05 at the larger offset: "small"
    assert (r.verdict, r.evidence) == (
        "yes", "negative's median friendliness rises a little (by less than 0.1) with "
        "autonomy uncertainty: holds in 2/2 (LL 0.515 -> LH 0.565; HL 0.515 -> HH 0.565)")
    r = res["exp-negative-slower-significant"]  # 3 successes against 4 cannot reach 0.05
    assert r.verdict == "untestable" and r.explanation == (
        "sample sizes: LL 3 vs 4, LH 3 vs 4, HL 3 vs 4, HH 3 vs 4")


# ---- the header describes the data read (issue 17 item 9) -----------------------------

def test_the_header_describes_experiment_data(tmp_path: Path):
    table = _sessions()
    r = check(table=table, run_levels=False)
    head = r.to_text().splitlines()
    assert head[1] == ("data: 48 experiment approaches in 48 trial(s) of 4 participant(s), "
                       "conditions LL, LH, HL, HH; no simulated approach; "
                       f"config {CFG.digest()} (the documented defaults)")
    assert head[2].startswith("significant: p < 0.05, highly: p < 0.01 (the experiment "
                              "thresholds")
    assert not any(line.startswith("experiment:") for line in head[:6])
    section = r.report_section()
    assert "findings of the paper's experiment results" in section.paragraphs[0]
    assert any(p.startswith("Data: 48 experiment approaches") for p in section.paragraphs)


def test_the_header_describes_simulated_data_as_before():
    sim = make_table(_world, intents=(0, 1), autonomies=(0, 1), n=5)
    both = check(table=pd.concat([sim, _sessions()], ignore_index=True), run_illus=False,
                 run_levels=False)
    head = both.to_text().splitlines()
    assert head[1].startswith("data: 60 approaches in 4 conditions, 5 set(s) per condition, "
                              "seed 0; config ")
    assert head[2].startswith("significant: p < 0.01 (two-sided Mann-Whitney U, correction "
                              "none)")
    assert head[4] == ("experiment: 48 approaches in 48 trials of 4 participant(s), 0 "
                       "questionnaires, conditions LL, LH, HL, HH; significant: p < 0.05, "
                       "highly: p < 0.01")
    paragraphs = both.report_section().paragraphs
    assert "simulation results, policy illustration and experiment results" in paragraphs[0]
    assert paragraphs[3].startswith("Data: 60 approaches, 4 conditions, 5 set(s) per condition")
    assert paragraphs[4].startswith("experiment: 48 approaches")
