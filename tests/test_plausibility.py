"""The units-and-frames check against the blended command (recordings/plausibility.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sbc_cli.config import Config
from sbc_cli.logs.reader import Session
from sbc_cli.recordings.plausibility import plausibility_warnings


def _session(x: np.ndarray, y: np.ndarray, alpha: np.ndarray, dt: float = 0.05) -> Session:
    """A tip that follows the blend (1 - alpha) x + alpha y exactly, near a bolt."""
    n = len(alpha)
    m = (1 - alpha)[:, None] * x + alpha[:, None] * y
    tip = np.cumsum(np.vstack([[0.3, 0.0, 0.1], m[:-1] * dt]), axis=0)
    true = np.tile(tip[-1], (n, 1))
    return Session(path=Path("t.mcap"), metadata={}, t=np.arange(n) * dt, tip=tip, x=x, y=y,
                   m=m, alpha=alpha, true=true, nominal=true.copy(),
                   true_id=np.zeros(n), segment=-np.ones(n, dtype=np.int64))


def _speed_or_direction(ws: list[str]) -> list[str]:
    return [w for w in ws if "times as fast" in w or "against or across" in w]


def test_a_robot_input_opposing_the_human_near_alpha_half_is_not_a_frame_error():
    n = 80
    x = np.tile([0.035, 0.0, 0.0], (n, 1))
    y = np.tile([-0.025, 0.0, 0.0], (n, 1))  # the robot pulls back toward its own target
    alpha = np.full(n, 0.48)
    # the human's share (0.018 m/s) is under twice the robot's (0.012), so no step counts
    # as human-dominated; x alone would predict a tip 4x faster than it moves
    s = _session(x, y, alpha)
    cfg = Config()
    assert _speed_or_direction(plausibility_warnings(s, cfg.plausibility, 1e-3)) == []
    # with a weaker pull the human dominates and the blend is followed: still plausible
    s = _session(x, 0.2 * y, alpha)
    assert _speed_or_direction(plausibility_warnings(s, cfg.plausibility, 1e-3)) == []


def test_a_human_input_in_the_wrong_frame_still_warns():
    n = 80
    x = np.tile([0.035, 0.0, 0.0], (n, 1))
    y = np.tile([0.0, 0.005, 0.0], (n, 1))
    alpha = np.full(n, 0.2)
    s = _session(x, y, alpha)
    cfg = Config()
    assert _speed_or_direction(plausibility_warnings(s, cfg.plausibility, 1e-3)) == []
    rotated = s.x[:, [1, 0, 2]] * [1.0, -1.0, 1.0]  # the device frame turned by 90 degrees
    s.x = rotated
    ws = _speed_or_direction(plausibility_warnings(s, cfg.plausibility, 1e-3))
    assert ws and "against or across" in ws[0]
