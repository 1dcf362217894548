"""A synthetic participant running the paper's experiment protocol (sample data only).

SYNTHETIC: nothing here is a recording of a person. It exists so that every
experiment figure and finding of sbc can be seen and tested on data that
went through the same path as a lab's bags (ROS 2 bags, a mapping, a session
table's labels, a questionnaire CSV). docs/experiments.md describes the
model in full; in short:

- **Protocol**: the live protocol's (`sbc_cli.teleop.protocol`, as `sbc
  experiment` runs it): the conditions of `[experiment]` (LL, LH, HL, HH:
  wrong-target period 5 s / 10 s, autonomy offset 1 cm / 3 cm) times
  `protocol.policies`, one trial each, in the participant's random order
  (`participant_plan`); each trial approaches the condition's three bolts
  (`condition_plans`: the sweep's `draw_set` on the experiment stream of
  (seed, condition)), so every participant and policy of a condition meets
  the same draws, as in the paper. Motion only in the camera's X-Y plane,
  taken as the base frame's horizontal plane: the bolt heads are projected
  onto it (`layout`) and each plan is laid on it (`planar_plan`).
- **Robot and trial rules**: the engine's, through `SharedControl` (the
  same batch-of-one engine step as a live session) on ideal kinematics
  (`PointKinematics`): the injected wrong bolt for the first tau seconds,
  SS3 with the experiment's magnitude rule min(|x_t|, d_t), the policies,
  the blend, and the outcome rule with the experimenter's overrides
  (`Config.for_experiment()`: `[experiment] stuck_window`, `time_limit`).
  sigma_n and sigma_a come from the sweep's calibration at the conditions'
  levels (`sbc_cli.sim.calibration.experiment_estimates`).
- **Human**: a human-input source for that engine. Each step it gives x_t
  from the engine's last step (the tip, the true bolt, the last m_t): the
  simulations' SS1-SS2 input (`sbc_cli.sim.inputs.human_input`) at a
  per-participant pace, with slow random wander of heading and speed,
  standstills (more likely while the command goes against the human's
  intention, as the paper observed more standstills with the positive
  policy), and effort that grows while the engine sees the tip stand
  although pushed.
- **Questionnaire**: after each trial the participant rates eight statements
  (statements 1-4 positive, 5-8 negative, as the config's default) from one
  latent satisfaction: success rate, completion time against the
  participant's own pace, and mean friendliness, plus a participant bias and
  per-answer noise. The weights are modelling choices, stated below; they
  are not fitted to any result.

The participant's own randomness (pace, wander, standstills, answers) comes
from `numpy.random.Generator`s seeded from (seed, participant, ...) with
SeedSequence (`STREAM_PARTICIPANT`), so a given seed gives the same sample on
any machine. This module owns the participant model and the planar layout;
it owns no trial rule, blend or design draw (the engine's and the
protocol's), writes no files (see `sbc_cli.recordings.bag_writer`) and reads no
logs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import Config
from sbc_cli.metrics.measures import friendliness
from sbc_cli.model.policies import Estimates, resolve_policy
from sbc_cli.recordings.bag_writer import TrialRecord
from sbc_cli.sim.approach import ApproachPlan
from sbc_cli.sim.calibration import Calibration, experiment_estimates
from sbc_cli.sim.design import stream
from sbc_cli.sim.engine import Outcome, PointKinematics, StepBatch
from sbc_cli.sim.inputs import human_input
from sbc_cli.teleop.control import SharedControl
from sbc_cli.teleop.protocol import condition_plans, experiment_conditions, participant_plan

__all__ = ["ParticipantModel", "SyntheticHuman", "SyntheticTrial", "Experiment",
           "STREAM_PARTICIPANT",
           "plan_experiment", "planar_plan", "run_approach", "run_trial",
           "answer_questionnaire", "layout"]

Vec = NDArray[np.float64]

STREAM_PARTICIPANT = 11
"""SeedSequence spawn kind of the participant's own streams (`sbc_cli.sim.design`'s are 1-5)."""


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
    # Effort: once the tip has stood for effort_delay_s although the participant
    # pushes (the engine's stall window, docs/world.md: within 2 mm of one
    # point), the participant pushes harder, +effort_gain per second up to
    # effort_max times the pace, and relaxes at effort_relax per second once the
    # tip moves on. 0.5 s: a tip that should move 12 mm in that time at the
    # pace and has not is plain to see, and it is half the experimenter's 1 s,
    # so the push starts before the experimenter ends a stall.
    effort_delay_s: float = 0.5
    effort_gain: float = 0.6
    effort_max: float = 2.0
    effort_relax: float = 1.0
    # Between approaches the arm goes back to the start point; the recording
    # leaves reset_s between one approach's last step and the next one's first.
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
    ends: list[Outcome] = field(default_factory=list)  # the engine's, per approach
    m: Vec = field(default_factory=lambda: np.zeros((0, 3)))  # the engine's m_t, per step
    answers: dict[int, int] = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """The design: bolts, start, estimates, each condition's plans, the trials in order."""

    bolts: Vec
    start: Vec
    estimates: dict[str, Estimates]
    calibration: Calibration
    plans: dict[str, tuple[ApproachPlan, ...]]
    """Each condition's approaches (the protocol's draws, laid on the plane), by label."""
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


