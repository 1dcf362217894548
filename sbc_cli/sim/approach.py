"""One approach to one bolt: the 20 Hz shared-control loop of SPEC §4.

The loop reads the tip, builds the human and robot inputs, asks the policy
for alpha, blends, records the step, checks the outcome and commands the
tip. It talks to the world through a `Mover` (the PyBullet MICO scene, or
`PointMover` for the 2D illustration and the calibration run) and to the
log through a `StepSink`; it owns no randomness (the plan carries every
draw) and no file I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.special import erfinv

from sbc_cli.config import Config
from sbc_cli.model.policies import BUILTIN_POLICIES, Estimates, Policy, evaluate_policy
from sbc_cli.sim.inputs import human_input, robot_input

__all__ = [
    "Mover",
    "PointMover",
    "IntentSource",
    "InjectedIntent",
    "ApproachPlan",
    "ApproachResult",
    "StepSink",
    "run_approach",
]

Vec = NDArray[np.float64]


class Mover(Protocol):
    """What the loop needs from a robot: a reset and a tip-position step."""

    def reset_home(self) -> Vec: ...

    def move_tip_to(self, target: Vec) -> Vec: ...


class PointMover:
    """An ideal tip that goes exactly where it is commanded (no arm)."""

    def __init__(self, home: Vec):
        self.home = np.asarray(home, dtype=float).copy()
        self.tip = self.home.copy()

    def reset_home(self) -> Vec:
        self.tip = self.home.copy()
        return self.tip.copy()

    def move_tip_to(self, target: Vec) -> Vec:
        self.tip = np.asarray(target, dtype=float).copy()
        return self.tip.copy()


class IntentSource(Protocol):
    """Which bolt the robot believes in at time t with the tip at `tip`."""

    def start(self, plan: ApproachPlan) -> None: ...

    def nominal(self, t: float, tip: Vec) -> int: ...


class InjectedIntent:
    """The paper's intent uncertainty: a wrong bolt for the first tau seconds."""

    def __init__(self) -> None:
        self._plan: ApproachPlan | None = None

    def start(self, plan: ApproachPlan) -> None:
        self._plan = plan

    def nominal(self, t: float, tip: Vec) -> int:
        plan = self._plan
        assert plan is not None, "start() first"
        if plan.wrong_id is not None and t < plan.tau:
            return plan.wrong_id
        return plan.bolt


@dataclass(frozen=True)
class ApproachPlan:
    """Everything random about one approach, drawn once per set."""

    bolt: int
    bolts: Vec  # (K, 3) true bolt-head positions
    perceived: Vec  # (K, 3) the robot's perceived positions (true + autonomy offset)
    wrong_id: int | None  # bolt believed during the wrong-target period
    tau: float  # wrong-target period, s
    Theta: float  # initial human offset angle, rad
    axis_hint: Vec  # fixes the plane the human's path curves in

    @property
    def true(self) -> Vec:
        return self.bolts[self.bolt]


@dataclass
class ApproachResult:
    """Outcome of one approach, plus its steps when kept."""

    bolt: int
    outcome: str  # success | stuck | timeout
    duration: float  # t of the last step, s
    n_steps: int
    steps: dict[str, Any] = field(default_factory=dict)


StepSink = Callable[..., None]
"""Called as sink(i, t, tip, x, y, m, alpha, conf_in, conf_au, nominal_id, nominal)."""


def run_approach(mover: Mover, plan: ApproachPlan, policy: Policy, estimates: Estimates,
                 config: Config, intent: IntentSource, approach_index: int = 0,
                 sink: StepSink | None = None, keep_steps: bool = False,
                 policy_name: str = "policy", on_nominal_change: Any = None) -> ApproachResult:
    """Run one approach from the home pose until success, stuck or timeout."""
    cfg_t, model, speed = config.trial, config.model, config.human.speed
    rate, dt = cfg_t.rate_hz, 1.0 / cfg_t.rate_hz
    D, E, gamma = model.D, model.E, model.gamma
    config.check_sigma_n(estimates.sigma_n)
    a_in = 1.0 - (estimates.sigma_n - D) ** 2 / E
    k_au = float(erfinv(gamma))
    true = plan.true
    intent.start(plan)
    tip = mover.reset_home()
    best = math.dist(tip, true)
    last_progress_t = 0.0
    kept: dict[str, list[Any]] = {k: [] for k in ("t", "tip", "x", "y", "m", "alpha", "nominal_id",
                                                  "nominal", "conf_in", "conf_au")}
    prev_nid = -1
    builtin = next((n for n, f in BUILTIN_POLICIES.items() if f is policy), None)
    i = 0
    while True:
        t = i * dt
        nid = intent.nominal(t, tip)
        npos = plan.perceived[nid]
        if on_nominal_change is not None and nid != prev_nid:
            on_nominal_change(i, nid)
        prev_nid = nid
        x = human_input(tip, true, plan.Theta, D, speed, plan.axis_hint)
        y = robot_input(tip, npos, speed, rate)
        d = math.dist(tip, npos)
        # The two confidences are logged for every policy (SPEC §1 closed forms).
        ci = math.erf((1.0 - d / D) / a_in) if d <= D else 0.0
        if d > D:
            ca = 0.0
        elif estimates.sigma_a > 0:
            ca = math.erf(d * k_au / estimates.sigma_a)
        else:
            ca = 1.0 if d > 0 else 0.0
        # The built-in policies are the closed forms just computed (a test
        # checks they equal sbc_cli.model.policies); others are called.
        if builtin == "positive":
            alpha = ci
        elif builtin == "negative":
            alpha = ca
        elif builtin == "bell":
            alpha = ci * ca
        else:
            alpha = float(evaluate_policy(policy, d, estimates, model, policy_name))
        m = (1.0 - alpha) * x + alpha * y
        if sink is not None:
            sink(i, t, tip, x, y, m, alpha, ci, ca, nid, npos)
        if keep_steps:
            for key, val in (("t", t), ("tip", tip), ("x", x), ("y", y), ("m", m),
                             ("alpha", alpha), ("nominal_id", nid), ("nominal", npos),
                             ("conf_in", ci), ("conf_au", ca)):
                kept[key].append(val)
        b = math.dist(tip, true)
        outcome = None
        if b <= cfg_t.success_radius:
            outcome = "success"
        elif b < best - cfg_t.stuck_progress:
            best, last_progress_t = b, t
        elif t - last_progress_t >= cfg_t.stuck_window:
            outcome = "stuck"
        if outcome is None and t >= cfg_t.time_limit:
            outcome = "timeout"
        if outcome is not None:
            steps = {k: np.asarray(v) for k, v in kept.items()} if keep_steps else {}
            return ApproachResult(plan.bolt, outcome, t, i + 1, steps)
        tip = mover.move_tip_to(tip + m * dt)
        i += 1
