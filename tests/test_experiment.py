"""Experiment sessions end to end: labels, analysis, findings, figures, the sample data."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from sbc_cli.check.experiment import (
    EXPERIMENT_FINDINGS,
    evaluate_experiment_findings,
    experiment_finding_ids,
    min_mannwhitney_p,
)
from sbc_cli.cli import main
from sbc_cli.config import Config
from sbc_cli.logs.writer import SessionLogWriter
from sbc_cli.metrics.compute import compute_metrics
from sbc_cli.report import experiment_figures as xfigs
from sbc_cli.stats.experiment import condition_labels, experiment_analysis

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_logs" / "experiment"
CONDS = {"LL": (5.0, 0.01), "LH": (5.0, 0.03), "HL": (10.0, 0.01), "HH": (10.0, 0.03)}


def test_condition_labels_from_labels_pairs_and_kinds():
    t = pd.DataFrame({
        "condition": ["HH", "", "", "", "", "LL"],
        "intent_tau_s": [np.nan, 10.0, 5.0, 4.0, 5.0, 5.0],
        "autonomy_offset_m": [np.nan, 0.01, 0.03, 0.04, 0.03, 0.01],
        "intent_level": [None, None, None, 2, None, None],
        "autonomy_level": [None, None, None, 2, None, None],
        "session_kind": ["experiment", "", "experiment", "", "practice", "teleop"]})
    # a pair of the config gives the label; levels mean simulation; other kinds are left out
    assert list(condition_labels(t, Config().experiment)) == ["HH", "HL", "LH", "", "", ""]


def _rows(rate: dict[str, float], H: dict[str, float], n: int = 12) -> pd.DataFrame:
    """Hand-made experiment rows: per policy a success rate and a helpfulness level."""
    rng = np.random.default_rng(3)
    out = []
    for c, (tau, off) in CONDS.items():
        for p in ("positive", "negative", "bell"):
            for k in range(n):
                ok = k < round(rate[p] * n)
                out.append({"source": f"{c}_{p}.mcap", "participant": f"P{k % 4}",
                            "condition": c, "policy": p, "trial": 0, "success": ok,
                            "completion_time": 10.0 + (3.0 if p == "negative" else 0.0)
                            + rng.normal(0, 0.2) if ok else math.nan,
                            "helpfulness": H[p] + rng.normal(0, 0.01),
                            "friendliness": {"bell": 0.95, "positive": 0.8,
                                             "negative": 0.7}[p] + rng.normal(0, 0.01),
                            "intent_tau_s": tau, "autonomy_offset_m": off})
    return pd.DataFrame(out)


def test_analysis_compares_per_condition_at_the_experiment_thresholds():
    cfg = Config()
    ed = experiment_analysis(_rows({"positive": 0.5, "negative": 0.75, "bell": 1.0},
                                   {"positive": 0.2, "negative": 0.6, "bell": 0.2}), cfg)
    assert ed.conditions == ["LL", "LH", "HL", "HH"]
    assert ed.compare is not None and ed.compare.thresholds == cfg.stats.exp_thresholds
    assert list(ed.compare.tests["condition"].unique()) == ["LL", "LH", "HL", "HH"]
    assert len(ed.trials) == 48 and set(ed.trials["approaches"]) == {3}
    res = {f.id: f for f in evaluate_experiment_findings(ed, cfg)}
    assert res["exp-bell-most-successful"].verdict == "yes"
    assert res["exp-bell-above-negative"].verdict == "partly"  # 25 points: not "close"
    assert res["exp-bell-greatly-above-positive"].verdict == "yes"
    assert res["exp-negative-slower-significant"].verdict == "yes"
    assert res["exp-help-positive-same-as-bell"].verdict == "yes"
    # highest in all four conditions: the paper says exactly three of four
    assert res["exp-help-negative-highest"].verdict == "partly"
    assert res["exp-friend-bell-most-friendly"].verdict == "yes"
    assert res["exp-friend-negative-least"].verdict == "yes"
    # no questionnaire and no sweep: those findings say what is missing
    assert res["exp-quest-bell-highest"].verdict == "n/a"
    assert res["exp-positive-not-as-low-as-simulated"].verdict == "n/a"
    # the rule text states the config's thresholds
    other = Config(stats=type(cfg.stats)(exp_thresholds=(0.02, 0.1)))
    rule = evaluate_experiment_findings(ed, other)[5].rule
    assert "p < 0.1" in rule and "p < 0.05" not in rule


def test_untestable_when_samples_cannot_reach_the_threshold():
    assert min_mannwhitney_p(5, 5) == pytest.approx(2 / 252)
    assert min_mannwhitney_p(4, 4) > 0.01
    cfg = Config()
    rows = _rows({"positive": 0.5, "negative": 1.0, "bell": 1.0},
                 {"positive": 0.2, "negative": 0.6, "bell": 0.2}, n=2)
    res = {f.id: f for f in evaluate_experiment_findings(experiment_analysis(rows, cfg), cfg)}
    untestable = "untestable" if "untestable" in {"untestable", *res} else "n/a"
    assert res["exp-negative-slower-significant"].verdict in (untestable, "n/a")
    assert "too few" in res["exp-negative-slower-significant"].evidence


def test_teleop_style_sbc_log_is_an_experiment_session(tmp_path):
    """sbc's own format with the experiment keys of the teleop contract."""
    meta = {"source": "sbc teleop", "session_kind": "experiment", "participant": "P3",
            "condition": "LH", "trial": 4, "trial_order": 1, "policy": "bell",
            "intent_tau_s": 5.0, "autonomy_offset_m": 0.03, "success_radius": 0.01,
            "device": "scripted", "bolts_in_trial": [2, 0, 5]}
    with SessionLogWriter(tmp_path / "t.mcap", meta) as log:
        for a, bolt in enumerate((2, 0)):
            log.approach_event(a * 10**9, {"approach": a, "event": "start", "bolt": bolt})
            for k in range(6):
                tip = [0.30 + 0.02 * k, 0.0, 0.1]
                log.write_step(a * 10**9 + k * 50_000_000, a, 0.05 * k, tip, [0.4, 0, 0],
                               [0.4, 0, 0], [0.4, 0, 0], 0.5, 0.5, 1.0, bolt, [0.4, 0, 0.1],
                               bolt, [0.4, 0, 0.1])
            log.approach_event(a * 10**9 + 300_000_000, {"approach": a, "event": "end",
                                                          "outcome": "success",
                                                          "duration": 0.25})
    res = compute_metrics([tmp_path], Config())
    df = res.approaches
    assert list(df["condition"]) == ["LH", "LH"] and list(df["trial"]) == [4, 4]
    assert list(df["session_kind"]) == ["experiment"] * 2 and df["success"].all()
    assert res.warnings == []  # plausibility checks pass on a sound teleop log
    ed = experiment_analysis(df, Config())
    assert len(ed.rows) == 2 and ed.trials["trial_order"].tolist() == [1]


