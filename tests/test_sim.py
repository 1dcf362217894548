"""The trial loop, the sweep and `sbc simulate` (docs/model.md §4)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from mcap.reader import make_reader

from sbc_cli.cli import main
from sbc_cli.config import Config, config_from_dict
from sbc_cli.errors import ConfigError, OutputExistsError
from sbc_cli.files.manifest import read_manifest
from sbc_cli.model.policies import BUILTIN_POLICIES, Estimates
from sbc_cli.sim.approach import ApproachPlan, InjectedIntent, PointMover, run_approach
from sbc_cli.sim.calibration import calibrate
from sbc_cli.sim.design import Condition, draw_set, stream
from sbc_cli.sim.inputs import human_input, robot_input
from sbc_cli.sim.sweep import SerialExecutor, simulate

FAST = {"estimate": {"calibration_sets": 2}}


def fast_config(**sections) -> Config:
    data = {**FAST, **sections}
    return config_from_dict(data)


def test_human_input_curves_and_straightens():
    tip, target = np.zeros(3), np.array([0.0, 0.2, 0.0])
    Theta = math.radians(20)
    x = human_input(tip, target, Theta, D=0.2, speed=0.025, axis_hint=np.array([0, 0, 1.0]))
    assert np.linalg.norm(x) == pytest.approx(0.025)
    # theta_t = Theta * b_t / D = 20 deg at b = D
    angle = math.degrees(math.acos(x @ target / (np.linalg.norm(x) * 0.2)))
    assert angle == pytest.approx(20.0)
    near = human_input(np.array([0, 0.19, 0]), target, Theta, 0.2, 0.025, np.array([0, 0, 1.0]))
    assert math.degrees(math.acos(near[1] / 0.025)) == pytest.approx(1.0)
    assert np.allclose(human_input(target, target, Theta, 0.2, 0.025, np.array([0, 0, 1.0])), 0)


def test_robot_input_magnitude_is_min_of_speed_and_reach():
    y = robot_input(np.zeros(3), np.array([0.1, 0, 0]), speed=0.025, rate_hz=20)
    assert np.allclose(y, [0.025, 0, 0])
    y = robot_input(np.zeros(3), np.array([0.0005, 0, 0]), speed=0.025, rate_hz=20)
    assert np.allclose(y, [0.01, 0, 0])  # reaches the nominal target in one step


def _plan(offset: np.ndarray, tau: float = 0.0, wrong: int | None = None) -> ApproachPlan:
    bolts = np.array([[0.0, 0.2, 0.0], [0.08, 0.2, 0.0]])
    return ApproachPlan(bolt=0, bolts=bolts, perceived=bolts + offset, wrong_id=wrong, tau=tau,
                        Theta=math.radians(20), axis_hint=np.array([0, 0, 1.0]))


def test_point_approach_mechanisms():
    cfg = Config()
    mover = PointMover(np.zeros(3))
    clean = _plan(np.zeros(3))
    for policy in BUILTIN_POLICIES.values():
        res = run_approach(mover, clean, policy, Estimates(0.0, 0.0), cfg, InjectedIntent())
        assert res.outcome == "success"
    off = _plan(np.array([0.04, 0.0, 0.0]))
    est = Estimates(0.0, 0.04)
    pos = run_approach(mover, off, BUILTIN_POLICIES["positive"], est, cfg, InjectedIntent(),
                       keep_steps=True)
    assert pos.outcome == "stuck"
    # stuck at the nominal target: the last tip is on the perceived bolt, not the true one
    assert np.linalg.norm(pos.steps["tip"][-1] - off.perceived[0]) < 0.005
    bell = run_approach(mover, off, BUILTIN_POLICIES["bell"], est, cfg, InjectedIntent())
    assert bell.outcome == "success"


def test_wrong_target_period_is_injected():
    cfg = Config()
    plan = _plan(np.zeros((2, 3)), tau=2.0, wrong=1)
    res = run_approach(PointMover(np.zeros(3)), plan, BUILTIN_POLICIES["bell"],
                       Estimates(0.05, 0.0), cfg, InjectedIntent(), keep_steps=True)
    t, nid = res.steps["t"], res.steps["nominal_id"]
    assert set(nid[t < 2.0]) == {1} and set(nid[t >= 2.0]) == {0}


def test_timeout_and_stuck_are_config_values():
    cfg = config_from_dict({"trial": {"time_limit": 1.0}})
    res = run_approach(PointMover(np.zeros(3)), _plan(np.zeros(3)), BUILTIN_POLICIES["bell"],
                       Estimates(0, 0), cfg, InjectedIntent())
    assert res.outcome == "timeout" and res.duration == pytest.approx(1.0)


def test_draws_depend_only_on_seed_condition_set():
    cfg = Config()
    bolts = np.arange(18, dtype=float).reshape(6, 3) / 100
    a = draw_set(stream(3, 1, 2, 4, 7), cfg, bolts, 4.0, 0.06)
    b = draw_set(stream(3, 1, 2, 4, 7), cfg, bolts, 4.0, 0.06)
    c = draw_set(stream(3, 1, 2, 4, 8), cfg, bolts, 4.0, 0.06)
    assert a.Theta == b.Theta != c.Theta
    assert np.array_equal(a.plans[0].perceived, b.plans[0].perceived)
    offsets = np.linalg.norm(a.plans[0].perceived - bolts, axis=1)
    assert np.allclose(offsets, 0.06)  # fixed magnitude, random direction
    assert all(p.wrong_id != p.bolt for p in a.plans)


def test_calibration_measures_deviations():
    cfg = fast_config()
    bolts = np.array([[0.0, 0.2, 0.0], [0.1, 0.2, 0.0]])  # the wrong bolt is 0.1 m away
    cal = calibrate(cfg, bolts, np.zeros(3), seed=0)
    assert cal.sigma_n[0] == 0.0
    assert all(np.diff(cal.sigma_n) >= 0)  # longer wrong periods, larger deviations
    # sigma_n^2 = 0.1^2 * (fraction of steps with the wrong bolt) <= 0.1^2
    assert 0.02 < cal.sigma_n[1] < cal.sigma_n[5] <= 0.1 + 1e-12
    assert cal.sigma_a == pytest.approx(cfg.trial.autonomy_levels_m)  # distance reading
    per_axis = calibrate(config_from_dict({**FAST, "estimate": {"calibration_sets": 2,
                                                                "reading": "per-axis"}}),
                         bolts, np.zeros(3), seed=0)
    assert per_axis.sigma_a[3] == pytest.approx(cfg.trial.autonomy_levels_m[3] / math.sqrt(3))


def test_calibration_rejects_E_too_small():
    cfg = config_from_dict({**FAST, "model": {"E": 0.03}})  # (0 - 0.2)^2 = 0.04 > 0.03
    with pytest.raises(ConfigError, match="must exceed"):
        calibrate(cfg, np.array([[0, 0.2, 0], [0.1, 0.2, 0]]), np.zeros(3), seed=0)


def _hashes(result) -> dict[str, str]:
    return {t.path: t.sha256 for t in result.trials}


CONDS = [Condition(0, 0), Condition(5, 2)]


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return simulate(out, fast_config(), sets=1, seed=11, conditions=CONDS, jobs=1)


def test_sweep_writes_logs_and_manifest(serial_run):
    manifest = json.loads(serial_run.manifest.read_text())
    assert manifest["complete"] is True
    m = read_manifest(serial_run.manifest)
    assert len(m.planned) == len(m.written) == manifest["written_logs"] == 2 * 3
    for rec in m.written.values():
        path = serial_run.out / rec["path"]
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            summary = reader.get_summary()
            assert summary is not None and summary.statistics.message_count > 0
            topics = {c.topic for c in summary.channels.values()}
            assert topics == {"/sbc/step", "/sbc/approach"}
            n = sum(1 for _ in reader.iter_messages(topics=["/sbc/approach"]))
            assert n == 12  # six approaches, a start and an end each
            meta = {m.name: m.metadata for m in reader.iter_metadata()}
            assert meta["sbc.session"]["policy"] == rec["policy"]


def test_sweep_is_deterministic_over_reruns_workers_and_subsets(serial_run, tmp_path):
    again = simulate(tmp_path / "again", fast_config(), sets=1, seed=11, conditions=CONDS, jobs=1)
    assert _hashes(again) == _hashes(serial_run)
    two = simulate(tmp_path / "two", fast_config(), sets=1, seed=11, conditions=CONDS, jobs=2)
    assert _hashes(two) == _hashes(serial_run)
    subset = simulate(tmp_path / "sub", fast_config(), sets=1, seed=11, conditions=[CONDS[1]],
                      policies=("bell",), jobs=1)
    for path, digest in _hashes(subset).items():
        assert _hashes(serial_run)[path] == digest
    other = simulate(tmp_path / "other", fast_config(), sets=1, seed=12, conditions=[CONDS[1]],
                     policies=("bell",), executor=SerialExecutor())
    assert set(_hashes(other).values()).isdisjoint(_hashes(serial_run).values())


def test_sanity_on_the_mico_scene(tmp_path):
    res = simulate(tmp_path / "s", fast_config(), sets=2, seed=5,
                   conditions=[Condition(0, 0), Condition(0, 2)], jobs=1)
    by = {}
    for t in res.trials:
        by.setdefault((t.autonomy_level, t.policy), []).extend(t.outcomes)
    for policy in ("positive", "negative", "bell"):
        assert set(by[(0, policy)]) == {"success"}, policy  # no uncertainty
    assert by[(2, "bell")].count("success") == len(by[(2, "bell")])  # 4 cm offset
    assert by[(2, "positive")].count("stuck") >= len(by[(2, "positive")]) - 1


def test_refuses_to_overwrite(serial_run):
    with pytest.raises(OutputExistsError):
        simulate(serial_run.out, fast_config(), sets=1, seed=11, conditions=CONDS, jobs=1)


def test_user_policy_runs_through_the_sweep(tmp_path, monkeypatch):
    mod = tmp_path / "mypolicies.py"
    mod.write_text("import numpy as np\n"
                   "def half(d, est, model):\n    return np.where(d <= model.D, 0.5, 0.0)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    res = simulate(tmp_path / "u", fast_config(), sets=1, seed=1, conditions=[Condition(0, 0)],
                   policies=("mypolicies:half",), jobs=1)
    assert res.trials[0].path.endswith("set0000_mypolicies_half.mcap")
    assert len(res.trials[0].outcomes) == 6


def test_cli_simulate(tmp_path):
    runner = CliRunner()
    cfg = tmp_path / "c.toml"
    cfg.write_text("[estimate]\ncalibration_sets = 2\n")
    out = tmp_path / "run"
    args = ["simulate", "--out", str(out), "--sets", "1", "--intent-levels", "0",
            "--autonomy-levels", "0", "--policy", "bell", "--config", str(cfg), "--format", "json"]
    result = runner.invoke(main, args)
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["trials"] == 1 and summary["approaches"] == 6
    again = runner.invoke(main, args)
    assert again.exit_code == 2 and "--force" in again.stderr
    bad = runner.invoke(main, ["simulate", "--out", str(out), "--policy", "nope", "--force"])
    assert bad.exit_code == 2 and "unknown policy" in bad.stderr
    levels = runner.invoke(main, ["simulate", "--out", str(out), "--intent-levels", "9"])
    assert levels.exit_code == 2 and "outside" in levels.stderr


def test_fast_paths_equal_the_general_ones(tmp_path):
    # the loop's closed-form alphas equal the policy functions on the logged distances
    plan = _plan(np.array([0.03, 0.0, 0.0]), tau=1.0, wrong=1)
    est = Estimates(0.06, 0.03)
    cfg = Config()
    for name, policy in BUILTIN_POLICIES.items():
        res = run_approach(PointMover(np.zeros(3)), plan, policy, est, cfg, InjectedIntent(),
                           keep_steps=True)
        d = np.linalg.norm(res.steps["nominal"] - res.steps["tip"], axis=1)
        assert np.allclose(res.steps["alpha"], policy(d, est, cfg.model), atol=1e-12), name
        wrapped = run_approach(PointMover(np.zeros(3)), plan,
                               lambda d, e, m, p=policy: p(d, e, m), est, cfg, InjectedIntent(),
                               keep_steps=True)
        assert np.allclose(wrapped.steps["alpha"], res.steps["alpha"], atol=1e-12)
    # write_step produces the bytes step() produces from the equivalent record
    from mcap.reader import make_reader as mk

    from sbc_cli.logs.writer import SessionLogWriter, vec

    vals = dict(tip=np.array([0.1, -0.2, 0.3]), x=np.array([1e-3, 2.5, -0.0]),
                y=np.array([0.0, 0.1, 1 / 3]), m=np.array([7.0, 8.0, 9.0]),
                nominal=np.array([0.5, 0.5, 0.5]), true=np.array([0.25, 0.125, 0.0]))
    path = tmp_path / "w.mcap"
    with SessionLogWriter(path, {"policy": "bell"}) as w:
        w.write_step(0, 2, 0.05, vals["tip"], vals["x"], vals["y"], vals["m"], 0.25,
                     np.float64(0.5), 1.0, 3, vals["nominal"], 4, vals["true"])
        w.step(1, {"approach": 2, "t": 0.05, "tip": vec(vals["tip"]), "x": vec(vals["x"]),
                   "y": vec(vals["y"]), "m": vec(vals["m"]), "alpha": 0.25, "conf_in": 0.5,
                   "conf_au": 1.0, "nominal_id": 3, "nominal": vec(vals["nominal"]),
                   "true_id": 4, "true": vec(vals["true"])})
    with open(path, "rb") as f:
        msgs = [m.data for _, _, m in mk(f).iter_messages(topics=["/sbc/step"])]
    assert len(msgs) == 2 and msgs[0] == msgs[1]
    assert json.loads(msgs[0])["y"]["z"] == 1 / 3


def test_inferred_intent_model():
    from sbc_cli.sim.inferred import InferredIntent

    cfg = fast_config()
    bolts = np.array([[0.0, 0.2, 0.0], [0.08, 0.2, 0.0], [-0.08, 0.2, 0.0]])
    draw = draw_set(stream(0, 1, 3, 0, 0), cfg, bolts, 2.0, 0.0)
    plan = draw.plans[0]
    runs = []
    for _ in range(2):
        intent = InferredIntent(cfg, bolts, 0, Condition(3, 0), 0)
        runs.append(run_approach(PointMover(np.zeros(3)), plan, BUILTIN_POLICIES["bell"],
                                 Estimates(0.05, 0.0), cfg, intent, keep_steps=True))
    nid = runs[0].steps["nominal_id"]
    assert np.array_equal(nid, runs[1].steps["nominal_id"])  # deterministic
    assert nid[-1] == plan.bolt  # the inference ends on the true bolt
    early = nid[runs[0].steps["t"] < 1.0]
    assert np.mean(early == plan.wrong_id) > 0.5  # the gaze glances mislead it at first
    assert runs[0].outcome == "success"


def test_dynamic_mode_sweep(tmp_path):
    cfg = fast_config(trial={"mode": "dynamic"})
    res = simulate(tmp_path / "dyn", cfg, sets=1, seed=3, conditions=[Condition(0, 0)],
                   policies=("bell",), jobs=1)
    assert res.trials[0].outcomes == ("success",) * 6
    meta = json.loads(res.manifest.read_text())
    assert meta["config"]["trial"]["mode"] == "dynamic"


def test_bad_user_policy_is_refused_in_the_loop():
    from sbc_cli.errors import PolicyError

    def too_big(d, est, model):
        return np.full_like(d, 1.5)

    with pytest.raises(PolicyError, match="alpha = 1.5"):
        run_approach(PointMover(np.zeros(3)), _plan(np.zeros(3)), too_big, Estimates(0, 0),
                     Config(), InjectedIntent(), policy_name="too_big")


def test_a_plans_units_share_one_config_text_and_calibration(tmp_path):
    """The parent holds every unit of the plan: the config text and the calibration are
    one object shared by all of them, not a copy each (issue 18: 90 MB at 1,000 sets)."""
    from sbc_cli.sim.calibration import Calibration
    from sbc_cli.sim.sweep import _Plan, _units

    cfg = config_from_dict({})
    plan = _Plan(cfg, 3, 0, [Condition(0, 0), Condition(1, 2)], ("positive", "bell"),
                 "injected", "all", False, False, None)
    cal = Calibration(reading="distance", sigma_n=(0.0,) * 6, sigma_a=(0.0,) * 6, sets=1)
    units, _digest = _units(plan, tmp_path, cal)
    assert len(units) == 6
    assert len({id(u.config_json) for u in units}) == 1
    assert len({id(u.calibration) for u in units}) == 1
    assert json.loads(units[0].config_json) == json.loads(cfg.to_json())
