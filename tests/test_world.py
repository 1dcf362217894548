"""The world of docs/world.md: home pose, bolts, reachability, tracking, trial rules."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from sbc_cli.config import Config
from sbc_cli.files.manifest import read_manifest
from sbc_cli.logs.reader import read_session
from sbc_cli.model.arbitration import conf_au, conf_in
from sbc_cli.scene.mico import MicoScene
from sbc_cli.sim.design import Condition
from sbc_cli.sim.illustration import edge_direction, run_illustration
from sbc_cli.sim.inputs import human_input
from sbc_cli.sim.sweep import simulate
from sbc_cli.sim.tracking import TRACKING_BOUND_MAX, TRACKING_BOUND_P99, TrackingStats

CFG = Config()


@pytest.fixture(scope="module")
def scene() -> MicoScene:
    s = MicoScene(CFG.scene, dt=CFG.dt)
    yield s
    s.close()


def test_home_pose_holds_the_tool_down_above_the_bolts(scene: MicoScene) -> None:
    assert scene.tool_tilt() < 1e-6
    tip = scene.home_tip
    assert math.hypot(tip[0], tip[1]) == pytest.approx(0.19, abs=1e-4)
    assert math.degrees(math.atan2(tip[1], tip[0])) == pytest.approx(-40.0, abs=0.05)
    assert tip[2] == pytest.approx(0.25, abs=1e-4)
    assert np.all(scene.bolts[:, 2] < tip[2] - 0.1)


def test_every_bolt_starts_about_D_away(scene: MicoScene) -> None:
    d = np.linalg.norm(scene.bolts - scene.home_tip, axis=1)
    D = CFG.model.D
    assert np.median(d) == pytest.approx(0.197, abs=1e-3)
    assert d.min() == pytest.approx(0.180, abs=1e-3) and d.max() == pytest.approx(0.207, abs=1e-3)
    assert np.all(np.abs(d / D - 1) < 0.15)
    gaps = sorted(np.linalg.norm(a - b) for a, b in itertools.combinations(scene.bolts, 2))
    assert gaps[0] == pytest.approx(0.080, abs=1e-3) and gaps[-1] == pytest.approx(0.183, abs=1e-3)


def _straight(scene: MicoScene, start: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    """Step 1.25 mm at a time toward target; (worst step error, final miss), m."""
    tip, worst = start, 0.0
    for _ in range(400):
        v = target - tip
        dist = float(np.linalg.norm(v))
        if dist < 1e-5:
            break
        aim = tip + v / dist * min(0.00125, dist)
        tip = scene.move_tip_to(aim)
        worst = max(worst, float(np.linalg.norm(tip - aim)))
    return worst, float(np.linalg.norm(target - tip))


def test_ten_cm_around_every_bolt_is_reachable_with_the_tool_down(scene: MicoScene) -> None:
    # the largest autonomy offset: the robot may drive the tip 10 cm from a bolt in any
    # direction (a reduced version of docs/world.md's 86-direction check)
    dirs = [np.array(v, float) / np.linalg.norm(v) for v in
            itertools.product((-1, 0, 1), repeat=3) if sum(map(abs, v)) in (1, 3)]
    for bolt in scene.bolts:
        for u in [np.zeros(3), *dirs]:
            worst, miss = _straight(scene, scene.reset_home(), bolt + 0.10 * u)
            assert worst < 5e-5 and miss < 1e-4, (bolt, u, worst, miss)
            assert scene.tool_tilt() < 1e-3


def test_theta_is_clamped_at_Theta_beyond_D() -> None:
    tip, target, hint = np.zeros(3), np.array([0.0, 0.3, 0.0]), np.array([0.0, 0.0, 1.0])
    Theta = math.radians(20.0)
    x = human_input(tip, target, Theta, 0.2, 0.025, hint)
    angle = math.acos(float(x @ (target / np.linalg.norm(target))) / np.linalg.norm(x))
    assert angle == pytest.approx(Theta, abs=1e-12)
    x2 = human_input(np.array([0.0, 0.2, 0.0]), target, Theta, 0.2, 0.025, hint)
    assert math.acos(float(x2[1]) / np.linalg.norm(x2)) == pytest.approx(Theta / 2, abs=1e-12)


def test_the_illustration_starts_at_the_edge_of_shared_control() -> None:
    il = run_illustration(CFG)
    D = CFG.model.D
    start_d = float(np.linalg.norm(il.nominal))
    assert start_d <= D and start_d == pytest.approx(D, abs=1e-12)
    assert float(np.linalg.norm(il.nominal - il.target)) == pytest.approx(il.offset, abs=1e-12)
    assert float(conf_in(start_d, 0.0, D, CFG.model.E)) == 0.0
    assert float(conf_au(start_d, il.estimates.sigma_a, D, CFG.model.gamma)) > 0.99
    assert il.runs["negative"].steps["alpha"][0] > 0.99
    assert il.runs["positive"].steps["alpha"][0] == 0.0 == il.runs["bell"].steps["alpha"][0]
    # no direction reaches D: the nearest one (pointing at the start) is taken
    assert edge_direction(0.2, 0.04, 0.1) == pytest.approx((0.0, -1.0))


def test_tracking_stats_merge_and_bound_percentiles() -> None:
    rng = np.random.default_rng(1)
    e = rng.lognormal(-16, 1.5, 5000)
    whole, parts = TrackingStats(), [TrackingStats() for _ in range(3)]
    whole.add(e)
    for k, p in enumerate(parts):
        p.add(e[k::3])
    merged = TrackingStats.combine(parts)
    assert merged.to_dict() == whole.to_dict()
    for q in (50, 99):
        true = float(np.percentile(e, q, method="inverted_cdf"))
        assert true <= merged.percentile(q) <= true * 10 ** (1 / 20) + 1e-18
    assert merged.max_m == e.max()
    assert TrackingStats.from_dict(json.loads(json.dumps(merged.to_dict()))) == merged


@pytest.mark.slow
def test_a_small_sweep_tracks_its_commands_and_records_stalls(tmp_path) -> None:
    run = tmp_path / "run"
    res = simulate(run, CFG, sets=1, seed=3, conditions=[Condition(5, 5), Condition(2, 3)], jobs=1)
    manifest = json.loads((run / "manifest.json").read_text())
    tr = manifest["tracking"]
    assert tr["mode"] == "kinematic" and tr["steps"] > 1000
    assert tr["p99_m"] <= TRACKING_BOUND_P99 and tr["max_m"] <= TRACKING_BOUND_MAX
    assert res.summary()["tracking"]["max_m"] == tr["max_m"]
    # the same figures from the logs alone: |tip_{i+1} - tip_i - m_i dt|
    worst, stalls = 0.0, 0
    for rec in read_manifest(run / "manifest.json").written.values():
        s = read_session(run / rec["path"])
        ends = [e for e in _events(run / rec["path"]) if e["event"] == "end"]
        for k in range(len(s.approaches)):
            idx = np.flatnonzero(s.segment == k)
            step = s.tip[idx[1:]] - s.tip[idx[:-1]] - s.m[idx[:-1]] * CFG.dt
            worst = max(worst, float(np.linalg.norm(step, axis=1).max()))
            # the end event says where the tip stalled: the last step's distances
            last = idx[-1]
            assert ends[k]["to_true"] == pytest.approx(
                float(np.linalg.norm(s.tip[last] - s.true[last])), abs=1e-12)
            assert ends[k]["to_nominal"] == pytest.approx(
                float(np.linalg.norm(s.tip[last] - s.nominal[last])), abs=1e-12)
            assert ends[k]["nominal_id"] == int(s.nominal_id[last])
            assert 0 <= ends[k]["last_progress_t"] <= ends[k]["duration"]
            stalls += ends[k]["outcome"] == "stuck"
    assert worst == pytest.approx(tr["max_m"], rel=1e-6, abs=1e-12)
    assert stalls > 0  # the positive policy stalls at a 10 cm offset


def _events(path) -> list[dict]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [json.loads(m.data) for _, _, m in
                make_reader(f).iter_messages(topics=["/sbc/approach"])]