@pytest.fixture(scope="module")
def sample_table():
    res = compute_metrics([SAMPLE], Config())
    assert res.skipped == [] and res.warnings == []
    return res


def test_sample_experiment_is_complete_and_labelled(sample_table):
    df = sample_table.approaches
    assert len(df) == 4 * 12 * 3
    assert (df["synthetic"] == "true").all() and (df["session_kind"] == "experiment").all()
    counts = df.groupby(["participant", "condition", "policy"]).size()
    assert len(counts) == 4 * 4 * 3 and set(counts) == {3}
    orders = df.groupby("participant")["trial_order"].nunique()
    assert set(orders) == {12}
    q = pd.read_csv(SAMPLE / "questionnaire.csv")
    assert len(q) == 48 * 8 and set(q["statement"]) == set(range(1, 9))


def test_sample_figures_draw(sample_table):
    cfg = Config()
    ed = experiment_analysis(sample_table.approaches, cfg, [SAMPLE / "questionnaire.csv"])
    assert len(ed.scores) == 48 and ed.trials["positive_score"].notna().all()
    tests = ed.compare.tests
    for fn in (xfigs.fig11_experiment_completion, xfigs.fig12_experiment_helpfulness,
               xfigs.fig13_experiment_friendliness):
        assert len(fn(ed.rows, cfg, ed.conditions, tests).axes) == 4
    fig = xfigs.fig14_questionnaire(ed.scores, cfg, ed.conditions, ed.score_compare.tests)
    assert len(fig.axes) == 8


