"""`sbc evaluate`: the scorecard, its tests against scipy, the CI gate, the page in Chromium."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from scipy.stats import mannwhitneyu

from sbc_cli.cli import main
from sbc_cli.config import Config
from sbc_cli.errors import ConfigError
from sbc_cli.evaluate import evaluate, parse_gate, parse_margins
from sbc_cli.sim.design import Condition

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "examples"
CONDS = [Condition(0, 3), Condition(2, 3)]


@pytest.fixture(autouse=True)
def examples_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES))
    monkeypatch.setenv("PYTHONPATH", str(EXAMPLES) + os.pathsep + os.environ.get("PYTHONPATH",
                                                                                 ""))
    yield
    sys.modules.pop("sigmoid_policy", None)


@pytest.fixture(scope="module")
def gate_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("gate")
    sys.path.insert(0, str(EXAMPLES))
    try:
        bad = evaluate(["sigmoid_policy:robot_always"], out / "bad", sets=12, jobs=1,
                       conditions=CONDS, gate=("success", "friendliness"))
        same = evaluate(["sigmoid_policy:bell_again"], out / "same", sets=12, jobs=1,
                        conditions=CONDS, gate=("success", "completion_time", "friendliness"))
    finally:
        sys.path.remove(str(EXAMPLES))
    return bad, same


def test_gate_fails_a_bad_policy_and_passes_bell_against_itself(gate_runs):
    bad, same = gate_runs
    assert bad.gate_failed
    failing = {g.measure: g for g in bad.scorecard.gate}
    # the robot drives to the offset bolt and stalls there: every condition lost
    assert set(failing["success"].conditions) == {"i0_a3", "i2_a3"}
    assert "worse overall" in failing["success"].text
    assert not same.gate_failed
    for t in same.scorecard.paired:
        assert t.p == 1.0 and t.direction == 0  # identical policy, identical sets
    for h in same.scorecard.headline:
        if h.policy == "sigmoid_policy:bell_again":
            assert all(v == 0 or np.isnan(v) for v in h.delta.values())


@pytest.fixture(scope="module")
def quick_gate(tmp_path_factory):
    """The --quick question with few sets: 6 per condition, where no single condition's
    paired test can reach p < 0.01 after Holm over the two conditions (its smallest p is
    2 Phi(-sqrt(6)) = 0.014, every per-set difference tied)."""
    out = tmp_path_factory.mktemp("quick-gate")
    sys.path.insert(0, str(EXAMPLES))
    margins = {"success": 1.0, "completion_time": 100.0, "friendliness": 2.0}  # switched off
    try:
        runs = {name: evaluate([f"sigmoid_policy:{name}"], out / name, sets=6, jobs=1,
                               conditions=CONDS, gate=("success",), margins=margins)
                for name in ("robot_always", "bell_again")}
    finally:
        sys.path.remove(str(EXAMPLES))
    return runs


def test_the_gate_has_power_where_no_condition_can_be_significant(quick_gate):
    bad, same = quick_gate["robot_always"], quick_gate["bell_again"]
    card = bad.scorecard
    assert not card.conditions_reachable and card.condition_sets_needed == 8  # 0.0047 < .005
    assert all(not t["losses"] for t in card.tallies.values())  # the grid cannot say it
    # the stratified test over the block's conditions can, and fails the gate
    assert bad.gate_failed and [g.measure for g in card.gate] == ["success"]
    assert card.gate[0].blocks == ["all", "LH"] and not card.gate[0].conditions
    t = card.block_test("sigmoid_policy:robot_always", "all", "success")
    assert t is not None and t.reachable and t.worse and t.test.n_pairs == 12
    assert t.test.ci_high < 0 and t.test.min_p < 0.01 / t.family
    assert "not enough sets" in " ".join(card.gate_parts())
    doc = bad.to_json()
    assert doc["significance"]["condition_sets_needed"] == 8
    assert {b["verdict"] for b in doc["block_tests"] if b["block"] in ("LL", "HL", "HH")} \
        == {"no pairs"}
    # the claim whose tests cannot reach significance says so, never yes
    never = [c for c in doc["claims"] if c["claim"] == "never-worse"]
    assert never and {c["shown"] for c in never} == {"not enough sets"}
    # the same policy under another name passes the same gate
    assert not same.gate_failed
    assert all(b.test.p == 1.0 and b.test.mean_difference == 0
               for b in same.scorecard.block_tests if b.test.n_pairs)


def test_stratified_signed_rank_is_the_per_condition_test_summed():
    from scipy.stats import norm, wilcoxon

    from sbc_cli.stats.paired import min_stratified_p, sets_needed, stratified_signed_rank

    rng = np.random.default_rng(3)
    one = rng.normal(0.2, 1.0, 40)
    t = stratified_signed_rank([one])
    assert t.p == pytest.approx(wilcoxon(one, method="approx").pvalue)
    # two strata: W+ and the variances add; zeros drop out; all zero is p = 1
    a, b = rng.normal(0.3, 1, 12), np.r_[rng.normal(0.3, 1, 10), 0.0, 0.0]
    two = stratified_signed_rank([a, b])
    wa = wilcoxon(a, method="approx", correction=False)
    nb = 10
    va, vb = 12 * 13 * 25 / 24, nb * (nb + 1) * (2 * nb + 1) / 24
    from scipy.stats import rankdata

    bz = b[b != 0]
    w = float(rankdata(np.abs(a))[a > 0].sum() + rankdata(np.abs(bz))[bz > 0].sum())
    z = (w - 12 * 13 / 4 - nb * (nb + 1) / 4) / np.sqrt(va + vb)
    assert two.statistic == w and two.p == pytest.approx(2 * norm.sf(abs(z)))
    assert wa.pvalue > 0  # scipy's single-stratum test exists for comparison
    assert stratified_signed_rank([np.zeros(5)]).p == 1.0
    # the smallest p grows with the pairs; the sets a block of 9 needs after Holm over 5
    assert min_stratified_p([8] * 36) < min_stratified_p([8] * 9) < min_stratified_p([8])
    assert sets_needed(1, 0.01 / 36, stratified=False) == 13  # 2 / 2^13 < 0.01 / 36
    assert sets_needed(9, 0.01 / 5, stratified=True) == 2  # z = sqrt(9 n): 2 Phi(-3) > 0.002
    # the normal approximation with every magnitude tied can go below the exact 2 / 2^n
    from sbc_cli.stats.paired import min_attainable_p, wilcoxon_paired

    assert wilcoxon_paired(np.zeros(8), np.ones(8))[1] == pytest.approx(min_attainable_p(8))
    assert min_attainable_p(8) < 2 / 2 ** 8
    tied = stratified_signed_rank([-np.ones(8)] * 9)
    assert tied.p == pytest.approx(min_stratified_p([8] * 9))


def test_paired_and_unpaired_tests_are_scipy_on_the_same_data(gate_runs):
    bad, _ = gate_runs
    table, card = bad.table, bad.scorecard
    policy = "sigmoid_policy:robot_always"
    for t in card.paired:
        if t.measure != "friendliness":
            continue
        i, a = (int(x[1:]) for x in t.condition.split("_"))
        cell = table[(table.intent_level == i) & (table.autonomy_level == a)]
        per = cell.groupby(["set", "policy"])["friendliness"].mean().unstack()
        from scipy.stats import wilcoxon

        from sbc_cli.stats.paired import wilcoxon_method

        d = (per[policy] - per["bell"]).to_numpy()
        ref = wilcoxon(per[policy], per["bell"], method=wilcoxon_method(d))
        assert t.p == pytest.approx(ref.pvalue) and t.n_pairs == 12
    u = card.unpaired[(card.unpaired.measure == "friendliness")]
    for r in u.itertuples():
        cell = table[(table.intent_level == r.intent_level)
                     & (table.autonomy_level == r.autonomy_level)]
        x = cell.loc[cell.policy == policy, "friendliness"]
        y = cell.loc[cell.policy == "bell", "friendliness"]
        assert r.p == pytest.approx(mannwhitneyu(x, y, alternative="two-sided").pvalue)
    from sbc_cli.stats.compare import holm

    assert list(u.p_adjusted) == pytest.approx(list(holm(u.p.to_numpy(float))))


def test_cli_gate_exit_codes(tmp_path):
    args = ["evaluate", "sigmoid_policy:robot_always", "--sets", "3", "--jobs", "1",
            "--out", str(tmp_path / "r"), "--fail-if-worse", "success"]
    # all 36 conditions would be slow here: a hidden subset is not offered by the CLI,
    # so the exit-code contract is checked on usage errors and on the library result
    res = CliRunner().invoke(main, [*args[:-2], "--fail-if-worse", "helpfulness"])
    assert res.exit_code == 2 and "no better direction" in res.output
    res = CliRunner().invoke(main, [*args[:-2], "--fail-if-worse", "speed"])
    assert res.exit_code == 2 and "unknown measure" in res.output
    res = CliRunner().invoke(main, [*args, "--margin", "success=-1"])
    assert res.exit_code == 2
    res = CliRunner().invoke(main, ["evaluate", "nosuchmodule:f", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "cannot import" in res.output


def test_gate_and_margin_parsing():
    assert parse_gate("success,time") == ("success", "completion_time")
    assert parse_gate(None) == ()
    with pytest.raises(ConfigError):
        parse_gate("helpfulness")
    m = parse_margins("success=0.1,time=1")
    assert m["success"] == 0.1 and m["completion_time"] == 1.0 and m["friendliness"] == 0.05
    for bad in ("success", "nope=1", "success=x", "success=inf"):
        with pytest.raises(ConfigError):
            parse_margins(bad)


def _chromium() -> str | None:
    found = shutil.which("chromium")
    return found or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)


@pytest.mark.slow
@pytest.mark.browser
def test_quick_evaluate_writes_the_scorecard_and_it_opens_in_chromium(tmp_path):
    out = tmp_path / "eval"
    res = CliRunner().invoke(main, ["evaluate", "sigmoid_policy:sigmoid", "--quick",
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "scorecard.json").read_text())
    assert doc["policies"] == ["sigmoid_policy:sigmoid"] and doc["reference"] == "bell"
    assert doc["sets"] == 8 and len(doc["conditions"]) == 36
    assert {b["name"] for b in doc["blocks"]} == {"all", "LL", "LH", "HL", "HH"}
    assert {c["claim"] for c in doc["claims"]} >= {"most-successful-every-condition",
                                                    "never-worse"}
    own = [c for c in doc["claims"] if c["claim"] == "less-helpful-more-friendly"
           and c["policy"] == "negative"]
    assert own and own[0]["verdict"] == "n/a" and "not with itself" in own[0]["evidence"]
    html = (out / "scorecard.html").read_text()
    # captions name the policies of the run
    assert "sigmoid_policy:sigmoid (orange)" in html and "bell-shaped (red)" in html
    table = pd.read_csv(out / "metrics.csv")
    assert set(table.policy) == {"positive", "negative", "bell", "sigmoid_policy:sigmoid"}
    browser = _chromium()
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is missing in CI (.ci/install installs it)")
        pytest.skip("chromium is not installed (outside CI)")
    flags = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([*flags, "--virtual-time-budget=10000", "--dump-dom",
                          (out / "scorecard.html").resolve().as_uri()],
                         capture_output=True, text=True, timeout=90)
    assert dom.returncode == 0, dom.stderr[-2000:]
    body = re.search(r"<body[^>]*>", dom.stdout)
    assert body is not None and 'data-images-ok="true"' in body.group(0)
    assert f'data-images="{len(re.findall(r"<img", html))}"' in body.group(0)


def test_config_levels_drive_the_blocks():
    from sbc_cli.evaluate.scorecard import blocks

    b = blocks(Config())
    assert [x.name for x in b] == ["all", "LL", "LH", "HL", "HH"]
    assert b[1].intent == (0, 1, 2) and b[4].autonomy == (3, 4, 5)


def test_existing_run_needs_force_or_resume_and_resume_rescores_the_same(gate_runs, tmp_path):
    bad, _ = gate_runs
    out = bad.out
    with pytest.raises(Exception) as err:
        evaluate(["sigmoid_policy:robot_always"], out, sets=12, jobs=1, conditions=CONDS)
    assert "--force" in str(err.value)
    again = evaluate(["sigmoid_policy:robot_always"], out, sets=12, jobs=1, conditions=CONDS,
                     gate=("success", "friendliness"), resume=True)
    assert again.to_json()["headline"] == bad.to_json()["headline"]
    assert [t.p for t in again.scorecard.paired] == [t.p for t in bad.scorecard.paired]
    assert again.gate_failed
