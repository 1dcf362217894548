"""Plausibility of a log's units and frames: warnings, never silent wrong numbers.

A mapping that declares the wrong units (a tip in mm read as m, a stylus
velocity in mm/s read as m/s) or a frame copied from another set-up gives
numbers that look fine and are wrong. `plausibility_warnings` looks at one
`Session` in the robot base frame and returns one line per implausible
finding, with the ranges of the config's `[plausibility]` section:

- a position (tip, targets) farther from the base origin than `max_position_m`;
- an input speed above `max_speed_m_s`, or a 95th-percentile speed below
  `min_speed_m_s` (an input that never really moves);
- a tip that never comes within `near_target_m` of any target;
- where the human dominates, a mean cosine between the command the human
  input predicts and the tip's own motion below `min_direction_cos`, or
  their speeds more than `max_speed_ratio` apart. With alpha and the robot
  input logged, the predicted command is the blend (1 - alpha) x + alpha y
  and the human dominates where |(1 - alpha) x| >= 2 |alpha y|; with alpha
  only, it is x where alpha <= 0.5; with neither, x at every step.

Pure numpy on the session's arrays; this module must not read files or print.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import PlausibilityConfig
from sbc_cli.logs.reader import Session, segment_steps

__all__ = ["plausibility_warnings", "tip_motion"]

MIN_STEPS = 5
"""Fewest usable steps for the direction and speed-ratio checks."""

_HINT_UNITS = "check its units in the mapping"
_HINT_FRAME = "check the frame (rotation) and units of human_input in the mapping"


def _norm(v: NDArray[np.float64]) -> NDArray[np.float64]:
    result: NDArray[np.float64] = np.sqrt(np.einsum("ij,ij->i", v, v))
    return result


def tip_motion(session: Session) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Tip velocity between successive steps (m/s) and which steps have one.

    The difference from a step to the next inside one approach (or one
    target segment); the last step of each, and steps whose clock does not
    advance, have none.
    """
    n = session.n_steps
    vel = np.zeros((n, 3))
    ok = np.zeros(n, dtype=bool)
    if n < 2:
        return vel, ok
    seg = segment_steps(session.segment, session.true, session.has_events,
                        session.target_change_tol)
    dt = np.diff(session.t)
    same = (seg[1:] == seg[:-1]) & (seg[:-1] >= 0) & (dt > 0)
    vel[:-1][same] = np.diff(session.tip, axis=0)[same] / dt[same][:, None]
    ok[:-1] = same
    return vel, ok


def _positions(session: Session, cfg: PlausibilityConfig) -> list[str]:
    out = []
    for name, arr in (("tip", session.tip), ("true target", session.true),
                      ("nominal target", session.nominal)):
        finite = arr[np.isfinite(arr).all(axis=1)]
        if not len(finite):
            continue
        far = float(_norm(finite).max())
        if far > cfg.max_position_m:
            out.append(f"{name} positions reach {far:.4g} m from the base origin (plausible: "
                       f"<= {cfg.max_position_m:g} m); {_HINT_UNITS}")
    return out


def _speeds(session: Session, cfg: PlausibilityConfig) -> list[str]:
    out = []
    for name, arr in (("human input", session.x), ("robot input", session.y),
                      ("command", session.m)):
        finite = arr[np.isfinite(arr).all(axis=1)]
        if not len(finite):
            continue
        speed = _norm(finite)
        top, p95 = float(speed.max()), float(np.percentile(speed, 95))
        if top > cfg.max_speed_m_s:
            out.append(f"{name} speeds reach {top:.4g} m/s (plausible: <= "
                       f"{cfg.max_speed_m_s:g} m/s); {_HINT_UNITS}")
        elif 0 < p95 < cfg.min_speed_m_s:
            out.append(f"{name} barely moves: 95 % of its speeds are below {p95:.3g} m/s "
                       f"(plausible: >= {cfg.min_speed_m_s:g} m/s); {_HINT_UNITS}")
    return out


def _near_target(session: Session, cfg: PlausibilityConfig) -> list[str]:
    targets = [a for a in (session.true, session.nominal) if np.isfinite(a).all(axis=1).any()]
    if not targets or not session.n_steps:
        return []
    best = np.inf
    for arr in targets:
        d = _norm(arr - session.tip)
        d = d[np.isfinite(d)]
        if len(d):
            best = min(best, float(d.min()))
    if best > cfg.near_target_m:
        return [f"the tip never comes within {cfg.near_target_m:g} m of a target (closest "
                f"{best:.4g} m); check the units and frames of tip and true_target"]
    return []


def _direction(session: Session, cfg: PlausibilityConfig, tol: float) -> list[str]:
    if not np.isfinite(session.x).all():
        return []
    vel, ok = tip_motion(session)
    cmd, alpha = session.x, session.alpha
    has_alpha = bool(np.isfinite(alpha).all())
    if has_alpha and np.isfinite(session.y).all():
        # The human input's frame and units predict the blended command
        # (1 - alpha) x + alpha y (FSA2); where the human's share dominates it,
        # the tip follows it. (Against x alone, a robot input that opposes the
        # human at alpha near 0.5 looked like a wrong frame.)
        a = alpha[:, None]
        human, robot = (1.0 - a) * session.x, a * session.y
        cmd = human + robot
        dominant = _norm(human) >= 2.0 * _norm(robot)
    elif has_alpha:
        dominant = alpha <= 0.5
    else:
        dominant = np.ones(session.n_steps, dtype=bool)
    v_n, x_n = _norm(vel), _norm(cmd)
    use = ok & (v_n > tol) & (x_n > tol)
    if int((use & dominant).sum()) >= MIN_STEPS:
        use = use & dominant
    if int(use.sum()) < MIN_STEPS:
        return []
    cos = np.einsum("ij,ij->i", vel[use], cmd[use]) / (v_n[use] * x_n[use])
    mean = float(np.mean(cos))
    out = []
    if mean < cfg.min_direction_cos:
        out.append(f"the tip moves against or across the human input (mean cosine "
                   f"{mean:.2f} over {int(use.sum())} human-led steps; plausible: >= "
                   f"{cfg.min_direction_cos:g}); {_HINT_FRAME}")
    ratio = float(np.median(v_n[use]) / np.median(x_n[use]))
    if not 1.0 / cfg.max_speed_ratio <= ratio <= cfg.max_speed_ratio:
        out.append(f"the tip moves {ratio:.3g} times as fast as the human input over "
                   f"{int(use.sum())} human-led steps (plausible: within a factor "
                   f"{cfg.max_speed_ratio:g}); {_HINT_FRAME}")
    return out


def plausibility_warnings(session: Session, cfg: PlausibilityConfig, tol: float
                          ) -> list[str]:
    """One line per implausible unit or frame in a session (empty when all is plausible).

    Args:
        session: the log in the base frame (unmapped quantities are NaN).
        cfg: the ranges.
        tol: the metrics' zero tolerance (m/s); slower vectors do not count as motion.
    """
    return [*_positions(session, cfg), *_speeds(session, cfg), *_near_target(session, cfg),
            *_direction(session, cfg, tol)]
