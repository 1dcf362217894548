"""The Discussion's mini 2D policy illustration (paper Fig. 15, docs/model.md §4).

The end effector starts at the origin, the true target is 200 mm away on
+Y, and only autonomy uncertainty is present: the robot perceives the
target offset by a moderate amount (by default the L2 offset, 4 cm) in the
direction, nearly perpendicular to the approach on the +X side, that puts
the perceived target at distance D from the start: the start is at the edge
of shared control, where the paper's positive and bell-shaped policies give
alpha = 0 and its negative policy nearly full authority (docs/world.md).
The human's path curves in the plane with the mean initial angle
Theta = mu_theta. Every policy runs through the
same approach loop as the 3D sweep, with an ideal point tip instead of the
arm. This module returns data; the report draws it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import Config
from sbc_cli.metrics.measures import step_measures
from sbc_cli.model.policies import Estimates, resolve_policy
from sbc_cli.sim.approach import ApproachPlan
from sbc_cli.sim.engine import ApproachSpec, Engine, PointKinematics, StepBatch

__all__ = ["IllustrationRun", "Illustration", "run_illustration", "edge_direction"]


@dataclass
class IllustrationRun:
    """One policy's approach in the 2D illustration."""

    policy: str
    outcome: str
    duration: float
    steps: dict[str, NDArray[Any]]
    H: NDArray[np.float64]
    F: NDArray[np.float64]

    @property
    def completion_time(self) -> float:
        return self.duration if self.outcome == "success" else math.nan

    def index_at_distance(self, distance: float) -> int:
        """First step whose tip is within `distance` of the true target (0 = start)."""
        if distance <= 0:
            return 0
        b = np.linalg.norm(self.steps["tip"] - self.target, axis=1)
        hits = np.nonzero(b <= distance)[0]
        return int(hits[0]) if len(hits) else len(b) - 1

    target: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    last_progress_t: float = math.nan
    """The end event's `last_progress_t`: under the stall rule the t of the anchor step,
    after which a stuck run's final stall window runs (docs/log-format.md)."""

    def final_window(self, rate_hz: float, window_steps: int) -> slice:
        """The steps of the engine's final stuck window: those after the end event's anchor
        step; without one (a run built by hand), the last `window_steps` steps, which is
        where a stuck run's anchor lies."""
        if math.isfinite(self.last_progress_t):
            return slice(int(round(self.last_progress_t * rate_hz)) + 1, len(self.F))
        return slice(max(0, len(self.F) - window_steps), len(self.F))


@dataclass
class Illustration:
    """All policies of the illustration and its set-up."""

    target: NDArray[np.float64]
    nominal: NDArray[np.float64]
    offset: float
    Theta_deg: float
    estimates: Estimates
    runs: dict[str, IllustrationRun]


def edge_direction(distance: float, offset: float, D: float) -> tuple[float, float]:
    """Unit (x, y) offset direction putting the perceived target D from the start.

    The true target is `distance` along +Y; the perceived one is `offset`
    from it at angle phi below +X, with |perceived|^2 = offset^2 +
    distance^2 - 2 distance offset sin(phi) = D^2. When no phi gives D
    exactly, the clamped one gives the nearest distance.
    """
    if offset <= 0:
        return (1.0, 0.0)
    s = (offset**2 + distance**2 - D**2) / (2.0 * distance * offset)
    phi = math.asin(max(-1.0, min(1.0, s)))
    return (math.cos(phi), -math.sin(phi))


def run_illustration(config: Config, policies: tuple[str, ...] = ("positive", "negative", "bell"),
                     offset: float | None = None, direction: tuple[float, float] | None = None,
                     distance: float = 0.200) -> Illustration:
    """Run the 2D illustration for each policy (Fig. 15a-d).

    `direction` (x, y) overrides the offset's direction; by default it is
    `edge_direction(distance, offset, D)`.
    """
    if offset is None:
        offset = config.trial.autonomy_levels_m[min(2, len(config.trial.autonomy_levels_m) - 1)]
    D = config.model.D
    target = np.array([0.0, distance, 0.0])
    if direction is None:
        direction = edge_direction(distance, offset, D)
    dvec = np.array([direction[0], direction[1], 0.0])
    dvec = dvec / np.linalg.norm(dvec)
    nominal = target + offset * dvec
    # At the edge |nominal| = D in exact arithmetic; a rounding excess of an ulp
    # would put the start outside shared control (d > D), so pull it back in.
    reach = float(np.linalg.norm(nominal))
    if D < reach <= D * (1 + 1e-12):
        nominal = nominal * np.nextafter(D / reach, 0.0)
    bolts = target[None, :]
    perceived = nominal[None, :]
    Theta = math.radians(config.human.mu_theta_deg)
    plan = ApproachPlan(bolt=0, bolts=bolts, perceived=perceived, wrong_id=None, tau=0.0,
                        Theta=Theta, axis_hint=np.array([0.0, 0.0, 1.0]))
    # The distance reading of docs/model.md §2: a fixed offset r has sigma_a^2 = r^2.
    sigma_a = offset / math.sqrt(3.0) if config.estimate.reading == "per-axis" else offset
    est = Estimates(sigma_n=0.0, sigma_a=sigma_a)
    mc = config.metrics
    specs = [ApproachSpec(plan, resolve_policy(name), est, name) for name in policies]
    fields = ("tip", "x", "y", "m", "alpha", "nominal_id", "nominal", "conf_in", "conf_au")
    kept: list[dict[str, list[Any]]] = [{k: [] for k in ("t", *fields)} for _ in policies]

    def sink(rec: StepBatch) -> None:
        for row, k in enumerate(rec.idx):
            kept[k]["t"].append(rec.t)
            for key in fields:
                kept[k][key].append(getattr(rec, key)[row])

    outcomes = Engine(config, specs, PointKinematics(np.zeros(3))).run(sink)
    runs = {}
    for k, name in enumerate(policies):
        s = {key: np.asarray(v) for key, v in kept[k].items()}
        v_ct = target[None, :] - s["tip"]
        H, F = step_measures(s["alpha"], s["x"], s["y"], s["m"], v_ct, mc.zero_speed,
                             mc.zero_distance)
        runs[name] = IllustrationRun(policy=name, outcome=outcomes[k].outcome,
                                     duration=outcomes[k].duration, steps=s, H=H, F=F,
                                     target=target,
                                     last_progress_t=outcomes[k].last_progress_t)
    return Illustration(target=target, nominal=nominal, offset=offset,
                        Theta_deg=config.human.mu_theta_deg, estimates=est, runs=runs)
