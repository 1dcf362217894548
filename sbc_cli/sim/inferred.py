"""`--intent-model inferred`: the nominal target from eye-hand inference (docs/model.md §3).

Instead of the paper's injected wrong-target period, the robot runs the
`IntentTracker` of `sbc_cli.model.intent` on synthesized gaze and on the
tool-tip trajectory so far. The intent level keeps its meaning as a
duration: for the first tau seconds the synthesized gaze glances at the
set's wrong bolt (the distractor), after which it fixates the true bolt
with occasional wandering. Whether and how long the robot then believes in
the wrong bolt is up to the inference. The gaze stream is drawn from
(seed, gaze, condition, set, bolt), the same for every policy of a set.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import Config
from sbc_cli.model.intent import IntentTracker, synthesize_gaze
from sbc_cli.sim.approach import ApproachPlan
from sbc_cli.sim.design import STREAM_GAZE, Condition, stream

__all__ = ["InferredIntent"]


class InferredIntent:
    """IntentSource backed by the eye-hand IntentTracker."""

    def __init__(self, config: Config, bolts: NDArray[np.float64], seed: int,
                 condition: Condition, set_index: int):
        self.config = config
        self.bolts = bolts
        self.seed = seed
        self.condition = condition
        self.set_index = set_index
        self._gaze: NDArray[np.float64] | None = None
        self._tracker: IntentTracker | None = None
        self._rate = config.trial.rate_hz

    def start(self, plan: ApproachPlan) -> None:
        dt = 1.0 / self._rate
        n = int(self.config.trial.time_limit * self._rate) + 2
        rng = stream(self.seed, STREAM_GAZE, self.condition.intent_level,
                     self.condition.autonomy_level, self.set_index, plan.bolt)
        distractor = plan.wrong_id if plan.tau > 0 else None
        self._gaze = synthesize_gaze(rng, plan.bolts, plan.bolt, n, dt,
                                     distractor_id=distractor, glance_s=plan.tau)
        # The robot reasons about the bolts where it perceives them.
        self._tracker = IntentTracker(plan.perceived, dt)

    def nominal(self, t: float, tip: NDArray[np.float64]) -> int:
        assert self._gaze is not None and self._tracker is not None, "start() first"
        i = min(int(round(t * self._rate)), len(self._gaze) - 1)
        return int(self._tracker.update(tip, self._gaze[i]))
