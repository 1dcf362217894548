"""One approach to one bolt: its plan, intent sources, movers and `run_approach`.

The 20 Hz shared-control loop itself is `sbc_cli.sim.engine.Engine`, which
steps any number of approaches in lockstep; `run_approach` runs one approach
through it (a batch of one) and keeps its steps when asked. This module
holds the per-approach types the engine consumes: the `ApproachPlan` (every
draw of one approach), `IntentSource` and the paper's `InjectedIntent`, and
the scalar `Mover` protocol (the PyBullet MICO scene, or `PointMover`). It
owns no randomness and no file I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import Config
from sbc_cli.model.policies import Estimates, Policy

__all__ = [
    "Mover",
    "PointMover",
    "IntentSource",
    "InjectedIntent",
    "ApproachPlan",
    "ApproachResult",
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
        result: Vec = self.bolts[self.bolt]
        return result


@dataclass
class ApproachResult:
    """Outcome of one approach, plus its steps when kept."""

    bolt: int
    outcome: str  # success | stuck | timeout
    duration: float  # t of the last step, s
    n_steps: int
    steps: dict[str, Any] = field(default_factory=dict)


def run_approach(mover: Mover, plan: ApproachPlan, policy: Policy, estimates: Estimates,
                 config: Config, intent: IntentSource | None = None, keep_steps: bool = False,
                 policy_name: str = "policy") -> ApproachResult:
    """Run one approach from the home pose until success, stuck or timeout (the engine's loop)."""
    from sbc_cli.sim.engine import ApproachSpec, Engine, MoverKinematics, StepBatch

    source = None if intent is None or isinstance(intent, InjectedIntent) else intent
    spec = ApproachSpec(plan, policy, estimates, policy_name, source)
    kept: dict[str, list[Any]] = {k: [] for k in _KEPT}

    def sink(rec: StepBatch) -> None:
        for key in _KEPT:
            kept[key].append(rec.t if key == "t" else getattr(rec, key)[0])

    out = Engine(config, [spec], MoverKinematics([mover])).run(sink if keep_steps else None)[0]
    steps = {k: np.asarray(v) for k, v in kept.items()} if keep_steps else {}
    return ApproachResult(plan.bolt, out.outcome, out.duration, out.n_steps, steps)


_KEPT = ("t", "tip", "x", "y", "m", "alpha", "nominal_id", "nominal", "conf_in", "conf_au")
