"""`sbc check`, `sbc reproduce` and `sbc sensitivity` on tables and runs built in tmp_path.

The findings are evaluated on constructed per-approach tables whose verdict
is known both ways: a "paper world" built to satisfy every simulation
finding, and an "anti world" built to violate them; plus n/a on missing
conditions and constructed illustrations. The CLI is driven through
CliRunner for the formats, the exit codes and the JSON keys documented in
docs/findings.md; `reproduce` runs end to end on a tiny configuration.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from sbc_cli.check import FINDINGS, VERDICTS, CheckResult, check, evaluate_findings
from sbc_cli.check.rules import FindingResult, verdict_all, verdict_most
from sbc_cli.check.run import JSON_SCHEMA, CheckError
from sbc_cli.cli import main
from sbc_cli.config import Config
from sbc_cli.model.policies import Estimates
from sbc_cli.sim.illustration import Illustration, IllustrationRun
from sbc_cli.stats.compare import compare

ROOT = Path(__file__).resolve().parents[1]
POLICIES = ("positive", "negative", "bell")
Spec = Callable[[int, int, str], dict[str, float]]


def make_table(spec: Spec, intents: range | tuple[int, ...] = range(6),
               autonomies: range | tuple[int, ...] = range(6), n: int = 20) -> pd.DataFrame:
    """n approaches per (condition, policy) with the spec's rate and medians.

    Values spread deterministically around the medians (the same pattern for
    every policy), so a shift larger than the spread is significant and equal
    specs give identical samples (Mann-Whitney p = 1).
    """
    rows: list[dict[str, Any]] = []
    for i in intents:
        for a in autonomies:
            for p in POLICIES:
                s = {"rate": 1.0, "time": 12.0, "help": 0.3, "friend": 0.9, "hs": 1.0}
                s.update(spec(i, a, p))
                k = round(s["rate"] * n)
                for j in range(n):
                    ok = j < k
                    jit = (j - (n - 1) / 2) / (n - 1)  # -0.5 .. 0.5
                    rows.append({
                        "source": f"i{i}_a{a}/set{j}_{p}.mcap", "policy": p, "intent_level": i,
                        "autonomy_level": a, "set": j, "seed": 0, "approach": 0,
                        "success": ok,
                        "completion_time": s["time"] + 0.2 * jit if ok else math.nan,
                        "helpfulness": s["help"] + 0.01 * s["hs"] * jit,
                        "friendliness": s["friend"] + 0.002 * jit,
                        "sim_outcome": "success" if ok else "stuck",
                    })
    return pd.DataFrame(rows)


_STEP = [0.0, 0.1, 0.2, 0.3, 1.0, 2.0]       # completion time per intent level: big L3->L5
_FDECL = [0.0, 0.005, 0.01, 0.015, 0.04, 0.08]  # friendliness decline per intent level


def paper_world(i: int, a: int, p: str) -> dict[str, float]:
    """Every simulation finding of the paper holds (by construction)."""
    if i < 5:
        rate = 1.0 if (a == 0 or p != "positive") else 0.1
    else:
        rate = {"positive": 0.6 if a == 0 else 0.05, "negative": 0.7 + 0.04 * a,
                "bell": 0.8 + 0.03 * a}[p]
    t_bell = 10.0 + 0.3 * a + _STEP[i]
    gap = 1.1 - 0.25 * (i + a)  # bell minus negative: negative faster when both are low
    time = {"bell": t_bell, "positive": t_bell, "negative": t_bell - gap}[p]
    h_bell = 0.3 - 0.04 * a
    low = i <= 1 and a <= 1
    help_ = {"negative": 0.6 - 0.08 * a, "bell": h_bell,
             "positive": h_bell if (a == 0 or low) else h_bell + 0.02}[p]
    f_bell = 0.95 - _FDECL[i]
    friend = {"bell": f_bell, "negative": f_bell - 0.02 - 0.01 * i,
              "positive": f_bell if a == 0 else f_bell - 0.3 - 0.02 * (a - 1)}[p]
    return {"rate": rate, "time": time, "help": help_, "friend": friend,
            "hs": 1.0 if a == 0 else 3.0}


def anti_world(i: int, a: int, p: str) -> dict[str, float]:
    """Every simulation finding is violated where a table can violate it."""
    rate = {"positive": 1.0, "negative": 0.5, "bell": 0.4}[p] if a or i == 5 else 0.5
    if i == 5:
        rate = {"positive": 1.0, "negative": 0.9 - 0.1 * a, "bell": 0.9 - 0.1 * a}[p]
    t = 20.0 - 0.5 * a - 0.5 * i - {4: 1.0, 5: 2.0}.get(i, 0.0)
    low = i <= 1 and a <= 1
    time = {"bell": t, "positive": t - 1.0, "negative": t + 1.0 if low else t - 1.0}[p]
    help_ = {"bell": 0.6 + 0.05 * a, "negative": 0.1 + 0.1 * a, "positive": 0.2}[p]
    friend = {"bell": 0.5 - 0.03 * a, "negative": 0.8 - 0.05 * a + 0.01 * i,
              "positive": 0.95}[p]
    return {"rate": rate, "time": time, "help": help_, "friend": friend,
            "hs": 1.0 if a else 3.0}


SWEEP_IDS = [f.id for f in FINDINGS if f.needs == "sweep"]
ILLUS_IDS = [f.id for f in FINDINGS if f.needs == "illustration"]


def results(table: pd.DataFrame, illus: Illustration | None = None) -> dict[str, FindingResult]:
    return {r.id: r for r in evaluate_findings(table, compare(table), illus)}


# ---- verdict rules ----------------------------------------------------------------------

def test_verdict_rules():
    assert verdict_all([]) == "n/a"
    assert verdict_all([True, True]) == "yes"
    assert verdict_all([True, False]) == "partly"
    assert verdict_all([True, False, False]) == "no"
    assert verdict_most(0, 0) == "n/a"
    assert verdict_most(19, 36) == "yes"
    assert verdict_most(18, 36) == "partly"
    assert verdict_most(9, 36) == "partly"
    assert verdict_most(8, 36) == "no"


def test_findings_are_data():
    ids = [f.id for f in FINDINGS]
    assert len(ids) == len(set(ids)) >= 18
    for f in FINDINGS:
        assert re.fullmatch(r"[a-z0-9-]+", f.id)
        assert f.section.startswith(("Results of the Simulations/", "Discussion/"))
        assert f.statement and f.rule and f.needs in ("sweep", "illustration")


# ---- the findings both ways -------------------------------------------------------------

def test_paper_world_reproduces_every_simulation_finding():
    res = results(make_table(paper_world))
    wrong = {k: (r.verdict, r.evidence) for k, r in res.items()
             if k in SWEEP_IDS and r.verdict != "yes"}
    assert not wrong
    assert all(res[k].verdict == "n/a" for k in ILLUS_IDS)
    assert all(res[k].explanation == "" for k in SWEEP_IDS)


ANTI_NO = [
    "success-100-no-autonomy", "success-100-negative-bell-with-autonomy",
    "success-positive-under-20", "success-intent-l5-lowers", "success-bell-best",
    "success-l5-bell-more-successful", "success-l5-rises-with-autonomy",
    "time-rises-with-uncertainty", "time-negative-faster-when-low", "time-bell-faster-22-of-36",
    "time-bell-efficient-overall", "time-negative-advantage-shrinks",
    "time-larger-steps-at-high-intent", "help-negative-highest", "help-autonomy-lowers",
    "help-negative-bell-gap-shrinks", "friend-larger-declines-at-high-intent",
    "help-bell-lowest-in-most", "help-positive-equals-bell-no-autonomy",
    "help-positive-bell-same-when-low", "help-bell-below-positive-at-higher",
    "help-autonomy-widens-spread", "friend-bell-highest-significant",
    "friend-positive-equals-bell-no-autonomy", "friend-autonomy-drops-positive",
    "friend-negative-bell-flat-with-autonomy",
    "friend-positive-least-friendly", "friend-bell-advantage-grows-with-intent",
]


def test_anti_world_violates_them():
    res = results(make_table(anti_world))
    wrong = {k: (res[k].verdict, res[k].evidence) for k in ANTI_NO if res[k].verdict != "no"}
    assert not wrong
    for k in ANTI_NO:
        assert re.search(r"\d", res[k].evidence), k  # a "no" gives the numbers


def _with_wrong_bolt(table: pd.DataFrame, reached: float, closest: float) -> pd.DataFrame:
    """The table with the wrong-target columns metrics computes: tau 10 s at L5."""
    t = table.copy()
    tau = t["intent_level"].map({0: 0.0, 1: 2.0, 2: 4.0, 3: 6.0, 4: 8.0, 5: 10.0})
    t["intent_tau_s"] = tau
    t["wrong_closest_m"] = np.where(tau > 0, closest, math.nan)
    t["wrong_reached_s"] = np.where(tau > 0, reached, math.nan)
    return t


L5_FAILURE_IDS = ("success-intent-l5-lowers", "success-l5-rises-with-autonomy")
"""The findings whose cases need intent-L5 failures (success-l5-bell-more-successful compares
with them, but a policy that could not fail is at 100 %: a tie by construction or evidence)."""


def all_succeed(i: int, a: int, p: str) -> dict[str, float]:
    return {**paper_world(i, a, p), "rate": 1.0}


def test_untestable_when_no_l5_approach_could_be_held_at_the_wrong_bolt():
    # nobody fails, and the tip gets only to 40 mm of the wrong bolt: nothing could stall
    # there before re-inference at tau = 10 s
    table = _with_wrong_bolt(make_table(all_succeed), reached=math.nan, closest=0.04)
    res = results(table)
    for k in L5_FAILURE_IDS:
        r = res[k]
        assert r.verdict == "untestable", (k, r.verdict, r.evidence)
        assert "40.0 mm" in r.explanation and "never arrived" in r.explanation
        assert "within the wrong-target period" in r.explanation
        assert r.reproduced is False
    # the L5 rates at autonomy L0 are then held at 100 % by the run's preconditions, and
    # those of the negative and bell-shaped policies with an offset by the world: those
    # comparisons are ties the rule allows (certain); the positive policy could fail with
    # an offset, so its 100 % here is evidence against "bell more successful"
    tie = res["success-l5-bell-more-successful"]
    assert tie.verdict == "no" and (tie.cases.evidence, tie.cases.certain) == (5, 7)
    assert any("the run's preconditions" not in part and "both fixed at 1" in part
               for part in tie.construction)
    cr = CheckResult(list(res.values()))
    assert {f.id for f in cr.not_reproduced} >= set(L5_FAILURE_IDS)
    assert cr.exit_code(strict=True) == 1
    assert cr.counts["untestable"] == 2


def test_testable_when_the_wrong_bolt_was_reached_early_enough():
    # arriving at 7.5 s or 8.5 s, inside the wrong-target period (the steps before 10 s): a
    # stall there could end the approach before re-inference, so "all succeed" is a plain
    # "no" for the L5 findings (a stall ends W steps after its anchor, and the anchor may
    # be up to the 2 mm stall ball farther than the arrival: arrival by tau - W is no
    # precondition)
    for reached in (7.5, 8.5):
        t = _with_wrong_bolt(make_table(all_succeed), reached=reached, closest=0.0001)
        assert results(t)["success-intent-l5-lowers"].verdict == "no", reached
    # arriving after re-inference: untestable
    late = _with_wrong_bolt(make_table(all_succeed), reached=10.5, closest=0.0001)
    assert results(late)["success-intent-l5-lowers"].verdict == "untestable"
    # with a 5 s window (100 steps) no stall's anchor can be within reach of a wrong bolt
    # by step 200 - 1 - 100 = 99 (the earliest is step 135): untestable by the world,
    # whatever the arrival (the run's config decides)
    early = _with_wrong_bolt(make_table(all_succeed), reached=7.5, closest=0.0001)
    cfg = Config(trial=dataclasses.replace(Config().trial, stuck_window=5.0))
    got = {r.id: r for r in evaluate_findings(early, compare(early), None, config=cfg)}
    assert got["success-intent-l5-lowers"].verdict == "untestable"
    assert "= 135 (6.75 s" in got["success-intent-l5-lowers"].explanation


def test_failures_make_the_l5_findings_testable():
    table = _with_wrong_bolt(make_table(paper_world), reached=math.nan, closest=0.05)
    res = results(table)
    assert res["success-intent-l5-lowers"].verdict == "yes"


def test_partly_when_half_the_cases_hold():
    def spec(i: int, a: int, p: str) -> dict[str, float]:
        s = paper_world(i, a, p)
        if p == "positive" and i < 5 and a >= 1 and a <= 3:  # 15 of 25 cells fail
            s["rate"] = 0.5
        return s

    r = results(make_table(spec))["success-positive-under-20"]
    assert r.verdict == "no"  # 10/25 hold: fewer than half

    def spec2(i: int, a: int, p: str) -> dict[str, float]:
        s = paper_world(i, a, p)
        if p == "positive" and i < 5 and a == 1:  # 5 of 25 fail
            s["rate"] = 0.5
        return s

    r2 = results(make_table(spec2))["success-positive-under-20"]
    assert r2.verdict == "partly" and "20/25" in r2.evidence and r2.explanation


def test_count_finding_uses_the_stated_tolerance():
    def spec(bell_faster: int) -> Spec:
        conds = [(i, a) for i in range(6) for a in range(6)]
        faster = set(conds[-bell_faster:]) if bell_faster else set()

        def f(i: int, a: int, p: str) -> dict[str, float]:
            t = 12.0
            if p == "negative":
                t += 0.5 if (i, a) in faster else -0.5
            return {"time": t}
        return f

    assert results(make_table(spec(25)))["time-bell-faster-22-of-36"].verdict == "yes"
    assert results(make_table(spec(19)))["time-bell-faster-22-of-36"].verdict == "yes"
    r = results(make_table(spec(30)))["time-bell-faster-22-of-36"]
    assert r.verdict == "partly" and "30 of 36" in r.evidence
    assert results(make_table(spec(18)))["time-bell-faster-22-of-36"].verdict == "no"


def test_missing_conditions_give_na():
    res = results(make_table(paper_world, intents=(0,), autonomies=(0,)))
    for k in ("success-intent-l5-lowers", "success-l5-rises-with-autonomy",
              "success-positive-under-20", "time-larger-steps-at-high-intent",
              "help-autonomy-lowers"):
        assert res[k].verdict == "n/a", (k, res[k].evidence)
        assert res[k].explanation
    assert res["success-100-no-autonomy"].verdict == "yes"


def test_no_reference_policy_gives_na_not_no():
    t = make_table(paper_world)
    res = results(t[t["policy"] != "bell"].reset_index(drop=True))
    assert {res[k].verdict for k in SWEEP_IDS} <= {"n/a", "yes"}


DT = Config().dt


def _run(policy: str, outcome: str, tips: np.ndarray, target: np.ndarray,
         profile: dict[str, tuple[float, float, float]], stall: int = 0) -> IllustrationRun:
    """A run whose alpha, H and F follow `profile`: (value at 50 mm, at 110 mm, at the start
    200 mm) from the target, linear in between; `stall` steps at the end stand still with
    F = -1 (a stall window)."""
    tips = np.vstack([tips, np.repeat(tips[-1:], stall, axis=0)])
    b = np.linalg.norm(tips - target, axis=1)
    at = [0.05, 0.11, 0.2]
    series = {k: np.interp(b, at, v) for k, v in profile.items()}
    if stall:
        series["F"][-stall:] = -1.0
    n = len(tips)
    return IllustrationRun(policy=policy, outcome=outcome, duration=(n - 1) * DT,
                           steps={"tip": tips, "alpha": series["alpha"],
                                  "t": np.arange(n) * DT},
                           H=series["H"], F=series["F"], target=target)


def make_illustration(paper: bool) -> Illustration:
    """The paper's Fig. 15 in numbers (or every statement turned around)."""
    target, nominal = np.array([0.0, 0.2, 0.0]), np.array([0.04, 0.2, 0.0])
    n_neg, n_bell = round(8.1 / DT) + 1, round(8.8 / DT) + 1
    if paper:
        prof = {"positive": {"alpha": (0.9, 0.6, 0.0), "H": (0.5, 0.6, 0.0),
                             "F": (0.5, 0.7, 1.0)},
                "negative": {"alpha": (0.2, 0.6, 0.997), "H": (0.2, 0.5, 0.97),
                             "F": (0.85, 0.7, 0.5)},
                "bell": {"alpha": (0.3, 0.5, 0.0), "H": (0.2, 0.4, 0.0),
                         "F": (0.9, 0.8, 0.95)}}
        outcomes = {"positive": "stuck", "negative": "success", "bell": "success"}
    else:
        prof = {"positive": {"alpha": (0.2, 0.3, 0.3), "H": (0.1, 0.2, 0.3),
                             "F": (1.0, 0.9, 0.8)},
                "negative": {"alpha": (0.8, 0.5, 0.0), "H": (0.9, 0.5, 0.0),
                             "F": (0.4, 0.6, 1.0)},
                "bell": {"alpha": (0.8, 0.2, 0.3), "H": (0.3, 0.1, 0.2),
                         "F": (0.6, 0.9, 0.8)}}
        outcomes = {"positive": "success", "negative": "stuck", "bell": "success"}
        n_neg = round(9.5 / DT) + 1
    stuck_end = nominal if paper else target
    runs = {
        "positive": _run("positive", outcomes["positive"],
                         np.linspace([0.0, 0.0, 0.0], stuck_end, 150), target,
                         prof["positive"], stall=round(2.0 / DT) + 1 if paper else 0),
        "negative": _run("negative", outcomes["negative"],
                         np.linspace([0.0, 0.0, 0.0], target, n_neg), target, prof["negative"]),
        "bell": _run("bell", outcomes["bell"], np.linspace([0.0, 0.0, 0.0], target, n_bell),
                     target, prof["bell"]),
    }
    # the paper's 0.1 gap of the mean friendliness (a shift keeps every trend)
    gap = float(np.mean(runs["bell"].F) - np.mean(runs["negative"].F))
    runs["bell"].F = runs["bell"].F + ((0.1 if paper else 0.3) - gap)
    return Illustration(target=target, nominal=nominal, offset=0.04, Theta_deg=20.0,
                        estimates=Estimates(sigma_n=0.0, sigma_a=0.04), runs=runs)


