"""The outcome rule of docs/world.md ("The outcome rule"): stuck means the tip stands still.

A tip that keeps moving (dragged toward a wrong bolt, or heading back to the
true one after re-inference) is never stuck; a tip held still for the stuck
window W while the human pushes, at the robot's target, is; a person who does
not push is at a standstill, not stuck. The old no-progress rule stays as a
comparison rule and fails the moving tip.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sbc_cli.config import Config, config_from_dict
from sbc_cli.model.policies import Estimates
from sbc_cli.sim.approach import ApproachPlan
from sbc_cli.sim.engine import ApproachSpec, Engine, PointKinematics, StepBatch

TRUE = np.array([0.0, 0.2, 0.0])
WRONG = np.array([0.15, 0.1, 0.0])  # 0.18 m from the start
BOLTS = np.array([TRUE, WRONG])


def robot_only(d, est, model):
    """alpha = 1: the robot drives the tip straight to its target."""
    return np.ones_like(np.asarray(d, dtype=float))


def human_only(d, est, model):
    return np.zeros_like(np.asarray(d, dtype=float))


def _plan(tau: float, wrong: int | None = 1, perceived: np.ndarray = BOLTS) -> ApproachPlan:
    return ApproachPlan(bolt=0, bolts=BOLTS, perceived=perceived, wrong_id=wrong, tau=tau,
                        Theta=math.radians(20), axis_hint=np.array([0, 0, 1.0]))


def _run(config: Config, plan: ApproachPlan, policy, kin=None):
    steps: list[StepBatch] = []
    eng = Engine(config, [ApproachSpec(plan, policy, Estimates(0.05, 0.0), "p")],
                 kin or PointKinematics(np.zeros(3)))
    out = eng.run(steps.append)[0]
    return out, steps


class Frozen:
    """Tips that never move, whatever they are commanded: held still."""

    def __init__(self, home: np.ndarray):
        self._home = np.asarray(home, dtype=float)

    def home(self, n: int) -> np.ndarray:
        return np.array(np.broadcast_to(self._home, (n, 3)), dtype=float)

    def move(self, idx, target):
        return np.array(np.broadcast_to(self._home, (len(idx), 3)), dtype=float)


def test_tip_dragged_toward_a_wrong_bolt_is_not_stuck_while_it_moves():
    cfg = Config()
    W = cfg.trial.stuck_window
    out, steps = _run(cfg, _plan(tau=30.0), robot_only)
    tips = np.array([s.tip[0] for s in steps])
    t = np.array([s.t for s in steps])
    arrived = t[np.flatnonzero(np.linalg.norm(tips - WRONG, axis=1) < 1e-9)[0]]
    # moving at A' for 0.18 m: 7.2 s; only once it stands at the wrong bolt does W run
    assert arrived == pytest.approx(0.18 / cfg.human.speed, abs=0.1)
    assert out.outcome == "stuck" and out.nominal_id == 1
    assert out.duration >= arrived + W - cfg.dt
    assert out.to_nominal < 1e-9
    # the comparison rule fails the same approach while the tip still moves
    old = config_from_dict({"trial": {"stuck_rule": "progress"}})
    out_old, _ = _run(old, _plan(tau=30.0), robot_only)
    assert out_old.outcome == "stuck" and out_old.duration < arrived


def test_tip_heading_back_after_reinference_is_never_stuck():
    cfg = Config()
    # the robot drags the tip most of the way to the wrong bolt, then re-infers
    out, steps = _run(cfg, _plan(tau=6.0), robot_only)
    assert out.outcome == "success"
    speeds = [np.linalg.norm(s.m[0]) for s in steps]
    assert min(speeds[:-1]) > cfg.metrics.zero_speed  # it moved at every step
    old = config_from_dict({"trial": {"stuck_rule": "progress"}})
    assert _run(old, _plan(tau=6.0), robot_only)[0].outcome == "stuck"


def test_tip_held_still_at_the_robot_target_for_W_is_stuck():
    cfg = Config()
    # held at the perceived (nominal) bolt while the human pushes toward the true one
    out, steps = _run(cfg, _plan(tau=0.0, wrong=None), human_only, Frozen(TRUE + [0, 0, 0.005]))
    assert out.outcome == "success"  # within the success radius: success first
    held = TRUE + np.array([0.05, 0.0, 0.0])
    perceived = np.array([held + [0.004, 0, 0], WRONG])
    plan = _plan(tau=0.0, wrong=None, perceived=perceived)
    out, steps = _run(cfg, plan, human_only, Frozen(held))
    assert out.outcome == "stuck"
    assert out.duration == pytest.approx(cfg.trial.stuck_window)
    assert out.last_progress_t == 0.0 and out.to_nominal == pytest.approx(0.004)
    # a longer window waits longer
    longer = config_from_dict({"trial": {"stuck_window": 3.5}})
    assert _run(longer, plan, human_only, Frozen(held))[0].duration == pytest.approx(3.5)


def test_a_stall_away_from_the_robot_target_is_not_a_failure_unless_configured():
    held = TRUE + np.array([0.05, 0.0, 0.0])
    perceived = np.array([held + [0.03, 0, 0], WRONG])  # 3 cm from the robot's target
    plan = _plan(tau=0.0, wrong=None, perceived=perceived)
    short = {"time_limit": 5.0}
    out, _ = _run(config_from_dict({"trial": short}), plan, human_only, Frozen(held))
    assert out.outcome == "timeout"
    anywhere = config_from_dict({"trial": {**short, "stuck_nominal_radius": 1.0}})
    out, _ = _run(anywhere, plan, human_only, Frozen(held))
    assert out.outcome == "stuck" and out.duration == pytest.approx(2.0)


def test_no_push_is_a_standstill_not_a_stall():
    cfg = config_from_dict({"trial": {"time_limit": 5.0}})
    held = TRUE + np.array([0.05, 0.0, 0.0])
    plan = _plan(tau=0.0, wrong=None, perceived=np.array([held, WRONG]))
    eng = Engine(cfg, [ApproachSpec(plan, human_only, Estimates(0.05, 0.0), "p")],
                 Frozen(held))
    while not eng.done:
        # the person pushes for 1.5 s, rests for 0.5 s, and so on: never W of pushing
        pushing = (eng.i * cfg.dt) % 2.0 < 1.5
        eng.step(human=np.array([[0.0, 0.025 if pushing else 0.0, 0.0]]))
    assert eng.outcomes[0].outcome == "timeout"


def test_calibrated_sigma_n_is_monotone_in_the_intent_level():
    """Every intent level calibrates on the same draws, so only tau differs (docs/world.md)."""
    from sbc_cli.sim.calibration import calibrate
    from sbc_cli.sim.sweep import scene_for

    cfg = Config()
    scene = scene_for(cfg)
    bolts, home = np.asarray(scene.bolts), np.asarray(scene.home_tip)
    for seed in (0, 1, 2):  # own draws per level gave L5 < L4 at seed 0 in this scene
        cal = calibrate(cfg, bolts, home, seed)
        assert all(np.diff(cal.sigma_n) >= 0), (seed, cal.sigma_n)
        assert cal.sigma_n[-1] > cal.sigma_n[1] > 0


# ---- windows in steps (docs/engine.md, "Windows in steps") -----------------------------

class FreezeAfter:
    """Row r jumps 3 mm at each of its first k[r] steps, then stands still: the stall
    ball's anchor is set at step k[r]."""

    def __init__(self, home: np.ndarray, k: list[int]):
        self._home, self.k = np.asarray(home, dtype=float), np.asarray(k)
        self.steps = np.zeros(len(k), dtype=int)
        self.tip = np.array(np.broadcast_to(self._home, (len(k), 3)), dtype=float)

    def home(self, n: int) -> np.ndarray:
        return self.tip[:n].copy()

    def move(self, idx, target):
        go = self.steps[idx] < self.k[idx]
        self.tip[idx[go]] += [0.0, 0.0, 0.003]  # out of the 2 mm ball at every step
        self.steps[idx] += 1
        return self.tip[idx].copy()


