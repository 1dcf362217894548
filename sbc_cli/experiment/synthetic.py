"""A synthetic participant running the paper's experiment protocol (sample data only).

SYNTHETIC: nothing here is a recording of a person. It exists so that every
experiment figure and finding of sbc can be seen and tested on data that
went through the same path as a lab's bags (ROS 2 bags, a mapping, a session
table's labels, a questionnaire CSV). docs/experiments.md describes the
model in full; in short:

- **Protocol** (the paper's Experiment Setup): conditions LL, LH, HL, HH
  (`[experiment]` of the config: wrong-target period 5 s / 10 s, autonomy
  offset 1 cm / 3 cm); each participant runs one trial per policy per
  condition (12 trials) in a randomized order; a trial approaches three of
  the six bolts in random order, each from the same start; motion only in
  the camera's X-Y plane (taken as the base frame's horizontal plane, the
  bolt heads projected onto it). The three policies of one participant and
  condition share the same draws (bolts, wrong bolts, offsets).
- **Robot**: as in the simulations (SS3 with the experiment's magnitude
  rule `min(|x_t|, d_t)` per step, so it stops when the human stops), the
  injected wrong bolt for the first tau seconds, the perceived bolts offset
  by the condition's distance in a random planar direction, the policies of
  `sbc_cli.model.policies` with sigma_n and sigma_a from the sweep's own
  calibration (`sbc_cli.sim.calibration.calibrate`) at the experiment levels.
- **Human**: the simulations' SS1-SS2 input (`sbc_cli.sim.inputs.human_input`)
  with a per-participant pace, slow random wander of heading and speed,
  standstills (more likely while the command goes against the human's
  intention, as the paper observed more standstills with the positive
  policy), and effort that grows while the tip makes no progress (pushing
  against the robot).
- **Experimenter**: success within the success radius of the true bolt; an
  approach with no progress for `stuck_window_s` is ended as stuck ("the
  experimenter terminated the approaching trial shortly after the end
  effector stuck"), or ends at `time_limit_s`.
- **Questionnaire**: after each trial the participant rates eight statements
  (statements 1-4 positive, 5-8 negative, as the config's default) from one
  latent satisfaction: success rate, completion time against the
  participant's own pace, and mean friendliness, plus a participant bias and
  per-answer noise. The weights are modelling choices, stated below; they
  are not fitted to any result.

All randomness comes from `numpy.random.Generator`s seeded from (seed,
participant, ...) with SeedSequence, so a given seed gives the same sample on
any machine. This module produces data; it must not write files (see
`sbc_cli.experiment.bags`) or read logs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import Config
from sbc_cli.experiment.bags import TrialRecord
from sbc_cli.metrics.measures import friendliness
from sbc_cli.model.policies import Estimates, evaluate_policy, resolve_policy
from sbc_cli.sim.calibration import Calibration, calibrate
from sbc_cli.sim.inputs import human_input, robot_input

__all__ = ["ParticipantModel", "SyntheticTrial", "Experiment", "plan_experiment",
           "run_trial", "answer_questionnaire", "experiment_estimates", "layout"]

Vec = NDArray[np.float64]

STREAM_EXPERIMENT = 11
"""SeedSequence spawn key of the synthetic experiment's streams."""


