"""The calibration run that gives the policies their sigma_n and sigma_a (docs/model.md §2).

The paper: "the variance is known by evaluating a modality's historic
inference performance, which is mean of squared deviations from the inferred
targets to the true targets". We read that literally. For each intent level
a calibration run of unassisted (alpha = 0) approaches, with the level's
intent uncertainty and its own random stream, records at every step the
distance between the bolt the robot infers and the true bolt; sigma_n^2 is
the mean of its square over all steps and approaches. For each autonomy
level sigma_a^2 is the mean squared distance between the perceived and the
true bolt positions over the calibration draws. With the "per-axis" reading
both are divided by 3. `experiment_estimates` runs the same calibration at the
levels of the experiment conditions (`[experiment]`), for the live protocol
and the synthetic participant alike. Nothing here looks at a policy's results.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import Config
from sbc_cli.model.policies import Estimates
from sbc_cli.sim.approach import InjectedIntent
from sbc_cli.sim.design import STREAM_CALIBRATION, Condition, draw_set, stream
from sbc_cli.sim.engine import ApproachSpec, PointKinematics, StepBatch, run_batch

__all__ = ["Calibration", "calibrate", "experiment_estimates", "unassisted"]


def unassisted(d: NDArray[np.float64], est: Estimates, model: Any) -> NDArray[np.float64]:
    """alpha = 0: the human alone, for calibration."""
    return np.zeros_like(d)


@dataclass(frozen=True)
class Calibration:
    """Measured uncertainty estimates per level, standard deviations in metres."""

    reading: str
    sigma_n: tuple[float, ...]
    sigma_a: tuple[float, ...]
    sets: int

    def estimates(self, condition: Condition) -> Estimates:
        return Estimates(sigma_n=self.sigma_n[condition.intent_level],
                         sigma_a=self.sigma_a[condition.autonomy_level])

    def to_dict(self) -> dict[str, Any]:
        return {"reading": self.reading, "sigma_n": list(self.sigma_n),
                "sigma_a": list(self.sigma_a), "sets": self.sets}


def calibrate(config: Config, bolts: NDArray[np.float64], home_tip: NDArray[np.float64],
              seed: int, intent_factory: Any = None) -> Calibration:
    """Measure sigma_n per intent level and sigma_a per autonomy level.

    Args:
        config: the sweep's config (estimate.calibration_sets, estimate.reading).
        bolts: (K, 3) bolt heads; home_tip: the tool tip at the home pose.
        seed: the sweep seed; the calibration uses its own streams.
        intent_factory: callable (condition, set) -> IntentSource; default the
            paper's injected wrong-target period.
    """
    est = config.estimate
    n_sets = est.calibration_sets
    cseed = seed + est.calibration_seed_offset
    divisor = 3.0 if est.reading == "per-axis" else 1.0
    # The estimates do not matter for alpha = 0; sigma_n = D gives a = 1 for any E.
    zero = Estimates(sigma_n=config.model.D, sigma_a=0.0)
    sigma_n = []
    for il, tau in enumerate(config.trial.intent_levels_s):
        specs = []
        for s in range(n_sets):
            # common random numbers: every intent level draws the same sets, so
            # only tau differs between levels (an own stream per level made
            # sigma_n follow which wrong bolts were drawn: L5 fell below L4)
            draw = draw_set(stream(cseed, STREAM_CALIBRATION, 0, 0, s), config, bolts, tau, 0.0)
            for plan in draw.plans:
                intent = None if intent_factory is None else intent_factory(Condition(il, 0), s)
                if isinstance(intent, InjectedIntent):
                    intent = None  # the engine's own vectorised wrong-target period
                specs.append(ApproachSpec(plan, unassisted, zero, "unassisted", intent))
        true_id = np.array([sp.plan.bolt for sp in specs])
        acc = [0.0, 0]

        def sink(rec: StepBatch, true_id: np.ndarray = true_id, acc: list = acc) -> None:
            acc[0] += float(np.sum((bolts[rec.nominal_id] - bolts[true_id[rec.idx]]) ** 2))
            acc[1] += len(rec.idx)

        run_batch(config, specs, PointKinematics(home_tip), sink)
        sigma_n.append(math.sqrt(acc[0] / max(acc[1], 1) / divisor))
    sigma_a = []
    for al, offset in enumerate(config.trial.autonomy_levels_m):
        sq = []
        for s in range(n_sets):
            draw = draw_set(stream(cseed, STREAM_CALIBRATION, 0, al, s), config, bolts, 0.0, offset)
            perceived = draw.plans[0].perceived
            sq.extend(np.sum((perceived - bolts) ** 2, axis=1).tolist())
        sigma_a.append(math.sqrt(float(np.mean(sq)) / divisor))
    for value in sigma_n:
        config.check_sigma_n(value)
    return Calibration(reading=est.reading, sigma_n=tuple(sigma_n), sigma_a=tuple(sigma_a),
                       sets=n_sets)


def experiment_estimates(config: Config, bolts: NDArray[np.float64], home_tip: NDArray[np.float64],
                         seed: int) -> tuple[dict[str, Estimates], Calibration]:
    """sigma_n and sigma_a of each `[experiment]` condition, by condition label.

    The calibration run above at the conditions' own levels (their distinct
    wrong-target periods and autonomy offsets), from `home_tip` to `bolts`.
    """
    ex = config.experiment
    taus = sorted(set(ex.condition_intent_s))
    offsets = sorted(set(ex.condition_autonomy_m))
    cal_cfg = dataclasses.replace(config, trial=dataclasses.replace(
        config.trial, intent_levels_s=tuple(taus), autonomy_levels_m=tuple(offsets)))
    cal = calibrate(cal_cfg, bolts, home_tip, seed)
    est = {c: Estimates(sigma_n=cal.sigma_n[taus.index(t)], sigma_a=cal.sigma_a[offsets.index(o)])
           for c, t, o in zip(ex.conditions, ex.condition_intent_s, ex.condition_autonomy_m,
                              strict=True)}
    return est, cal