@pytest.mark.parametrize("config", [config_from_dict({"trial": {"stuck_nominal_radius": 1.0}}),
                                    config_from_dict({"trial": {"stuck_nominal_radius": 1.0}})
                                    .for_experiment()], ids=["trial W", "experimenter's W"])
def test_every_stall_window_is_exactly_round_w_rate_steps(config):
    t = config.trial
    window = round(t.stuck_window * t.rate_hz)
    k = list(range(1, 161))  # anchors at steps 1 .. 160
    specs = [ApproachSpec(_plan(tau=0.0, wrong=None), human_only, Estimates(0.05, 0.0), "p")
             for _ in k]
    outs = Engine(config, specs, FreezeAfter(np.zeros(3), k)).run()
    dt = config.dt
    # the float rule "t - t_anchor >= W" is one step late for some of these anchors
    assert any((a + window) * dt - a * dt < t.stuck_window for a in k)
    for a, out in zip(k, outs, strict=True):
        assert out.outcome == "stuck"
        anchor = round(out.last_progress_t * t.rate_hz)
        assert anchor == a
        assert out.n_steps - 1 - anchor == window, (a, out)


def test_the_time_limit_is_a_whole_number_of_steps():
    # 3.7 s at 30 Hz is 111 steps, but 111 * (1 / 30) < 3.7 in floats
    cfg = config_from_dict({"trial": {"rate_hz": 30.0, "time_limit": 3.7},
                            "metrics": {"zero_speed": 1.0}})  # never pushing: no stall
    assert 111 * cfg.dt < cfg.trial.time_limit
    out, _ = _run(cfg, _plan(tau=0.0, wrong=None), human_only, Frozen(np.zeros(3)))
    assert out.outcome == "timeout" and out.n_steps - 1 == round(3.7 * 30) == 111