@pytest.mark.slow
def test_check_gives_the_experiment_findings_on_the_sample(tmp_path):
    r = CliRunner().invoke(main, ["check", str(SAMPLE), "--format", "json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    ids = [f["id"] for f in doc["findings"]]
    assert ids == experiment_finding_ids()  # no sweep in the inputs: no simulation findings
    verdicts = {f["id"]: f["verdict"] for f in doc["findings"]}
    # everything is evaluated on the sample, the comparison with simulations through the
    # simulation at the experiment's levels that sbc check runs itself
    assert [i for i, v in verdicts.items() if v == "n/a"] == []
    versus = {f["id"]: f for f in doc["findings"]}["exp-positive-not-as-low-as-simulated"]
    assert "a simulation sbc check ran at the experiment's levels" in versus["evidence"]
    assert doc["experiment"]["participants"] == ["S01", "S02", "S03", "S04"]
    assert doc["experiment"]["thresholds"] == [0.01, 0.05]
    assert len(EXPERIMENT_FINDINGS) == len(set(ids))


@pytest.fixture(scope="module")
def plan():
    from sbc_cli.teleop.participant import plan_experiment

    return plan_experiment(Config(), 1, 0)


QUIET = {"heading_sd_deg": 0.0, "speed_sd": 0.0, "standstill_rate": 0.0, "conflict_rate": 0.0}
"""A participant without wander or standstills: the SS1-SS2 input at the pace."""


def _human(cfg, seed=0, **model):
    from sbc_cli.teleop.participant import ParticipantModel, SyntheticHuman

    return SyntheticHuman(np.random.default_rng(seed), ParticipantModel(**model), cfg.human.speed,
                  cfg.dt, cfg.model.D)


def test_plans_are_the_protocols_draws_laid_on_the_plane(plan):
    from sbc_cli.sim.calibration import experiment_estimates
    from sbc_cli.teleop.protocol import condition_plans, experiment_conditions, participant_plan

    cfg = Config()
    for cond in experiment_conditions(cfg):
        drawn = condition_plans(cfg, plan.bolts, 0, cond)
        for a, b in zip(drawn, plan.plans[cond.label], strict=True):
            assert (a.bolt, a.wrong_id, a.tau, a.Theta) == (b.bolt, b.wrong_id, b.tau, b.Theta)
            off = b.perceived - b.bolts
            assert np.allclose(off[:, 2], 0) and np.allclose(np.linalg.norm(off, axis=1),
                                                              cond.offset)
            # the drawn direction's azimuth is kept
            d = a.perceived - a.bolts
            assert np.allclose(np.arctan2(off[:, 1], off[:, 0]), np.arctan2(d[:, 1], d[:, 0]))
            assert abs(b.axis_hint[2]) == 1 and np.sign(b.axis_hint[2]) == np.sign(a.axis_hint[2])
    order = [(c["condition"], c["policy"], c["trial"], c["trial_order"])
             for c in participant_plan(cfg, "S01", 0)]
    assert [t[1:] for t in plan.trials] == order
    assert plan.estimates == experiment_estimates(cfg, plan.bolts, plan.start, 0)[0]


def test_synthetic_approaches_end_by_the_engines_rule(plan, monkeypatch):
    """Whatever the engine's outcome rule says ends the synthetic approach, nothing else."""
    from sbc_cli.sim.engine import Engine, Outcome
    from sbc_cli.teleop.participant import ParticipantModel, run_trial

    def ends_at_step_3(self, t, idx, tip, true, d, nid, x):
        end = np.full(len(idx), self.i == 3)
        for r in np.flatnonzero(end):
            self.outcomes[idx[r]] = Outcome("timeout", t, self.i + 1)
        return end

    monkeypatch.setattr(Engine, "_outcomes", ends_at_step_3)
    st = run_trial(Config(), plan, ParticipantModel(), 0, 0)
    assert st.outcomes == ["timeout"] * 3
    assert [last - first for first, last, _, _ in st.record.approaches] == [3, 3, 3]


def test_synthetic_outcome_is_the_engines_for_the_same_inputs(plan):
    """Replaying an approach's human inputs through a bare engine gives the same ending."""
    from sbc_cli.model.policies import resolve_policy
    from sbc_cli.sim.engine import ApproachSpec, Engine, PointKinematics
    from sbc_cli.teleop.participant import run_approach

    cfg = Config().for_experiment()
    p, est = plan.plans["HL"][0], plan.estimates["HL"]
    steps, end = run_approach(cfg, "positive", est, plan.start, p, _human(cfg))
    eng = Engine(cfg, [ApproachSpec(p, resolve_policy("positive"), est, "positive")],
                 PointKinematics(plan.start))
    for rec in steps:
        x = rec.x
        mine = eng.step(human=x, robot_speed=np.linalg.norm(x, axis=1))
        assert np.array_equal(mine.tip, rec.tip) and np.array_equal(mine.m, rec.m)
    assert eng.done and eng.outcomes[0] == end
    # planar: the tip never leaves the bolts' plane
    assert np.allclose([r.tip[0, 2] for r in steps], plan.bolts[0, 2])


def test_experimenters_window_ends_a_stall_at_the_nominal_target_sooner(plan):
    """Stalled at the perceived bolt: stuck after 1 s by the experimenter's rules, 2 s by the
    sweep's (docs/world.md, the outcome rule)."""
    from sbc_cli.teleop.participant import run_approach

    p, est = plan.plans["LH"][0], plan.estimates["LH"]
    ends = {}
    for name, cfg in (("experiment", Config().for_experiment()), ("sweep", Config())):
        _, ends[name] = run_approach(cfg, "positive", est, plan.start, p, _human(cfg, **QUIET))
    exp, sweep = ends["experiment"], ends["sweep"]
    assert exp.outcome == sweep.outcome == "stuck"
    assert exp.to_nominal <= 0.01 and sweep.to_nominal <= 0.01
    assert exp.duration - exp.last_progress_t == pytest.approx(1.0)
    assert sweep.duration - sweep.last_progress_t == pytest.approx(2.0)
    assert exp.last_progress_t == sweep.last_progress_t  # the same stall, ended sooner


def test_sample_trials_use_the_experimenters_rules(plan):
    from sbc_cli.teleop.participant import ParticipantModel, run_trial

    cfg = Config()
    k = next(i for i, t in enumerate(plan.trials) if t[1:3] == ("LH", "positive"))
    st = run_trial(cfg, plan, ParticipantModel(), 0, k)
    assert st.outcomes == [e.outcome for e in st.ends] and "stuck" in st.outcomes
    for e in st.ends:
        assert e.duration < cfg.experiment.time_limit
        if e.outcome == "stuck":
            assert e.duration - e.last_progress_t == pytest.approx(cfg.experiment.stuck_window)


def test_synthetic_trials_are_deterministic(tmp_path, plan):
    from sbc_cli.recordings.bag_writer import rounded, write_trial_bag
    from sbc_cli.teleop.participant import ParticipantModel, run_trial

    def bag(name, seed):
        st = run_trial(Config(), plan, ParticipantModel(), seed, 1)
        return write_trial_bag(tmp_path / name, rounded(st.record)).read_bytes(), st.answers

    a, b, c = bag("a.mcap", 0), bag("b.mcap", 0), bag("c.mcap", 1)
    assert a == b
    assert a[0] != c[0]  # the participant's own streams follow the seed


def test_docs_list_every_experiment_finding():
    text = (ROOT / "docs" / "findings.md").read_text()
    for fid in experiment_finding_ids():
        assert f"| `{fid}` |" in text, fid


def test_simulation_rule_texts_come_from_the_thresholds():
    """The simulation findings' rules state the thresholds they were evaluated with."""
    from sbc_cli.check.simulation import evaluate_findings
    from sbc_cli.config import StatsConfig
    from sbc_cli.stats.compare import compare

    rows = pd.DataFrame({"intent_level": [0, 0], "autonomy_level": [0, 0],
                         "policy": ["bell", "negative"], "success": [True, True],
                         "completion_time": [9.0, 8.0], "helpfulness": [0.2, 0.5],
                         "friendliness": [0.9, 0.8]})
    cfg = Config(stats=StatsConfig(min_success_for_box=0.3))
    res = evaluate_findings(rows, compare(rows, thresholds=(0.004, 0.02)), None, config=cfg)
    rules = {f.id: f.rule for f in res}
    assert "p < 0.02" in rules["time-negative-faster-when-low"]
    assert "p >= 0.02" in rules["help-positive-bell-same-when-low"]
    assert ">= 30 % success" in rules["time-rises-with-uncertainty"]
    assert not any("$" in r or "p < 0.01" in r for r in rules.values())
