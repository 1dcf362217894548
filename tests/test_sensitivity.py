"""`sbc sensitivity`: the variants' configs, the grid, the outputs, Ctrl-C, determinism.

No test here asserts that any finding survives or changes: the verdicts are
the study's result, not a property of the code.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from sbc_cli.check.simulation import FINDINGS, VERDICTS
from sbc_cli.cli import main
from sbc_cli.config import Config, config_from_dict
from sbc_cli.pipelines.sensitivity import (
    ANYWHERE_RADIUS,
    DEFAULT_AUTONOMY_LEVELS,
    DEFAULT_INTENT_LEVELS,
    NOMINAL_RADII,
    STUCK_WINDOWS,
    Variant,
    default_variants,
    outcome_rule,
    sensitivity,
    success_rows,
)

ROOT = Path(__file__).resolve().parents[1]


def _by_name(config: Config) -> dict[str, Variant]:
    variants = default_variants(config)
    names = [v.name for v in variants]
    assert len(names) == len(set(names)), "a variant name twice"
    return {v.name: v for v in variants}


def _changed(config: Config, variant: Variant) -> dict[str, dict[str, object]]:
    """The config keys the variant changes: {section: {key: new value}}."""
    before, after = config.to_dict(), variant.apply(config).to_dict()
    out: dict[str, dict[str, object]] = {}
    for section, kv in after.items():
        diff = {k: v for k, v in kv.items() if before[section][k] != v}
        if diff:
            out[section] = diff
    return out


def _progress_config() -> Config:
    data = Config().to_dict()
    data["trial"]["stuck_rule"] = "progress"
    return config_from_dict(data)


def test_rule_variants_set_exactly_their_keys():
    config = Config()
    v = _by_name(config)
    assert config.trial.stuck_rule == "stall" and config.trial.stuck_window == 2.0
    assert _changed(config, v["stuck_rule=progress"]) == {"trial": {"stuck_rule": "progress"}}
    others = [w for w in STUCK_WINDOWS if w != 2.0]
    assert others == [1.0, 3.0, 5.0, 7.0, 10.0]
    for w in others:
        assert _changed(config, v[f"stuck_window={w:g}s"]) == {"trial": {"stuck_window": w}}
        # the old rule's W sweep, comparable with the earlier study's
        assert _changed(config, v[f"progress+stuck_window={w:g}s"]) == {
            "trial": {"stuck_rule": "progress", "stuck_window": w}}
    assert _changed(config, v["stuck_nominal_radius=4cm"]) == {
        "trial": {"stuck_nominal_radius": 0.04}}
    assert _changed(config, v["stuck_nominal_radius=inf"]) == {
        "trial": {"stuck_nominal_radius": ANYWHERE_RADIUS}}
    assert "stuck_nominal_radius=1cm" not in v  # the baseline's radius is not repeated
    assert _changed(config, v["wrong_bolt=nearest"]) == {"trial": {"wrong_bolt": "nearest"}}
    assert sorted(NOMINAL_RADII) == [0.01, 0.04, math.inf]


def test_every_variant_is_valid_and_its_change_text_names_its_values():
    config = Config()
    variants = default_variants(config)
    for v in variants:
        assert _changed(config, v), f"{v.name} changes nothing"
        v.apply(config)
    v = _by_name(config)
    assert v["progress+stuck_window=5s"].change == (
        "trial.stuck_rule = progress, trial.stuck_window = 5 s (baseline stall, 2 s)")
    assert v["stuck_nominal_radius=4cm"].change == (
        "trial.stuck_nominal_radius = 4 cm (baseline 1 cm)")
    assert "inf" in v["stuck_nominal_radius=inf"].change
    # the variants kept from the earlier study
    for name in ("D-25%", "D+25%", "E-15%", "E+25%", "E+100%", "Gamma-25%", "Gamma+25%",
                 "A'-25%", "A'+25%", "mu_theta-25%", "mu_theta+25%", "success_radius-25%",
                 "success_radius+25%", "time_limit-25%", "time_limit+25%",
                 "reading-per-axis"):
        assert name in v, name
    assert _changed(config, v["E+100%"]) == {"model": {"E": 0.1}}


def test_variants_follow_a_progress_baseline():
    config = _progress_config()
    v = _by_name(config)
    assert _changed(config, v["stuck_rule=stall"]) == {"trial": {"stuck_rule": "stall"}}
    assert "stuck_rule=progress" not in v
    # the radius is a stall-rule key: under a progress baseline its variants run the stall rule
    assert "stuck_nominal_radius=1cm" not in v  # that is "stuck_rule=stall"
    for name, radius in (("stuck_nominal_radius=4cm", 0.04),
                         ("stuck_nominal_radius=inf", ANYWHERE_RADIUS)):
        assert _changed(config, v[name]) == {
            "trial": {"stuck_rule": "stall", "stuck_nominal_radius": radius}}


def test_anywhere_radius_exceeds_every_tip_to_target_distance():
    """While theta_t < 90 deg, |tip - true bolt| <= max(|home - true|, |target - true|).

    Beyond that radius both inputs point back toward the true bolt (y_t points
    to a target nearer to it than the tip), so the tip is never farther than
    that radius plus the farthest target from the true bolt from any target.
    """
    from sbc_cli.sim.unit import scene_for

    config = Config()
    scene = scene_for(config)
    bolts, home = np.asarray(scene.bolts), np.asarray(scene.home_tip)
    offset = max(config.trial.autonomy_levels_m)
    spread = float(np.linalg.norm(bolts[:, None] - bolts[None], axis=2).max())
    from_true = max(float(np.linalg.norm(bolts - home, axis=1).max()), spread + offset)
    assert from_true + spread + offset < ANYWHERE_RADIUS
    # theta_t <= Theta; Theta ~ N(mu, sigma) is below 90 deg but for 7 sigma
    assert config.human.mu_theta_deg + 7 * config.human.sigma_theta_deg <= 90.0
    assert "anywhere" in outcome_rule(_by_name(config)["stuck_nominal_radius=inf"].apply(config))


def test_nearest_draws_other_wrong_bolts_than_any():
    from sbc_cli.scene.mico import bolt_layout
    from sbc_cli.sim.design import STREAM_CALIBRATION, draw_set, nearest_bolts, stream

    base = Config()
    near = _by_name(base)["wrong_bolt=nearest"].apply(base)
    bolts = bolt_layout(base.scene)
    differ = 0
    for s in range(20):
        a = draw_set(stream(7, STREAM_CALIBRATION, 0, 0, s), base, bolts, 10.0, 0.04)
        n = draw_set(stream(7, STREAM_CALIBRATION, 0, 0, s), near, bolts, 10.0, 0.04)
        assert a.Theta == n.Theta  # the same stream: only the wrong bolts may differ
        for pa, pn in zip(a.plans, n.plans, strict=True):
            np.testing.assert_array_equal(pa.perceived, pn.perceived)
            assert pn.wrong_id in nearest_bolts(bolts, pn.bolt)
            assert pa.wrong_id != pa.bolt and pn.wrong_id != pn.bolt
            differ += pa.wrong_id != pn.wrong_id
    assert differ > 0


def test_outcome_rule_is_written_from_the_values():
    config = Config()
    v = _by_name(config)
    base = outcome_rule(config)
    assert "stall rule" in base and "2 mm" in base and "for 2 s" in base
    assert "within 1 cm of the robot's nominal target" in base and "any other bolt" in base
    assert "60 s" in base
    texts = {name: outcome_rule(var.apply(config)) for name, var in v.items()}
    assert "has not improved by 2 mm for 2 s" in texts["stuck_rule=progress"]
    assert "for 7 s" in texts["progress+stuck_window=7s"]
    assert "for 5 s" in texts["stuck_window=5s"] and "stall rule" in texts["stuck_window=5s"]
    assert "within 4 cm of the robot's nominal target" in texts["stuck_nominal_radius=4cm"]
    assert "nearest" in texts["wrong_bolt=nearest"]
    assert "75 s" in texts["time_limit+25%"]
    # the model's variants keep the baseline's rule, every rule variant has its own text
    assert texts["E+25%"] == base
    rule_names = [n for n in v if n.startswith(("stuck", "progress", "wrong"))]
    assert len({texts[n] for n in rule_names}) == len(rule_names)
    assert base not in {texts[n] for n in rule_names}


def test_the_grid_covers_six_intent_levels():
    trial = Config().trial
    assert DEFAULT_INTENT_LEVELS == tuple(range(len(trial.intent_levels_s))) == tuple(range(6))
    assert tuple(range(len(trial.autonomy_levels_m))) == DEFAULT_AUTONOMY_LEVELS


def test_success_rows_count_outcomes():
    table = pd.DataFrame({
        "policy": ["bell", "bell", "bell", "positive", "positive"],
        "intent_level": [5, 5, 5, 0, 0], "autonomy_level": [0, 0, 0, 1, 1],
        "success": [True, False, False, False, True],
        "sim_outcome": ["success", "stuck", "timeout", "stuck", "success"]})
    rows = success_rows(table)
    assert rows == [
        {"policy": "bell", "intent_level": 5, "autonomy_level": 0, "n": 3, "successes": 1,
         "stuck": 1, "timeout": 1, "rate": round(1 / 3, 6)},
        {"policy": "positive", "intent_level": 0, "autonomy_level": 1, "n": 2,
         "successes": 1, "stuck": 1, "timeout": 0, "rate": 0.5}]
    assert success_rows(table.iloc[0:0]) == []


def _tiny() -> Config:
    data = Config().to_dict()
    data["estimate"]["calibration_sets"] = 2
    return config_from_dict(data)


_TINY_GRID = {"sets": 1, "intent_levels": (0, 5), "autonomy_levels": (0, 1)}


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory: pytest.TempPathFactory) -> tuple[Config, list[Variant], object]:
    """A study of two variants on four conditions, one set, two workers."""
    config = _tiny()
    v = _by_name(config)
    chosen = [v["stuck_rule=progress"], v["wrong_bolt=nearest"]]
    out = tmp_path_factory.mktemp("tiny") / "sens"
    return config, chosen, sensitivity(out, config, jobs=2, variants=chosen, **_TINY_GRID)


@pytest.mark.slow
def test_tiny_study_writes_verdicts_rates_and_rules(tiny_study):
    config, chosen, study = tiny_study
    out = study.out
    data = json.loads((out / "sensitivity.json").read_text())
    assert data["schema"] == "sbc.sensitivity/2"
    assert data["intent_levels"] == [0, 5] and data["autonomy_levels"] == [0, 1]
    assert data["conditions"] == ["i0_a0", "i0_a1", "i5_a0", "i5_a1"]
    assert [r["name"] for r in data["variants"]] == ["stuck_rule=progress", "wrong_bolt=nearest"]
    for run in (data["baseline"], *data["variants"]):
        assert not run["error"]
        assert set(run["verdicts"]) == {f.id for f in FINDINGS}
        assert set(run["verdicts"].values()) <= set(VERDICTS)
        cells = {(r["policy"], r["intent_level"], r["autonomy_level"]) for r in run["success"]}
        assert cells == {(p, i, a) for p in ("positive", "negative", "bell")
                         for i in (0, 5) for a in (0, 1)}
        for r in run["success"]:
            assert r["n"] == 6 and r["successes"] + r["stuck"] + r["timeout"] == 6
        metrics = pd.read_csv(Path(run["folder"]) / "metrics.csv")
        assert len(metrics) == 4 * 3 * 6
        assert (Path(run["folder"]) / "findings.json").is_file()
    assert data["variants"][0]["rule"] == outcome_rule(chosen[0].apply(config))
    assert data["baseline"]["rule"] == outcome_rule(config) != data["variants"][0]["rule"]
    for fid, text in data["survives"].items():
        k, n = (int(x) for x in text.split("/"))
        assert n == 2 and 0 <= k <= 2, fid
    table = study.success_table()
    assert list(table.columns) == ["variant", "policy", "L0", "L5"]
    assert len(table) == 3 * 3 and all("/" in c for c in table["L0"])
    text = (out / "sensitivity.txt").read_text()
    md = (out / "sensitivity.md").read_text()
    for doc in (text, md):
        assert "each cell lists autonomy L0/L1" in doc and "stuck_rule=progress" in doc
        assert outcome_rule(chosen[0].apply(config)) in doc
    verdicts = pd.read_csv(out / "sensitivity.csv")
    assert list(verdicts.columns) == ["finding", "baseline", "stuck_rule=progress",
                                      "wrong_bolt=nearest", "survives"]


@pytest.mark.slow
def test_study_numbers_do_not_depend_on_the_workers(tiny_study, tmp_path: Path):
    config, chosen, two = tiny_study
    one = sensitivity(tmp_path / "j1", config, jobs=1, variants=chosen, **_TINY_GRID)
    for a, b in zip([one.baseline, *one.variants], [two.baseline, *two.variants], strict=True):
        assert a.verdicts == b.verdicts and a.evidence == b.evidence
        assert a.success == b.success and a.calibration == b.calibration
        ma = pd.read_csv(a.folder / "metrics.csv").drop(columns=["source"])
        mb = pd.read_csv(b.folder / "metrics.csv").drop(columns=["source"])
        pd.testing.assert_frame_equal(ma, mb)


@pytest.mark.parametrize("args, needle", [
    (["--quick", "--sets", "3"], "--quick"),
    (["--keep-steps", "most"], "--keep-steps"),
    (["--intent-levels", "0,9"], "--intent-levels"),
    (["--autonomy-levels", "x"], "--autonomy-levels"),
])
def test_bad_options_are_one_line_usage_errors(tmp_path: Path, args: list[str], needle: str):
    res = CliRunner().invoke(main, ["sensitivity", "--out", str(tmp_path / "s"), *args])
    assert res.exit_code == 2, res.output
    assert needle in res.output and "Traceback" not in res.output
    assert not (tmp_path / "s" / "variants").exists()  # refused before any run


def test_an_existing_study_needs_force(tmp_path: Path):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "sensitivity.json").write_text("{}\n")
    res = CliRunner().invoke(main, ["sensitivity", "--out", str(tmp_path / "s"), "--quick"])
    assert res.exit_code == 2 and "--force" in res.output


def _group_alive(pgid: int) -> list[int]:
    """Processes (not zombies) whose process group is pgid, from /proc."""
    alive = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if fields[0] != "Z" and int(fields[2]) == pgid:
            alive.append(int(entry.name))
    return alive


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_ctrl_c_stops_the_study_and_leaves_no_worker(tmp_path: Path):
    tiny = tmp_path / "tiny.toml"
    tiny.write_text("[estimate]\ncalibration_sets = 2\n")
    out = tmp_path / "sens"
    cmd = [sys.executable, "-c", "from sbc_cli.cli import main; main()", "sensitivity",
           "--out", str(out), "--quick",
           "--jobs", "2", "--config", str(tiny)]
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (out / "variants").is_dir() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert (out / "variants").is_dir(), "the study never started"
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends: the whole group
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=60)
        stopped = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 1 and "interrupted" in err, err
    assert stopped < 30  # the variants not started were cancelled, not run
    assert not (out / "sensitivity.json").exists()
    deadline = time.monotonic() + 10
    while _group_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _group_alive(proc.pid) == []


@pytest.mark.slow
def test_a_failed_variant_is_a_failure_of_the_study(tmp_path: Path):
    """The one exit-code rule: a variant whose run raised fails the study (exit 1, as a
    failed stage of reproduce), and the study is still written with the variant marked."""
    broken = Variant("E=1e-4", "E", "E = 0.0001 (CIIU7 fails at the calibration)",
                     {"model": {"E": 0.0001}})
    study = sensitivity(tmp_path / "s", _tiny(), jobs=1, variants=[broken], sets=1,
                        intent_levels=(0,), autonomy_levels=(0,))
    (failed,) = study.status.failed
    assert failed.startswith("variant E=1e-4 failed: ConfigError: model.E = 0.0001")
    assert study.status.exit_code() == 1 and study.status.skipped == []
    verdicts = pd.read_csv(tmp_path / "s" / "sensitivity.csv")
    assert set(verdicts["E=1e-4"]) == {"error"}
    assert all(v.startswith("0/0") for v in verdicts["survives"])