@dataclass(frozen=True)
class ParticipantModel:
    """Parameters of the synthetic participant; every value is our modelling choice."""

    # Pace: each participant's speed is A' (config human.speed) times a factor
    # drawn once, N(1, pace_sd), kept within [0.6, 1.5]: people differ.
    pace_sd: float = 0.15
    # Heading wander: an AR(1) angle added to SS2's theta_t, stationary sd in
    # degrees and correlation time in s (a hand is not a straight-line planner).
    heading_sd_deg: float = 8.0
    heading_tau_s: float = 0.6
    # Speed wander: an AR(1) relative change of the speed, same correlation time.
    speed_sd: float = 0.15
    # Standstills per second: a base rate, plus conflict_rate times
    # (1 - cos(x_t, m_t)) / 2 while the command goes elsewhere; each lasts a
    # uniform time in standstill_s. The paper saw more standstills with the
    # positive policy; here that can only arise through this conflict term.
    standstill_rate: float = 0.05
    conflict_rate: float = 0.8
    standstill_s: tuple[float, float] = (0.3, 1.2)
    # Effort: after progress_window_s without 2 mm of progress the participant
    # pushes harder, +effort_gain per second up to effort_max times the pace,
    # and relaxes at effort_relax per second once the tip moves on.
    progress_window_s: float = 1.0
    effort_gain: float = 0.6
    effort_max: float = 2.0
    effort_relax: float = 1.0
    # The experimenter: ends an approach after stuck_window_s without 2 mm of
    # progress, or at time_limit_s; each approach restarts from the start
    # point after reset_s.
    stuck_window_s: float = 3.0
    time_limit_s: float = 40.0
    reset_s: float = 2.0
    # Questionnaire: satisfaction = w_success (rate - 0.5) + w_time (1 - time
    # relative to the participant's unassisted time) + w_friend (mean F - 0.5)
    # + a participant bias N(0, bias_sd); each answer is 3 + 2 tanh(satisfaction)
    # + N(0, answer_sd), rounded to the 1..5 scale (reversed for the negative
    # statements). Success weighs most: the paper's participants judged the
    # robot by the "combination of success rate, completion time, helpfulness,
    # and friendliness".
    w_success: float = 2.0
    w_time: float = 0.5
    w_friend: float = 1.0
    bias_sd: float = 0.3
    answer_sd: float = 0.6


@dataclass
class SyntheticTrial:
    """One trial of one participant: its labels, its steps and its questionnaire."""

    participant: str
    condition: str
    policy: str
    trial: int
    trial_order: int
    record: TrialRecord
    outcomes: list[str]
    answers: dict[int, int] = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """The design: bolts, start, estimates, and each participant's trials in order."""

    bolts: Vec
    start: Vec
    estimates: dict[str, Estimates]
    calibration: Calibration
    trials: list[tuple[str, str, str, int, int]]
    """(participant, condition, policy, trial, trial_order), in run order."""


def layout(config: Config) -> tuple[Vec, Vec]:
    """Planar bolts (6, 3) and the start point (3,) of the synthetic experiment.

    The bolts are the scene's layout (`bolt_layout`) projected onto the plane of
    the lower row; the start is D from the layout's centre toward the robot's
    base, so each approach begins near the edge of shared control.
    """
    from sbc_cli.scene.mico import bolt_layout

    bolts = bolt_layout(config.scene).copy()
    z = float(bolts[:, 2].min())
    bolts[:, 2] = z
    centre = bolts.mean(axis=0)
    toward = -centre[:2] / np.linalg.norm(centre[:2])
    start = np.array([*(centre[:2] + config.model.D * toward), z])
    return bolts, start


def experiment_estimates(config: Config, bolts: Vec, start: Vec, seed: int
                         ) -> tuple[dict[str, Estimates], Calibration]:
    """sigma_n and sigma_a of each condition from the sweep's calibration run."""
    ex = config.experiment
    taus = sorted(set(ex.condition_intent_s))
    offsets = sorted(set(ex.condition_autonomy_m))
    cal_cfg = dataclasses.replace(config, trial=dataclasses.replace(
        config.trial, intent_levels_s=tuple(taus), autonomy_levels_m=tuple(offsets)))
    cal = calibrate(cal_cfg, bolts, start, seed)
    est = {c: Estimates(sigma_n=cal.sigma_n[taus.index(t)], sigma_a=cal.sigma_a[offsets.index(o)])
           for c, t, o in zip(ex.conditions, ex.condition_intent_s, ex.condition_autonomy_m,
                              strict=True)}
    return est, cal


def _rng(seed: int, *key: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        seed, spawn_key=(STREAM_EXPERIMENT, *key))))


def plan_experiment(config: Config, participants: int, seed: int,
                    policies: tuple[str, ...] = ("positive", "negative", "bell")) -> Experiment:
    """The protocol: every participant runs each (condition, policy) once, shuffled."""
    bolts, start = layout(config)
    est, cal = experiment_estimates(config, bolts, start, seed)
    trials = []
    for p in range(participants):
        design = [(c, pol) for c in config.experiment.conditions for pol in policies]
        order = _rng(seed, p, 0).permutation(len(design))
        for k, j in enumerate(order):
            c, pol = design[int(j)]
            trials.append((f"S{p + 1:02d}", c, pol, int(j), k))
    return Experiment(bolts, start, est, cal, trials)