def planar_plan(plan: ApproachPlan) -> ApproachPlan:
    """The design's plan laid on the plane of its (planar) bolts.

    Each drawn autonomy offset keeps its length (the condition's offset) and
    its direction's azimuth, turned into the plane (a uniform direction in
    space has a uniform azimuth); the path plane's axis becomes the plane's
    normal, on the side of the drawn axis, so SS2 curves the path within the
    plane. No new draw: the same numbers, read for planar motion.
    """
    bolts = np.asarray(plan.bolts, dtype=float)
    off = np.asarray(plan.perceived, dtype=float) - bolts
    flat = off[:, :2]
    n = np.sqrt((flat ** 2).sum(axis=1))
    unit = np.where(n[:, None] > 1e-12, flat / np.where(n > 1e-12, n, 1.0)[:, None], [1.0, 0.0])
    size = np.sqrt((off ** 2).sum(axis=1))
    perceived = bolts + np.column_stack([unit * size[:, None], np.zeros(len(bolts))])
    side = -1.0 if float(plan.axis_hint[2]) < 0 else 1.0
    return dataclasses.replace(plan, perceived=perceived, axis_hint=np.array([0.0, 0.0, side]))


def plan_experiment(config: Config, participants: int, seed: int) -> Experiment:
    """The protocol of `sbc experiment` for participants S01, S02, ... on the planar layout."""
    bolts, start = layout(config)
    est, cal = experiment_estimates(config, bolts, start, seed)
    plans = {c.label: tuple(planar_plan(p) for p in condition_plans(config, bolts, seed, c))
             for c in experiment_conditions(config)}
    trials: list[tuple[str, str, str, int, int]] = []
    for p in range(participants):
        pid = f"S{p + 1:02d}"
        trials.extend((pid, cell["condition"], cell["policy"], int(cell["trial"]),
                       int(cell["trial_order"])) for cell in participant_plan(config, pid, seed))
    return Experiment(bolts, start, est, cal, plans, trials)


@dataclass
class SyntheticHuman:
    """The participant's hand during one approach: a human-input source for the engine."""

    rng: np.random.Generator
    model: ParticipantModel
    pace: float
    dt: float
    D: float
    heading: float = 0.0
    speed: float = 0.0
    effort: float = 1.0
    still: float = 0.0

    def command(self, tip: Vec, plan: ApproachPlan) -> Vec:
        """x_t with the tip at `tip`: SS1-SS2 at the pace, turned by the wander, scaled."""
        if self.still > 0:
            return np.zeros(3)
        x = human_input(tip, plan.true, plan.Theta, self.D, self.pace, plan.axis_hint)
        c, s = math.cos(self.heading), math.sin(self.heading)
        x = np.array([c * x[0] - s * x[1], s * x[0] + c * x[1], x[2]])
        return x * max(0.1, 1.0 + self.speed) * self.effort

    def react(self, rec: StepBatch, stood_s: float) -> None:
        """After the engine's step `rec`: wander, maybe a standstill, effort.

        `stood_s` is how long the engine's stuck window has run (the tip
        standing although pushed).
        """
        x, m = rec.x[0], rec.m[0]
        nx, nm = float(np.linalg.norm(x)), float(np.linalg.norm(m))
        conflict = (1 - float(x @ m) / (nx * nm)) / 2 if nx > 0 and nm > 0 else 0.0
        p, dt = self.model, self.dt
        a = math.exp(-dt / p.heading_tau_s)
        s = math.sqrt(1 - a * a)
        self.heading = a * self.heading + s * math.radians(p.heading_sd_deg) * \
            float(self.rng.standard_normal())
        self.speed = a * self.speed + s * p.speed_sd * float(self.rng.standard_normal())
        if self.still > 0:
            self.still -= dt
        elif self.rng.random() < (p.standstill_rate + p.conflict_rate * conflict) * dt:
            self.still = float(self.rng.uniform(*p.standstill_s))
        self.effort += (p.effort_gain if stood_s >= p.effort_delay_s else -p.effort_relax) * dt
        self.effort = min(max(self.effort, 1.0), p.effort_max)