def test_illustration_findings_both_ways():
    t = make_table(paper_world, intents=(0,), autonomies=(0,))
    good = results(t, make_illustration(True))
    assert {k: good[k].verdict for k in ILLUS_IDS} == {k: "yes" for k in ILLUS_IDS}
    bad = results(t, make_illustration(False))
    assert {k: bad[k].verdict for k in ILLUS_IDS} == {k: "no" for k in ILLUS_IDS}
    assert "9.50 s" in bad["illus-negative-faster-than-bell"].evidence
    # alpha = 0 at the start (the edge of shared control) and > 0 at 110 mm: the two alpha
    # trends are certain for the paper's illustration, evidence for the turned-around one
    assert "6/6 trends of evidence as the paper says (2 more certain" in \
        good["illus-110mm-trends"].evidence
    assert "0/8 trends of evidence" in bad["illus-110mm-trends"].evidence
    # the engine's window: the W = 40 steps after the stall's anchor
    assert "40/40 steps" in good["illus-stuck-trail-minus-one"].evidence


# ---- check(), its JSON and the CLI --------------------------------------------------------

def _csv(tmp_path: Path, spec: Spec = paper_world, name: str = "metrics.csv") -> Path:
    path = tmp_path / name
    make_table(spec).to_csv(path, index=False)
    return path