@dataclass
class _Human:
    """The participant's state during one approach."""

    rng: np.random.Generator
    model: ParticipantModel
    pace: float
    dt: float
    heading: float = 0.0
    speed: float = 0.0
    effort: float = 1.0
    still: float = 0.0

    def step_noise(self, conflict: float) -> None:
        m, dt = self.model, self.dt
        a = math.exp(-dt / m.heading_tau_s)
        s = math.sqrt(1 - a * a)
        self.heading = a * self.heading + s * math.radians(m.heading_sd_deg) * \
            float(self.rng.standard_normal())
        self.speed = a * self.speed + s * m.speed_sd * float(self.rng.standard_normal())
        if self.still > 0:
            self.still -= dt
        elif self.rng.random() < (m.standstill_rate + m.conflict_rate * conflict) * dt:
            self.still = float(self.rng.uniform(*m.standstill_s))

    def step_effort(self, stalled: bool) -> None:
        m = self.model
        self.effort += (m.effort_gain if stalled else -m.effort_relax) * self.dt
        self.effort = min(max(self.effort, 1.0), m.effort_max)

    def command(self, tip: Vec, true: Vec, Theta: float, axis: Vec, D: float) -> Vec:
        if self.still > 0:
            return np.zeros(3)
        x = human_input(tip, true, Theta, D, self.pace, axis)
        c, s = math.cos(self.heading), math.sin(self.heading)
        x = np.array([c * x[0] - s * x[1], s * x[0] + c * x[1], x[2]])
        return x * max(0.1, 1.0 + self.speed) * self.effort


def _approach(config: Config, model: ParticipantModel, policy: str, est: Estimates,
              start: Vec, true: Vec, perceived: Vec, tau: float, human: _Human,
              Theta: float, axis: Vec) -> tuple[dict[str, list[Any]], str]:
    """One approach at the control rate; returns its steps and outcome."""
    dt, rate, D = config.dt, config.trial.rate_hz, config.model.D
    pol = resolve_policy(policy)
    steps: dict[str, list[Any]] = {k: [] for k in ("t", "tip", "x", "y", "alpha", "nominal")}
    tip = start.copy()
    best, last_progress = float(np.linalg.norm(true - tip)), 0.0
    i = 0
    while True:
        t = i * dt
        npos = perceived[0] if t < tau else perceived[1]
        x = human.command(tip, true, Theta, axis, D)
        y = robot_input(tip, npos, float(np.linalg.norm(x)), rate)
        d = float(np.linalg.norm(npos - tip))
        alpha = float(evaluate_policy(pol, d, est, config.model, policy))
        m = (1 - alpha) * x + alpha * y
        for k, v in (("t", t), ("tip", tip.copy()), ("x", x), ("y", y), ("alpha", alpha),
                     ("nominal", npos)):
            steps[k].append(v)
        b = float(np.linalg.norm(true - tip))
        if b <= config.trial.success_radius:
            return steps, "success"
        if b < best - config.trial.stuck_progress:
            best, last_progress = b, t
        if t - last_progress >= model.stuck_window_s:
            return steps, "stuck"
        if t >= model.time_limit_s:
            return steps, "timeout"
        nx, nm = float(np.linalg.norm(x)), float(np.linalg.norm(m))
        conflict = (1 - float(x @ m) / (nx * nm)) / 2 if nx > 0 and nm > 0 else 0.0
        human.step_noise(conflict)
        human.step_effort(t - last_progress >= model.progress_window_s)
        tip = tip + m * dt
        i += 1