def run_approach(config: Config, policy: str, est: Estimates, start: Vec, plan: ApproachPlan,
                 human: SyntheticHuman) -> tuple[list[StepBatch], Outcome]:
    """One approach from `start` through the engine, with `human` giving x_t each step.

    `config`'s trial rules end it (`run_trial` passes `config.for_experiment()`);
    returns the engine's steps and its outcome.
    """
    control = SharedControl(config, resolve_policy(policy), policy, est, PointKinematics(start))
    tip = control.start(plan)
    steps = []
    while True:
        rec, ended = control.step(human.command(tip, plan))
        steps.append(rec)
        out = control.outcome
        if ended is not None and out is not None:
            return steps, out
        human.react(rec, rec.t - control.still_since)
        tip = control.tip


def _pace(config: Config, model: ParticipantModel, seed: int, p: int) -> float:
    rng = stream(seed, STREAM_PARTICIPANT, p, 1)
    return config.human.speed * float(np.clip(1 + model.pace_sd * rng.standard_normal(),
                                              0.6, 1.5))


def run_trial(config: Config, exp: Experiment, model: ParticipantModel, seed: int,
              index: int) -> SyntheticTrial:
    """Run trial `index` of the plan (its approaches) deterministically, by the experimenter's
    rules (`config.for_experiment()`)."""
    participant, condition, policy, trial, order = exp.trials[index]
    rules = config.for_experiment()
    cond = {c.label: c for c in experiment_conditions(config)}[condition]
    p = int(participant[1:]) - 1
    pace = _pace(config, model, seed, p)
    human_rng = stream(seed, STREAM_PARTICIPANT, p, 3, index)
    approaches = []
    for plan in exp.plans[condition]:
        human = SyntheticHuman(human_rng, model, pace, config.dt, config.model.D)
        approaches.append(run_approach(rules, policy, exp.estimates[condition], exp.start, plan,
                                       human))
    rec, m = _record(approaches, model.reset_s, config.scene.tool_length)
    rec.labels = {"participant": participant, "condition": condition, "policy": policy,
                  "trial": trial, "trial_order": order, "session_kind": "experiment",
                  "intent_tau_s": cond.tau, "autonomy_offset_m": cond.offset, "synthetic": True}
    ends = [end for _, end in approaches]
    st = SyntheticTrial(participant, condition, policy, trial, order, rec,
                        [e.outcome for e in ends], ends, m)
    st.answers = answer_questionnaire(config, model, st, pace,
                                      stream(seed, STREAM_PARTICIPANT, p, 4, index),
                                      stream(seed, STREAM_PARTICIPANT, p, 5).normal(
                                          0.0, model.bias_sd))
    return st


def _record(approaches: list[tuple[list[StepBatch], Outcome]], reset_s: float,
            tool_length: float) -> tuple[TrialRecord, Vec]:
    """The approaches' engine steps one after the other on one clock, and the steps' m_t."""
    cols: dict[str, list[Any]] = {k: [] for k in ("t", "tip", "x", "y", "m", "alpha",
                                                  "nominal", "true")}
    spans, t0 = [], 0.0
    for steps, end in approaches:
        first = len(cols["t"])
        for rec in steps:
            cols["t"].append(t0 + rec.t)
            for key in ("tip", "x", "y", "m", "alpha", "nominal", "true"):
                cols[key].append(getattr(rec, key)[0])
        spans.append((first, len(cols["t"]) - 1, int(steps[0].true_id[0]), end.outcome))
        t0 = float(cols["t"][-1]) + reset_s
    a = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    return TrialRecord(t=a["t"], tip=a["tip"], x=a["x"], y=a["y"], alpha=a["alpha"],
                       true=a["true"], nominal=a["nominal"], approaches=spans,
                       tool_length=tool_length), a["m"]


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
    F = float(np.mean(friendliness(rec.x, trial.m, config.metrics.zero_speed)))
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
