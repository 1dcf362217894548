"""One shared-control step of a live session, with the human input from a device.

The participant's axes become a velocity in the camera's X-Y plane
(`human_command`, the paper's experiment: depth left free), and
`SharedControl` steps the sweep's own loop, `sbc_cli.sim.engine.Engine`, as
a batch of one with that human input: the injected wrong-target period, the
robot input of SS3 capped by the human input's magnitude (the paper's
experiment: "the smaller value of the human input or the distance to the
nominal target"), the policy, the blend and the outcome rules are the
engine's. The synthetic participant of the sample experiment
(`sbc_cli.teleop.participant`) steps the same `SharedControl` with its
modelled input on ideal kinematics. It holds no device, window or file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import Config
from sbc_cli.model.policies import Estimates, Policy
from sbc_cli.sim.approach import ApproachPlan
from sbc_cli.sim.engine import ApproachSpec, Engine, Kinematics, MoverKinematics, Outcome, StepBatch

__all__ = ["CameraFrame", "SharedControl", "human_command"]

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class CameraFrame:
    """The camera's axes in the robot base frame: X right, Y up, and the view direction."""

    x: Vec
    y: Vec
    forward: Vec

    @classmethod
    def from_view(cls, view: list[float]) -> CameraFrame:
        """From an OpenGL view matrix in pybullet's column-major 16-list (float32 there)."""
        m = np.asarray(view, dtype=float).reshape(4, 4).T  # rows of the world-to-camera map
        x, y, back = (m[k, :3] / np.linalg.norm(m[k, :3]) for k in range(3))
        return cls(x=x, y=y, forward=-back)


def human_command(axes: tuple[float, float], camera: CameraFrame, tip: Vec, true: Vec,
                  speed: float, depth: str, rate_hz: float) -> Vec:
    """The participant's velocity x_t (m/s): the axes in the camera plane, depth per `depth`.

    "follow": the part along the view direction closes the depth gap to the
    true bolt at up to `speed`, whatever the axes (never overshooting in one
    step): depth is handled on the participant's behalf, who steers only in
    the image plane; "none": no depth part.
    """
    plane = speed * (axes[0] * camera.x + axes[1] * camera.y)
    if depth == "none":
        return plane
    gap = float((true - tip) @ camera.forward)
    return plane + max(-speed, min(speed, gap * rate_hz)) * camera.forward


class SharedControl:
    """The engine's robot side of one approach at a time, stepped with the participant's input.

    Args:
        config: the validated config.
        policy, policy_name, estimates: as for a sweep's approach.
        robot: the arm, a scalar mover (`reset_home()`, `move_tip_to()`, e.g. a
            `MicoScene`) or the engine's `Kinematics` of one arm (e.g. `PointKinematics`).
    """

    def __init__(self, config: Config, policy: Policy, policy_name: str, estimates: Estimates,
                 robot: object):
        config.check_sigma_n(estimates.sigma_n)
        self.config, self.policy, self.name, self.est = config, policy, policy_name, estimates
        self.kinematics: Kinematics = robot if hasattr(robot, "move") else \
            MoverKinematics([robot])  # type: ignore[assignment]
        self._engine: Engine | None = None

    def start(self, plan: ApproachPlan) -> Vec:
        """Begin an approach from the home pose; returns the tip."""
        self._engine = Engine(self.config, [ApproachSpec(plan, self.policy, self.est, self.name)],
                              self.kinematics)
        return self.tip

    @property
    def tip(self) -> Vec:
        assert self._engine is not None, "start() first"
        return np.asarray(self._engine.tip[0], dtype=float)

    @property
    def outcome(self) -> Outcome | None:
        """How the approach ended (the engine's record), None while it runs."""
        assert self._engine is not None, "start() first"
        return self._engine.outcomes[0]

    @property
    def still_since(self) -> float:
        """t (s) at which the engine's current stuck window began (docs/world.md).

        Under the "stall" rule: when the tip last left its stall ball or the
        human last stopped pushing; under "progress": the last progress.
        """
        assert self._engine is not None, "start() first"
        return float(self._engine.last_progress[0])

    def step(self, x: Vec) -> tuple[StepBatch, str | None]:
        """One control step with the human input x (m/s); the step and the outcome if it ended."""
        eng = self._engine
        assert eng is not None and not eng.done, "start() first"
        speed = np.array([math.sqrt(float(x @ x))])
        rec = eng.step(human=np.asarray(x, dtype=float)[None, :], robot_speed=speed)
        out = eng.outcomes[0]
        return rec, (out.outcome if rec.ended.size and out is not None else None)
