"""The experimental design of docs/model.md §4: conditions, sets, random streams, draws.

Every random number of a sweep comes from a stream derived from
(seed, stream kind, intent level, autonomy level, set) with numpy's
SeedSequence, so any subset of a sweep, on any number of workers, draws the
same numbers as the full sweep. This module owns those draws and nothing
else: no scene, no files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import Config
from sbc_cli.sim.approach import ApproachPlan

__all__ = ["Condition", "SetDraw", "stream", "draw_set", "draw_theta", "set_thetas",
           "all_conditions", "STREAM_SET",
           "STREAM_CALIBRATION", "STREAM_GAZE", "nearest_bolts", "STREAM_EXPERIMENT",
           "STREAM_ORDER", "STREAM_RESAMPLE"]

STREAM_SET = 1
STREAM_CALIBRATION = 2
STREAM_GAZE = 3
STREAM_EXPERIMENT = 4  # an experiment condition's draws (sbc_cli.teleop.protocol)
STREAM_ORDER = 5  # a participant's trial order (sbc_cli.teleop.protocol)
STREAM_RESAMPLE = 6  # a resample of a run's sets (sbc_cli.check.resample)


@dataclass(frozen=True, order=True)
class Condition:
    """One of the 36 uncertainty combinations, by level index."""

    intent_level: int
    autonomy_level: int

    def tau(self, config: Config) -> float:
        return config.trial.intent_levels_s[self.intent_level]

    def offset(self, config: Config) -> float:
        return config.trial.autonomy_levels_m[self.autonomy_level]

    @property
    def label(self) -> str:
        return f"i{self.intent_level}_a{self.autonomy_level}"


def all_conditions(config: Config) -> list[Condition]:
    """Every (intent, autonomy) level pair, intent-major."""
    return [Condition(i, a) for i in range(len(config.trial.intent_levels_s))
            for a in range(len(config.trial.autonomy_levels_m))]


def stream(seed: int, kind: int, *key: int) -> np.random.Generator:
    """An independent Generator for (seed, kind, *key)."""
    seq = np.random.SeedSequence(seed, spawn_key=(kind, *key))
    return np.random.Generator(np.random.PCG64(seq))


@dataclass(frozen=True)
class SetDraw:
    """The initial condition of one set, shared by all its policies."""

    Theta: float  # rad
    plans: tuple[ApproachPlan, ...]


def _unit_vectors(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    v = rng.standard_normal((n, 3))
    result: NDArray[np.float64] = v / np.linalg.norm(v, axis=1, keepdims=True)
    return result


NEAREST_TOLERANCE = 0.01
"""m: the "nearest" wrong bolts are those within this of the nearest other bolt's distance."""


def nearest_bolts(bolts: NDArray[np.float64], b: int) -> list[int]:
    """The other bolts nearest to bolt b (within NEAREST_TOLERANCE of the nearest), by index."""
    dist = np.sqrt(((bolts - bolts[b]) ** 2).sum(axis=1))
    dist[b] = np.inf
    return [int(j) for j in np.flatnonzero(dist <= dist.min() + NEAREST_TOLERANCE)]


def draw_theta(rng: np.random.Generator, config: Config) -> float:
    """A set's initial human angle Theta (rad), the first draw of its stream."""
    h = config.human
    return math.radians(float(rng.normal(h.mu_theta_deg, h.sigma_theta_deg)))


def set_thetas(config: Config, seed: int, sets: int, conditions: list[Condition]
               ) -> NDArray[np.float64]:
    """Theta of every set of the given conditions of a sweep with this seed (the draws
    `draw_set` makes, without the rest of the set)."""
    return np.array([draw_theta(stream(seed, STREAM_SET, c.intent_level, c.autonomy_level, s),
                                config) for c in conditions for s in range(sets)])


def draw_set(rng: np.random.Generator, config: Config, bolts: NDArray[np.float64], tau: float,
             offset: float) -> SetDraw:
    """Draw Theta, the autonomy offsets, wrong targets and path planes of one set.

    The draws are made in a fixed order and count whatever the levels, so a
    stream always yields its numbers in the same roles.
    """
    k = len(bolts)
    Theta = draw_theta(rng, config)
    directions = _unit_vectors(rng, k)
    perceived = bolts + offset * directions
    wrong_pick = rng.integers(0, k - 1, size=k)
    axis_hints = _unit_vectors(rng, k)
    near = config.trial.wrong_bolt == "nearest"
    # drawn last, and only for "nearest", so "any" keeps every earlier stream
    near_pick = rng.random(k) if near else None
    plans = []
    for b in range(k):
        if near_pick is not None:
            cands = nearest_bolts(bolts, b)
            wrong: int | None = cands[min(int(near_pick[b] * len(cands)), len(cands) - 1)]
        else:
            wrong = [j for j in range(k) if j != b][int(wrong_pick[b])]
        if tau <= 0:
            wrong = None
        plans.append(ApproachPlan(bolt=b, bolts=bolts, perceived=perceived, wrong_id=wrong,
                                  tau=tau, Theta=Theta, axis_hint=axis_hints[b]))
    return SetDraw(Theta=Theta, plans=tuple(plans))