def test_check_library_json_schema(tmp_path: Path):
    res = check([_csv(tmp_path)])
    assert isinstance(res, CheckResult)
    doc = res.to_json()
    assert doc["schema"] == JSON_SCHEMA
    json.dumps(doc, allow_nan=False)
    verdicts = ["yes_with_evidence", "yes_by_construction", *VERDICTS[1:]]
    assert set(doc["counts"]) == {*verdicts, "yes", "fragile"}
    assert sum(doc["counts"][v] for v in verdicts) == len(FINDINGS) == len(doc["findings"])
    # the yes by construction are counted apart from the yes with evidence
    built = [f for f in doc["findings"] if f["by_construction"]]
    assert doc["counts"]["yes_by_construction"] == len(built) >= 2
    assert doc["counts"]["yes"] == doc["counts"]["yes_with_evidence"] + len(built)
    assert doc["data"]["approaches"] == 36 * 3 * 20
    for item in doc["findings"]:
        assert set(item) == {"id", "section", "statement", "rule", "verdict", "evidence",
                             "explanation", "details", "by_construction",
                             "by_construction_parts", "cases", "cases_text", "stability"}
        assert item["verdict"] in VERDICTS
        assert item["by_construction"] is False or item["by_construction_parts"]
    # every key of the JSON is documented in docs/findings.md
    text = (ROOT / "docs" / "findings.md").read_text()
    for key in [*doc, *doc["findings"][0], *doc["data"], *doc["significance"],
                *doc["counts"], *doc["findings"][0]["cases"]]:
        assert f"`{key}`" in text, key