def run_trial(config: Config, exp: Experiment, model: ParticipantModel, seed: int,
              index: int) -> SyntheticTrial:
    """Run trial `index` of the plan (its three approaches) deterministically."""
    participant, condition, policy, trial, order = exp.trials[index]
    ex = config.experiment
    p = int(participant[1:]) - 1
    k = ex.conditions.index(condition)
    tau, offset = ex.condition_intent_s[k], ex.condition_autonomy_m[k]
    pace_rng = _rng(seed, p, 1)
    pace = config.human.speed * float(np.clip(1 + model.pace_sd * pace_rng.standard_normal(),
                                              0.6, 1.5))
    # The draws of one participant and condition: shared by its three policies.
    design = _rng(seed, p, 2, k)
    nb = len(exp.bolts)
    bolts = design.choice(nb, size=3, replace=False)
    angles = design.uniform(0, 2 * math.pi, size=nb)
    perceived = exp.bolts + offset * np.stack([np.cos(angles), np.sin(angles),
                                               np.zeros(nb)], axis=1)
    wrong = [int(design.choice([j for j in range(nb) if j != b])) for b in bolts]
    h = config.human
    Thetas = np.radians(design.normal(h.mu_theta_deg, h.sigma_theta_deg, size=3))
    sides = design.choice([-1.0, 1.0], size=3)
    human_rng = _rng(seed, p, 3, index)
    cols: dict[str, list[Any]] = {k2: [] for k2 in ("t", "tip", "x", "y", "alpha", "nominal",
                                                    "true")}
    approaches, outcomes, t0 = [], [], 0.0
    for a, b in enumerate(bolts):
        human = _Human(human_rng, model, pace, config.dt)
        steps, outcome = _approach(
            config, model, policy, exp.estimates[condition], exp.start, exp.bolts[b],
            np.stack([perceived[wrong[a]], perceived[b]]), tau, human, float(Thetas[a]),
            np.array([0.0, 0.0, sides[a]]))
        first = len(cols["t"])
        for key in ("tip", "x", "y", "alpha", "nominal"):
            cols[key].extend(steps[key])
        cols["t"].extend(t0 + np.asarray(steps["t"]))
        cols["true"].extend([exp.bolts[b]] * len(steps["t"]))
        approaches.append((first, len(cols["t"]) - 1, int(b), outcome))
        outcomes.append(outcome)
        t0 = float(cols["t"][-1]) + model.reset_s
    rec = TrialRecord(
        t=np.asarray(cols["t"]), tip=np.asarray(cols["tip"]), x=np.asarray(cols["x"]),
        y=np.asarray(cols["y"]), alpha=np.asarray(cols["alpha"]),
        true=np.asarray(cols["true"]), nominal=np.asarray(cols["nominal"]),
        approaches=approaches, tool_length=config.scene.tool_length,
        labels={"participant": participant, "condition": condition, "policy": policy,
                "trial": trial, "trial_order": order, "session_kind": "experiment",
                "intent_tau_s": tau, "autonomy_offset_m": offset, "synthetic": True})
    st = SyntheticTrial(participant, condition, policy, trial, order, rec, outcomes)
    st.answers = answer_questionnaire(config, model, st, pace, _rng(seed, p, 4, index),
                                      _rng(seed, p, 5).normal(0.0, model.bias_sd))
    return st


def answer_questionnaire(config: Config, model: ParticipantModel, trial: SyntheticTrial,
                         pace: float, rng: np.random.Generator, bias: float) -> dict[int, int]:
    """The participant's agreement with each statement after one trial."""
    ex = config.experiment
    rec = trial.record
    rate = sum(o == "success" for o in trial.outcomes) / len(trial.outcomes)
    times = [rec.t[last] - rec.t[first] for (first, last, _, o) in rec.approaches
             if o == "success"]
    own = float(np.mean([np.linalg.norm(rec.true[first] - rec.tip[first])
                         for first, _, _, _ in rec.approaches])) / pace
    rel = float(np.mean(times)) / own if times else 2.0
    F = float(np.mean(friendliness(rec.x, (1 - rec.alpha)[:, None] * rec.x
                                   + rec.alpha[:, None] * rec.y, config.metrics.zero_speed)))
    sat = model.w_success * (rate - 0.5) + model.w_time * (1 - rel) + \
        model.w_friend * (F - 0.5) + bias
    lo, hi = ex.likert_min, ex.likert_max
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    out = {}
    for s in range(1, ex.statements + 1):
        agree = mid + half * math.tanh(sat) + model.answer_sd * float(rng.standard_normal())
        if s not in ex.positive_statements:
            agree = lo + hi - agree
        out[s] = int(min(hi, max(lo, round(agree))))
    return out
