"""The pre-registered finding rules (docs/world.md, 2026-12-17) on hand-built tables.

Each changed rule gets a small table on which the earlier reading and the
new one give different verdicts; each new finding gets tables both ways;
the by-construction label is derived from the config (and changes with it)
and shown in the text table, the JSON and the report section; the new
metrics columns are computed from a hand-written log.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.special import erf, erfinv
from scipy.stats import kruskal
from test_check import all_succeed, make_table, paper_world

from sbc_cli.check import CheckResult, check, evaluate_findings
from sbc_cli.check.construction import World, world_for
from sbc_cli.check.experiment import evaluate_experiment_findings
from sbc_cli.check.levels import LevelsRun, levels_config, levels_rows
from sbc_cli.check.rules import FindingResult
from sbc_cli.config import Config
from sbc_cli.logs.writer import SessionLogWriter
from sbc_cli.metrics.compute import compute_metrics
from sbc_cli.stats.compare import compare
from sbc_cli.stats.experiment import experiment_analysis
from sbc_cli.stats.groups import kruskal_wallis

CFG = Config()
CAL = {"calibration": {"sigma_n": [0.0, 0.0627, 0.0886, 0.1085, 0.1233, 0.1242],
                       "sigma_a": [0.0, 0.02, 0.04, 0.06, 0.08, 0.10]},
       "seed": 0, "sets": 20}
DRAWS = {"seed": 0, "sets": 20}  # the sweep's Theta draws: the time limit's derivation


def trial(**kw: object) -> Config:
    return dataclasses.replace(CFG, trial=dataclasses.replace(CFG.trial, **kw))


def res(table: pd.DataFrame, config: Config = CFG, world: World | None = None
        ) -> dict[str, FindingResult]:
    return {r.id: r for r in evaluate_findings(table, compare(table), None, config=config,
                                               world=world)}


# ---- the world's derivations, by hand --------------------------------------------------

def test_world_derives_from_the_policies_and_the_config():
    w = world_for(CFG, CAL)
    # negative alpha within 1 cm of the target at sigma_a = 2 cm: erf(0.01 erfinv(0.45) / 0.02)
    want = float(erf(0.01 * erfinv(0.45) / 0.02))
    assert w.peak_alpha("negative", 5, 1, 0.01) == pytest.approx(want, abs=1e-12)
    assert not w.can_stall("negative", 5, 1).holds and w.can_stall("negative", 5, 0).holds
    # the positive policy near its target: erf(1 / a), a = 1 - (sigma_n - D)^2 / E
    a = 1 - (0.1242 - CFG.model.D) ** 2 / CFG.model.E
    assert w.peak_alpha("positive", 5, 3, 0.01) == pytest.approx(float(erf(1 / a)), abs=1e-3)
    assert w.neg_bell_cannot_fail(1).holds and not w.neg_bell_cannot_fail(0).holds
    assert w.positive_is_bell(0).holds and not w.positive_is_bell(1).holds
    # a stall's anchor lies within 10 mm + the 2 mm stall ball of the wrong bolt: at the
    # earliest (180.3 - 12) mm / A' = 6.73 s, step 135, after step 160 - 1 - 40 = 119
    arrival = (min(w.home_to_bolt_m) - 0.01 - 0.002) / CFG.human.speed
    assert arrival == pytest.approx(6.73, abs=0.01)
    assert w.earliest_anchor_step() == 135 and w.stall_deadline_step(4) == 119
    assert w.no_autonomy_cannot_fail().holds
    # the time limit: derived from the run's Theta draws, not derivable without them
    assert w.latest_success_step(4) is not None and w.latest_success_step(4) < 1200
    assert not world_for(CFG, {"calibration": CAL["calibration"]}).no_autonomy_cannot_fail().holds


@pytest.mark.parametrize("config, neg_bell, no_autonomy", [
    (trial(stuck_rule="progress"), False, False),
    (trial(stuck_nominal_radius=math.inf), False, False),
    (trial(stuck_window=1.0), True, False),  # step 135 is not after 160 - 1 - 20 = 139
    (dataclasses.replace(CFG, estimate=dataclasses.replace(CFG.estimate, reading="per-axis")),
     False, True),  # conf_au(offset) = erf(sqrt(3) erfinv(0.45)) = 0.70
])
def test_by_construction_depends_on_the_config(config: Config, neg_bell: bool,
                                               no_autonomy: bool):
    w = world_for(config, DRAWS)  # sigma_a from the config: the offset (/ sqrt 3 per axis)
    assert w.neg_bell_cannot_fail_at([1, 2, 3, 4, 5]).holds is neg_bell
    assert w.no_autonomy_cannot_fail().holds is no_autonomy
    got = res(make_table(paper_world), config)
    assert got["success-100-negative-bell-with-autonomy"].by_construction is neg_bell
    assert got["success-100-no-autonomy"].by_construction is no_autonomy
    # the verdict itself is evaluated as before
    assert got["success-100-negative-bell-with-autonomy"].verdict == "yes"


def test_estimates_come_from_the_manifest_then_the_table():
    assert world_for(CFG, CAL).sigma_n[5] == 0.1242
    t = make_table(paper_world)
    t["sigma_n"] = t["intent_level"].map(lambda i: 0.01 * i)
    t["sigma_a"] = t["autonomy_level"].map(lambda a: 0.02 * a)
    w = world_for(CFG, None, t)
    assert w.sigma_n[3] == pytest.approx(0.03) and "table" in w.source
    assert world_for(CFG).sigma_n == (None,) * 6  # no calibration given: unknown


# ---- changed rules: old reading vs new ------------------------------------------------

def _times(gap: dict[tuple[int, int], float]) -> pd.DataFrame:
    """Bell minus negative median completion time per condition (others 12 s)."""
    def spec(i: int, a: int, p: str) -> dict[str, float]:
        g = gap.get((i, a), 0.0)
        return {"time": 12.0 - g if p == "negative" else 12.0}
    return make_table(spec, intents=(0, 1), autonomies=(0, 1))


def test_advantage_shrinks_needs_an_initial_advantage_and_an_overtaking():
    # no initial advantage anywhere (negative slower from the start): the old rule said yes
    # (the gap "shrinks" from -0.2 to -0.8); the premise is absent: no
    r = res(_times({(0, 0): -0.2, (0, 1): -0.5, (1, 0): -0.5, (1, 1): -0.8}))
    assert r["time-negative-advantage-shrinks"].verdict == "no"
    assert "premise" in r["time-negative-advantage-shrinks"].explanation
    # an advantage that shrinks but never turns: old yes, new no
    r = res(_times({(0, 0): 1.0, (0, 1): 0.5, (1, 0): 0.5, (1, 1): 0.2}))
    assert r["time-negative-advantage-shrinks"].verdict == "no"
    # shrinks and overpasses in every row and column: yes
    r = res(_times({(0, 0): 1.0, (0, 1): -0.5, (1, 0): -0.5, (1, 1): -1.0}))
    assert r["time-negative-advantage-shrinks"].verdict == "yes"


def test_one_failure_in_600_does_not_undermine():
    def spec(i: int, a: int, p: str) -> dict[str, float]:
        s = paper_world(i, a, p)
        if i == 5 and a == 0:
            s["rate"] = 599 / 600
        return s

    t = make_table(spec, n=600, intents=(4, 5), autonomies=(0,))
    r = res(t)["success-intent-l5-lowers"]
    assert r.verdict == "no", r.evidence  # the old "below L4" gave yes
    t2 = make_table(lambda i, a, p: {**paper_world(i, a, p), "rate": 0.9 if i == 5 else 1.0},
                    n=600, intents=(4, 5), autonomies=(0,))
    assert res(t2)["success-intent-l5-lowers"].verdict == "yes"  # exactly 10 points


def test_l5_bell_ties_by_construction_allowed_and_labelled():
    def spec(i: int, a: int, p: str) -> dict[str, float]:
        s = paper_world(i, a, p)
        if i == 5:
            s["rate"] = {0: {"positive": 0.5, "bell": 0.5, "negative": 0.2}}.get(
                a, {"positive": 0.1, "bell": 1.0, "negative": 1.0})[p]
        return s

    r = res(make_table(spec))["success-l5-bell-more-successful"]
    # the old rule: bell not strictly above positive at a0, nor negative at a1-a5: no
    assert r.verdict == "yes", r.evidence
    assert not r.by_construction and len(r.construction) == 2
    assert any("equal by construction" in c for c in r.construction)  # positive = bell, a0
    assert any("both fixed at 1" in c for c in r.construction)  # a1-a5: neither can fail
    assert r.details["evidence_cases"] == 6  # negative at a0, positive at a1-a5
    assert (r.cases.evidence, r.cases.certain) == (6, 6)
    # an observed tie at 100 % that the world does not fix is evidence against "strictly
    # more successful" (the earlier hand-made waiver allowed every tie at 100 %)
    def tied(i: int, a: int, p: str) -> dict[str, float]:
        s = spec(i, a, p)
        if i == 5 and a == 1 and p == "positive":
            s["rate"] = 1.0
        return s

    r2 = res(make_table(tied))["success-l5-bell-more-successful"]
    assert r2.verdict == "partly" and "a1: bell 100 % vs positive 100 %" in r2.evidence


def test_friendliness_slightly_only_at_low_intent():
    def spec(i: int, a: int, p: str) -> dict[str, float]:
        s = paper_world(i, a, p)
        if a == 0 and p == "negative":
            s["friend"] = s["friend"] - (0.05 if i <= 1 else 0.2)
        return s

    r = res(make_table(spec))["friend-positive-equals-bell-no-autonomy"]
    assert r.verdict == "yes", r.evidence  # the old rule: 0.2 is not "slightly" at L2-L5
    assert r.construction and "sigma_a = 0" in r.construction[0]

    def spec2(i: int, a: int, p: str) -> dict[str, float]:
        s = spec(i, a, p)
        if a == 0 and p == "negative" and i == 0:
            s["friend"] = s["friend"] - 0.15  # not slight at L0
        return s

    assert res(make_table(spec2))["friend-positive-equals-bell-no-autonomy"].verdict == "partly"


def test_help_negative_highest_is_a_majority_claim():
    def spec(i: int, a: int, p: str) -> dict[str, float]:
        s = paper_world(i, a, p)
        if p == "negative" and i * 6 + a >= 20:  # highest in 20 of 36
            s["help"] = 0.0
        return s

    r = res(make_table(spec))["help-negative-highest"]
    assert r.verdict == "yes" and "20/36" in r.evidence  # the old "every condition": partly


def test_positive_under_20_needs_the_stalls_at_the_nominal_target():
    t = make_table(paper_world)
    fail = ~t["success"].astype(bool)
    t["end_to_nominal_m"] = np.where(fail, 0.0005, 0.02)
    assert res(t)["success-positive-under-20"].verdict == "yes"
    # the same rates, but the failures ran out of time far from the robot's target
    t.loc[fail & (t["policy"] == "positive"), "sim_outcome"] = "timeout"
    r = res(t)["success-positive-under-20"]
    assert r.verdict == "no" and "0 of 18 failures" in r.evidence  # the old rule: yes
    # ... or stalled 3 cm from it, beyond stuck_nominal_radius (1 cm)
    t.loc[fail, "sim_outcome"] = "stuck"
    t.loc[fail, "end_to_nominal_m"] = 0.03
    assert res(t)["success-positive-under-20"].verdict == "no"
    assert res(t, trial(stuck_nominal_radius=0.04))["success-positive-under-20"].verdict == "yes"


def test_positive_equals_bell_halves_carry_no_evidence():
    r = res(make_table(paper_world))
    for fid in ("help-positive-equals-bell-no-autonomy", "help-positive-bell-same-when-low",
                "success-bell-best", "friend-bell-highest-significant"):
        assert r[fid].construction and not r[fid].by_construction, fid
    assert r["help-positive-equals-bell-no-autonomy"].details["evidence_cases"] == 6
    assert r["help-positive-bell-same-when-low"].details["evidence_cases"] == 2
    # with an offset at autonomy L0 the two policies differ: the halves are evidence again
    shifted = trial(autonomy_levels_m=(0.01, 0.02, 0.04, 0.06, 0.08, 0.10))
    r2 = res(make_table(paper_world), shifted)
    assert not r2["help-positive-equals-bell-no-autonomy"].construction
    assert r2["help-positive-equals-bell-no-autonomy"].details["evidence_cases"] == 12


def test_untestable_per_policy_from_alpha():
    # intent L5 at autonomy L1-L5 only: the lowest level is a1, where neither the negative
    # nor the bell-shaped policy's alpha can reach 0.5 within 1 cm of its target
    t = make_table(all_succeed, intents=(4, 5), autonomies=(1, 2, 3, 4, 5))
    w = world_for(CFG, CAL)
    r = res(t, world=w)["success-l5-rises-with-autonomy"]
    assert r.verdict == "untestable"
    assert "negative policy's alpha stays below 0.5 within 10 mm" in r.explanation
    assert "bell policy's alpha stays below 0.5" in r.explanation
    # an observed failure shows a failure was possible: testable again
    t2 = make_table(lambda i, a, p: {**all_succeed(i, a, p),
                                     "rate": 0.5 if (i, a) == (5, 1) else 1.0},
                    intents=(4, 5), autonomies=(1, 2, 3, 4, 5))
    assert res(t2, world=w)["success-l5-rises-with-autonomy"].verdict == "yes"


# ---- new findings -----------------------------------------------------------------------

def test_help_bell_different_from_others():
    def spec(diff: bool):
        def f(i: int, a: int, p: str) -> dict[str, float]:
            s = paper_world(i, a, p)
            s["help"] = 0.3 if (p == "bell" or not diff or (p == "positive" and a == 0)) \
                else {"negative": 0.6, "positive": 0.4}[p]
            return s
        return f

    yes = res(make_table(spec(True)))["help-bell-different-from-others"]
    assert yes.verdict == "yes" and yes.construction  # bell = positive at a0, labelled
    assert yes.details["evidence_cases"] == 36 + 30 - 2  # positive: not at a0 nor i0-1_a1
    assert res(make_table(spec(False)))["help-bell-different-from-others"].verdict == "no"


# ---- the label in text, JSON and the report ---------------------------------------------

def test_the_label_in_text_json_and_report():
    cr = check(table=make_table(paper_world), run_illus=False)
    text = cr.to_text()
    assert ", 2 yes by construction, " in text.splitlines()[0]
    assert "not resampled (opt-in: --resamples N)" in text.splitlines()[0]
    assert "[yes, by construction] success-100-no-autonomy" in text
    assert "[0 evidence, 15 certain]" in text and "  construction: " in text
    assert "  cases: yes, with no case of evidence among the 15" in text
    assert cr.get("success-100-no-autonomy").cases_text == (
        "yes, with no case of evidence among the 15 (condition, policy) cells; 15 certain by "
        "construction")
    # this table's negative and bell-shaped rates at intent L5 with an offset are below the
    # 100 % the world fixes: those comparisons are counted as evidence, and said so
    bell_best = cr.get("success-bell-best")
    assert (bell_best.cases.evidence, bell_best.cases.certain) == (6, 30)
    assert "the data contradict: " in bell_best.evidence
    doc = cr.to_json()
    assert doc["counts"]["yes_by_construction"] == 2
    assert doc["counts"]["yes"] == doc["counts"]["yes_with_evidence"] + 2
    item = {f["id"]: f for f in doc["findings"]}["success-100-negative-bell-with-autonomy"]
    assert item["by_construction"] is True and "0.450" in item["by_construction_parts"][0]
    section = cr.report_section()
    table = section.tables[0]
    col = table.columns.index("by construction")
    cells = {row[0]: row[col] for row in table.rows}
    assert cells["success-100-no-autonomy"].startswith("by construction: ")
    assert cells["success-bell-best"].startswith("part by construction: ")
    assert cells["time-bell-efficient-overall"] == ""
    assert section.counts["yes by construction"] == 2
    assert table.rows[0][table.columns.index("cases")].startswith("yes, with no case of ")
    # under the progress rule nothing is by construction at autonomy L1-L5
    progress = check(table=make_table(paper_world), run_illus=False,
                     config=trial(stuck_rule="progress"))
    assert progress.counts["yes_by_construction"] == 0
    assert CheckResult(progress.findings).exit_code(strict=True) == 0


# ---- experiment rules -------------------------------------------------------------------

CONDS = {"LL": (5.0, 0.01), "LH": (5.0, 0.03), "HL": (10.0, 0.01), "HH": (10.0, 0.03)}


def _exp_rows(help_: dict[str, dict[str, float]], still: dict[str, float] | None = None,
              rate: dict[str, float] | None = None, n: int = 12) -> pd.DataFrame:
    out = []
    for c, (tau, off) in CONDS.items():
        for p in ("positive", "negative", "bell"):
            r = (rate or {}).get(p, 1.0)
            for k in range(n):
                ok = k < round(r * n)
                out.append({"participant": f"S{k % 4}", "condition": c, "policy": p,
                            "trial": k, "source": f"{c}/{p}/{k}.mcap", "approach": k,
                            "success": ok, "completion_time": 10.0 + 0.1 * k if ok else math.nan,
                            "helpfulness": help_[c][p] + 0.001 * k,
                            "friendliness": 0.8 + 0.001 * k,
                            "standstill_s": (still or {}).get(p, 0.5) + 0.01 * k,
                            "intent_tau_s": tau, "autonomy_offset_m": off})
    return pd.DataFrame(out)


def _exp(rows: pd.DataFrame, scores: pd.DataFrame | None = None, sim: pd.DataFrame | None = None,
         levels: LevelsRun | None = None) -> dict[str, FindingResult]:
    ed = experiment_analysis(rows, CFG)
    if scores is not None:
        ed.scores = scores
        ed.score_compare = compare(scores, measures=("positive_score", "negative_score"),
                                   group_by=("condition",), thresholds=CFG.stats.exp_thresholds)
    return {f.id: f for f in evaluate_experiment_findings(ed, CFG, sim, levels=levels)}


def test_exp_help_negative_highest_exactly_three_of_four():
    def h(top_in: int) -> dict[str, dict[str, float]]:
        return {c: {"positive": 0.3, "bell": 0.3, "negative": 0.6 if k < top_in else 0.1}
                for k, c in enumerate(CONDS)}

    verdicts = [_exp(_exp_rows(h(k)))["exp-help-negative-highest"].verdict for k in range(5)]
    # the earlier "all but at most one" gave yes for four of four
    assert verdicts == ["no", "no", "partly", "yes", "partly"]


def _scores(neg_shift: dict[str, float], pos_shift: dict[str, float], bell: dict[str, float],
            n: int = 8) -> pd.DataFrame:
    out = []
    for c in CONDS:
        for p in ("positive", "negative", "bell"):
            for k in range(n):
                base = bell[c] + {"bell": 0.0, "negative": neg_shift[c],
                                  "positive": pos_shift[c]}[p]
                out.append({"participant": f"S{k}", "condition": c, "policy": p, "trial": k,
                            "positive_score": base + k % 4, "negative_score": base + (k + 1) % 4})
    return pd.DataFrame(out)


def test_questionnaire_tests_per_condition():
    same = dict.fromkeys(CONDS, 15.0)
    # negative 1.5 points below bell everywhere: a moderate difference per condition
    s = _scores(dict.fromkeys(CONDS, -1.5), dict.fromkeys(CONDS, -6.0), same)
    r = _exp(_exp_rows({c: {"positive": 0.3, "bell": 0.3, "negative": 0.6} for c in CONDS}),
             s)
    ps = [float(v) for v in compare(s[s["policy"] != "positive"],
                                    measures=("positive_score", "negative_score"),
                                    group_by=("condition",),
                                    thresholds=CFG.stats.exp_thresholds).tests["p_adjusted"]]
    assert all(0.01 <= p < 0.05 for p in ps), ps
    assert r["exp-quest-moderately-different-from-negative"].verdict == "yes"
    assert r["exp-quest-significantly-different-from-positive"].verdict == "yes"
    assert r["exp-quest-bell-similar-across-conditions"].verdict == "yes"
    # a large negative difference is significant, not "moderate"
    far = _exp(_exp_rows({c: {"positive": 0.3, "bell": 0.3, "negative": 0.6} for c in CONDS}),
               _scores(dict.fromkeys(CONDS, -6.0), dict.fromkeys(CONDS, -6.0), same))
    assert far["exp-quest-moderately-different-from-negative"].verdict == "no"
    # bell's scores shifted by condition: not similar (Kruskal-Wallis p < 0.05)
    moved = _exp(_exp_rows({c: {"positive": 0.3, "bell": 0.3, "negative": 0.6} for c in CONDS}),
                 _scores(dict.fromkeys(CONDS, -1.5), dict.fromkeys(CONDS, -6.0),
                         {"LL": 10.0, "LH": 14.0, "HL": 18.0, "HH": 22.0}))
    assert moved["exp-quest-bell-similar-across-conditions"].verdict == "no"
    assert "Kruskal-Wallis" in moved["exp-quest-bell-similar-across-conditions"].evidence


def test_positive_hh_lowest_and_negative_higher_at_low_autonomy():
    rows = _exp_rows({c: {"positive": 0.3, "bell": 0.3, "negative": 0.6} for c in CONDS})
    pos = {"LL": -5.0, "LH": -6.0, "HL": -5.5, "HH": -8.0}
    neg = {"LL": -1.0, "LH": -3.0, "HL": -1.0, "HH": -3.0}
    r = _exp(rows, _scores(neg, pos, dict.fromkeys(CONDS, 15.0)))
    assert r["exp-quest-positive-hh-lowest"].verdict == "yes"
    assert r["exp-quest-negative-higher-low-autonomy"].verdict == "yes"
    r2 = _exp(rows, _scores({"LL": -3.0, "LH": -1.0, "HL": -3.0, "HH": -1.0},
                            {"LL": -8.0, "LH": -6.0, "HL": -5.5, "HH": -5.0},
                            dict.fromkeys(CONDS, 15.0)))
    assert r2["exp-quest-positive-hh-lowest"].verdict == "no"
    assert r2["exp-quest-negative-higher-low-autonomy"].verdict == "no"


def test_positive_more_standstill():
    h = {c: {"positive": 0.3, "bell": 0.3, "negative": 0.6} for c in CONDS}
    more = _exp(_exp_rows(h, {"positive": 2.0, "negative": 0.5, "bell": 0.4}))
    assert more["exp-positive-more-standstill"].verdict == "yes"
    less = _exp(_exp_rows(h, {"positive": 0.1, "negative": 0.5, "bell": 0.4}))
    assert less["exp-positive-more-standstill"].verdict == "no"


def _sim_at_levels(positive_rate: float) -> pd.DataFrame:
    rows = []
    for tau, off in CONDS.values():
        for p in ("positive", "negative", "bell"):
            for k in range(10):
                rows.append({"policy": p, "intent_tau_s": tau, "autonomy_offset_m": off,
                             "success": k < 10 * (positive_rate if p == "positive" else 1.0)})
    return pd.DataFrame(rows)


def test_positive_not_as_low_as_a_simulation_at_the_experiments_levels():
    h = {c: {"positive": 0.3, "bell": 0.3, "negative": 0.6} for c in CONDS}
    rows = _exp_rows(h, rate={"positive": 0.5})
    # the inputs' simulation at the experiment's levels
    got = _exp(rows, sim=_sim_at_levels(0.1))["exp-positive-not-as-low-as-simulated"]
    assert got.verdict == "yes" and "inputs' simulation" in got.evidence
    assert _exp(rows, sim=_sim_at_levels(0.8))["exp-positive-not-as-low-as-simulated"].verdict \
        == "partly"  # lowest in every condition, but below the simulation
    # a sweep at other levels does not count; the run sbc check makes does
    other = _sim_at_levels(0.1).assign(intent_tau_s=4.0)
    assert _exp(rows, sim=other)["exp-positive-not-as-low-as-simulated"].verdict == "n/a"
    run = LevelsRun(_sim_at_levels(0.1), sets=10, seed=0, elapsed_s=1.0)
    ran = _exp(rows, sim=other, levels=run)["exp-positive-not-as-low-as-simulated"]
    assert ran.verdict == "yes" and "10 sets, seed 0" in ran.evidence
    failed = LevelsRun(pd.DataFrame(), 10, 0, 0.1, "ConfigError: bad")
    assert "it failed: ConfigError" in _exp(rows, levels=failed)[
        "exp-positive-not-as-low-as-simulated"].explanation


def test_levels_config_and_rows():
    lc = levels_config(CFG)
    assert lc.trial.intent_levels_s == (5.0, 10.0)
    assert lc.trial.autonomy_levels_m == (0.01, 0.03)
    assert lc.trial.stuck_window == CFG.trial.stuck_window  # the simulation's rules
    assert set(levels_rows(_sim_at_levels(0.1), CFG)) == set(CONDS)
    assert levels_rows(pd.DataFrame(), CFG) == {}


@pytest.mark.slow
def test_levels_simulation_runs_the_engine_deterministically():
    from sbc_cli.check.levels import _CACHE, levels_simulation

    a = levels_simulation(CFG, sets=1, seed=3)
    assert not a.error and len(a.rows) == 4 * 3 * 6
    assert set(levels_rows(a.rows, CFG)) == set(CONDS)
    _CACHE.clear()
    b = levels_simulation(CFG, sets=1, seed=3)
    cols = ["policy", "intent_tau_s", "autonomy_offset_m", "success", "helpfulness"]
    pd.testing.assert_frame_equal(a.rows[cols], b.rows[cols])


# ---- the statistics helper and the new metrics columns ----------------------------------

def test_kruskal_wallis_helper():
    g = [[1, 2, 3, 4], [2, 3, 4, 5], [6, 7, 8, 9]]
    r = kruskal_wallis(g)
    assert r.p == pytest.approx(kruskal(*g).pvalue) and r.sizes == (4, 4, 4)
    assert kruskal_wallis([[3, 3], [3, 3, 3]]).p == 1.0  # identical: scipy refuses
    assert not kruskal_wallis([[1, 2], []]).tested  # one group: no test
    assert kruskal_wallis([[1, math.nan, 2], [5, 6]]).sizes == (2, 2)


def test_end_to_nominal_and_standstill_from_a_log(tmp_path: Path):
    meta = {"source": "sbc simulate", "policy": "positive", "success_radius": 0.01,
            "sigma_n": 0.05, "sigma_a": "not a number"}
    nominal = [0.3, 0.0, 0.1]
    with SessionLogWriter(tmp_path / "s.mcap", meta) as log:
        log.approach_event(0, {"approach": 0, "event": "start", "bolt": 1})
        for k in range(8):
            moving = k < 5
            x = [0.02, 0, 0] if moving or k == 7 else [0.0005, 0, 0]  # 7: pushes, stalled
            m = [0.02, 0, 0] if moving else [0.0, 0, 0]
            tip = [0.2 + 0.001 * min(k, 5), 0.0, 0.1]
            log.write_step(k * 50_000_000, 0, 0.05 * k, tip, x, [0.02, 0, 0], m, 0.5, 0.5, 1.0,
                           2, nominal, 1, [0.5, 0.0, 0.1])
        log.approach_event(400_000_000, {"approach": 0, "event": "end", "outcome": "stuck",
                                         "duration": 0.35})
    row = compute_metrics([tmp_path], CFG).approaches.iloc[0]
    assert row["end_to_nominal_m"] == pytest.approx(0.3 - 0.205)
    assert row["standstill_s"] == pytest.approx(2 * 0.05)  # steps 5 and 6: both at rest
    assert row["sigma_n"] == 0.05 and math.isnan(row["sigma_a"])  # a bad value: NaN


def test_rule_texts_come_from_the_values_used():
    t = make_table(paper_world, intents=(4, 5), autonomies=(0,))
    default = res(t)
    other = res(t, trial(stuck_window=3.0, stuck_nominal_radius=0.04))
    assert "W = 2 s" in default["success-intent-l5-lowers"].rule
    assert "within 10 mm" in default["success-intent-l5-lowers"].rule
    got = other["success-intent-l5-lowers"].rule
    assert "W = 3 s" in got and "within 40 mm" in got and "W = 2 s" not in got
    assert "within 40 mm" in other["success-positive-under-20"].rule
    assert "at any distance" in res(t, trial(stuck_nominal_radius=math.inf))[
        "success-positive-under-20"].rule
    assert "W = 3 s" in other["illus-stuck-trail-minus-one"].rule