def test_check_exit_codes_on_results():
    ok = FindingResult("a", "s", "sec", "r", "yes", "1")
    bad = FindingResult("b", "s", "sec", "r", "partly", "1", "why")
    na = FindingResult("c", "s", "sec", "r", "n/a", "-", "missing")
    assert CheckResult([ok, na]).exit_code(strict=True) == 0
    assert CheckResult([ok, bad]).exit_code(strict=False) == 0
    assert CheckResult([ok, bad]).exit_code(strict=True) == 1
    assert CheckResult([ok], skipped=[(Path("x"), "gone")]).exit_code() == 3
    assert CheckResult([bad], skipped=[(Path("x"), "gone")]).exit_code(strict=True) == 1


def test_check_raises_without_simulated_rows(tmp_path: Path):
    path = tmp_path / "exp.csv"
    pd.DataFrame({"policy": ["bell"], "success": [True], "participant": ["p1"]}).to_csv(path)
    with pytest.raises(CheckError):
        check([path])


def test_cli_text_json_strict_and_exit_codes(tmp_path: Path):
    runner = CliRunner()
    table = _csv(tmp_path)
    text = runner.invoke(main, ["check", str(table)])
    assert text.exit_code == 0, text.output
    assert text.stdout.startswith("sbc check: ")
    assert "success-100-no-autonomy" in text.output
    js = runner.invoke(main, ["check", str(table), "--format", "json"])
    assert js.exit_code == 0, js.output
    doc = json.loads(js.stdout)
    assert doc["findings"][0]["id"] == FINDINGS[0].id
    # the real illustration does not reproduce every statement: --strict fails
    strict = runner.invoke(main, ["check", str(table), "--strict"])
    assert strict.exit_code == 1, strict.output
    assert "not reproduced" in strict.output
    anti = _csv(tmp_path, anti_world, "anti.csv")
    assert runner.invoke(main, ["check", str(anti)]).exit_code == 0
    assert runner.invoke(main, ["check", str(anti), "--strict"]).exit_code == 1
    # a skipped input: exit 3
    skipped = runner.invoke(main, ["check", str(table), str(tmp_path / "missing.csv")])
    assert skipped.exit_code == 3, skipped.output
    # --out, and no overwrite without --force (usage error)
    out = tmp_path / "findings.json"
    assert runner.invoke(main, ["check", str(table), "--format", "json", "--out",
                                str(out)]).exit_code == 0
    assert json.loads(out.read_text())["schema"] == JSON_SCHEMA
    again = runner.invoke(main, ["check", str(table), "--out", str(out)])
    assert again.exit_code == 2 and "--force" in again.output
    assert runner.invoke(main, ["check", str(table), "--out", str(out),
                                "--force"]).exit_code == 0
    assert runner.invoke(main, ["check", str(table), "--format", "xml"]).exit_code == 2
    nothing = tmp_path / "exp.csv"
    pd.DataFrame({"policy": ["bell"], "participant": ["p1"]}).to_csv(nothing)
    assert runner.invoke(main, ["check", str(nothing)]).exit_code == 1


# ---- reproduce and sensitivity end to end ------------------------------------------------

@pytest.fixture()
def tiny_config(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text("[estimate]\ncalibration_sets = 2\n")
    return path


@pytest.mark.slow
def test_reproduce_end_to_end(tmp_path: Path, tiny_config: Path):
    runner = CliRunner()
    out = tmp_path / "run"
    args = ["reproduce", "--out", str(out), "--sets", "1", "--jobs", "1", "--config",
            str(tiny_config), "--intent-levels", "0", "--autonomy-levels", "0,1",
            "--resamples", "5"]
    res = runner.invoke(main, args)
    assert res.exit_code == 0, res.output
    for name in ("manifest.json", "metrics.csv", "compare.json", "compare.csv",
                 "findings.json", "findings.txt", "report.html", "reproduce.json"):
        assert (out / name).is_file(), name
    assert len(pd.read_csv(out / "metrics.csv")) == 2 * 3 * 6
    findings = json.loads((out / "findings.json").read_text())
    assert findings["schema"] == JSON_SCHEMA and len(findings["findings"]) == len(FINDINGS)
    html = (out / "report.html").read_text()
    assert 'id="findings"' in html and "success-100-no-autonomy" in html
    summary = json.loads((out / "reproduce.json").read_text())
    assert set(summary["timings_s"]) == {"simulate", "metrics", "compare", "check", "resample",
                                         "report"}
    assert "findings:" in res.output
    # one set per condition: every resample is the run itself, every share 100 %
    assert summary["resampling"]["resamples"] == 5 and "0 fragile" in res.output
    assert {v for k, v in summary["stability"].items() if not k.startswith("illus")} <= {1.0,
                                                                                        None}
    # the run folder is refused without --force
    again = runner.invoke(main, args)
    assert again.exit_code == 2 and "--force" in again.output
    # the metrics split over processes give exactly the serial table
    from sbc_cli.config import load_config
    from sbc_cli.metrics.compute import compute_metrics
    from sbc_cli.pipelines.reproduce import parallel_metrics

    cfg = load_config(tiny_config)
    split, skipped = parallel_metrics(out / "logs", cfg, jobs=2)
    assert not skipped
    pd.testing.assert_frame_equal(split, compute_metrics([out / "logs"], cfg).approaches)
    # sbc check reads the run folder back to the same verdicts
    back = check([out])
    assert {f.id: f.verdict for f in back.findings} == summary["verdicts"]
    assert not back.skipped


def test_reproduce_options_are_checked(tmp_path: Path):
    res = CliRunner().invoke(main, ["reproduce", "--out", str(tmp_path / "x"), "--quick",
                                    "--sets", "7"])
    assert res.exit_code == 2 and "--quick" in res.output


@pytest.mark.slow
def test_sensitivity_small_study(tmp_path: Path):
    from sbc_cli.pipelines.sensitivity import Variant, default_variants, sensitivity

    config = Config()
    names = [v.name for v in default_variants(config)]
    assert "reading-per-axis" in names and len(names) == 30
    # the stuck window over 1-10 s (docs/world.md), the baseline's 2 s not repeated
    assert [n for n in names if n.startswith("stuck_window")] == [
        "stuck_window=1s", "stuck_window=3s", "stuck_window=5s", "stuck_window=7s",
        "stuck_window=10s"]
    for v in default_variants(config):
        v.apply(config)  # every default variant is a valid config
    tiny = Config().to_dict()
    tiny["estimate"]["calibration_sets"] = 2
    from sbc_cli.config import config_from_dict

    study = sensitivity(tmp_path / "sens", config_from_dict(tiny), sets=1, jobs=1,
                        intent_levels=(0,), autonomy_levels=(0,),
                        variants=[Variant("gamma-low", "Gamma", "Gamma = 0.3",
                                          {"model": {"gamma": 0.3}})])
    table = study.table()
    assert list(table.columns) == ["finding", "baseline", "gamma-low", "survives"]
    assert len(table) == len(FINDINGS)
    assert set(table["baseline"]) <= set(VERDICTS)
    assert (tmp_path / "sens" / "sensitivity.md").read_text().startswith("| finding |")
    data = json.loads((tmp_path / "sens" / "sensitivity.json").read_text())
    assert data["variants"][0]["name"] == "gamma-low" and not data["variants"][0]["error"]


def test_docs_list_every_finding_and_parameter():
    findings_doc = (ROOT / "docs" / "findings.md").read_text()
    for f in FINDINGS:
        assert f"| `{f.id}` |" in findings_doc, f.id
    calibration = (ROOT / "docs" / "calibration.md").read_text()
    for key in ("model.D", "model.E", "model.gamma", "human.speed", "human.mu_theta_deg",
                "human.sigma_theta_deg", "trial.success_radius", "trial.stuck_window",
                "trial.stuck_progress", "trial.time_limit", "trial.rate_hz",
                "estimate.reading", "scene.home_q", "scene.tool_length", "scene.bolt_center"):
        assert f"`{key}`" in calibration, key
    from sbc_cli.pipelines.sensitivity import default_variants

    for v in default_variants(Config()):
        assert f"| {v.name} " in calibration or f" {v.name} |" in calibration, v.name


# ---- how sure each verdict is ------------------------------------------------------------

def _noisy(i: int, a: int, p: str) -> dict[str, float]:
    """The paper's world with a friendliness gap near the 0.05 threshold: resamples of the
    sets can flip friend-negative-bell-flat-with-autonomy."""
    s = paper_world(i, a, p)
    if p == "negative" and a == 3 and i == 0:
        s["friend"] -= 0.05
    return s


def test_resampling_the_sets_is_deterministic_on_any_number_of_workers():
    table = make_table(_noisy, intents=(0, 1, 4, 5), autonomies=(0, 3))
    table["friendliness"] += np.random.default_rng(0).normal(0, 0.02, len(table))
    one = check(table=table, run_illus=False, resamples=6, jobs=1)
    two = check(table=table, run_illus=False, resamples=6, jobs=2)
    shares = {f.id: (f.stability.same, f.stability.resamples) for f in one.findings
              if f.stability is not None and f.stability.resamples}
    assert shares and shares == {f.id: (f.stability.same, f.stability.resamples)
                                 for f in two.findings
                                 if f.stability is not None and f.stability.resamples}
    assert one.resampling["resamples"] == 6 and one.resampling["threshold"] == 0.9
    doc = one.to_json()
    assert doc["counts"]["fragile"] == len(one.fragile)
    fragile = {f.id for f in one.fragile}
    assert fragile == {fid for fid, (same, n) in shares.items() if same / n < 0.9}
    # not resampled: said so, with the reason
    plain = check(table=table, run_illus=False)
    assert "not resampled (opt-in: --resamples N)" in plain.to_text().splitlines()[0]


def test_cli_check_resamples(tmp_path: Path):
    path = _csv(tmp_path)
    res = CliRunner().invoke(main, ["check", str(path), "--format", "json", "--resamples", "2",
                                    "--jobs", "1"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output[res.output.index("{"):])
    assert doc["resampling"]["resamples"] == 2
    sweep = [f for f in doc["findings"] if not f["id"].startswith("illus")]
    assert all(f["stability"]["resamples"] == 2 for f in sweep)
