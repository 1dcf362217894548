"""The batched trial loop: many approaches stepped in lockstep as arrays (docs/model.md §4).

At each 20 Hz step every running approach reads its tip, gets the nominal
target from its intent source, builds the human input (SS1-SS2, or a live
device's input) and the robot input (SS3), asks its policy for alpha (the
policy functions of `sbc_cli.model`, called on arrays of distances, one call
per policy and estimate pair), blends (FSA2), hands the step to the record
sink, checks the outcome (success, stuck, timeout) and commands its tip. The
loop talks to the world through a `Kinematics` (`PointKinematics`, the ideal
tip of the 2D illustration and the calibration run; `sbc_cli.scene.kinematics.ArmBatch`,
the MICO arms with numpy or PyBullet IK; `MoverKinematics`, one scalar mover
per arm, e.g. PyBullet's dynamic mode) and to the logs through a `StepSink`.
`Engine.step` is the single trial-step implementation: the sweep, the
calibration, the illustration and a live teleoperation session (batch of one,
human input given) all run it. The loop owns no randomness (the plans carry
every draw) and no file I/O. Every approach's numbers depend only on its own
plan, never on which approaches share its batch.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import Config
from sbc_cli.model.arbitration import blend, conf_au, conf_in
from sbc_cli.model.policies import Estimates, Policy, evaluate_policy, takes_array_estimates
from sbc_cli.sim.inputs import human_inputs, robot_inputs
from sbc_cli.sim.tracking import TrackingStats

__all__ = ["Kinematics", "PointKinematics", "MoverKinematics", "ApproachSpec", "StepBatch",
           "StepSink", "Engine", "run_batch", "Outcome", "StepRecorder", "StepTable",
           "MOVING_FIELDS"]

Arr = NDArray[np.float64]
IntArr = NDArray[np.int64]


class Kinematics(Protocol):
    """What the loop needs from the robots: home tips and one control step of some arms."""

    def home(self, n: int) -> Arr: ...

    def move(self, idx: IntArr, target: Arr) -> Arr: ...


class PointKinematics:
    """Ideal tips that go exactly where they are commanded (no arm)."""

    def __init__(self, home: Arr):
        self._home = np.asarray(home, dtype=float)

    def home(self, n: int) -> Arr:
        return np.array(np.broadcast_to(self._home, (n, 3)), dtype=float)

    def move(self, idx: IntArr, target: Arr) -> Arr:
        return np.array(target, dtype=float)


class MoverKinematics:
    """One scalar mover (`reset_home()`, `move_tip_to(target)`) per arm, stepped in turn.

    For movers that cannot be batched, such as PyBullet's dynamic mode: each
    arm keeps its own physics world.
    """

    def __init__(self, movers: Sequence[Any]):
        self.movers = list(movers)

    def home(self, n: int) -> Arr:
        if n > len(self.movers):
            raise ValueError(f"{n} arms asked for, {len(self.movers)} movers given")
        return np.array([m.reset_home() for m in self.movers[:n]], dtype=float)

    def move(self, idx: IntArr, target: Arr) -> Arr:
        return np.array([self.movers[i].move_tip_to(t) for i, t in zip(idx, target, strict=True)],
                        dtype=float)

    def joints(self, idx: IntArr) -> Arr:
        return np.array([self.movers[i].joint_positions() for i in idx], dtype=float)


@dataclass(frozen=True)
class ApproachSpec:
    """One approach to run: its plan, policy and the robot's estimates."""

    plan: Any  # sbc_cli.sim.approach.ApproachPlan
    policy: Policy
    estimates: Estimates
    policy_name: str = "policy"
    intent: Any = None  # an IntentSource; None is the injected wrong-target period


@dataclass
class StepBatch:
    """One step of the running approaches `idx` (rows), as the sink receives it."""

    i: int
    t: float
    idx: IntArr
    tip: Arr
    x: Arr
    y: Arr
    m: Arr
    alpha: Arr
    conf_in: Arr
    conf_au: Arr
    nominal_id: IntArr
    nominal: Arr
    true_id: IntArr
    true: Arr
    changed: NDArray[np.bool_]  # the nominal bolt differs from the previous step's
    ended: IntArr = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


StepSink = Callable[[StepBatch], None]


@dataclass(frozen=True)
class Outcome:
    """How one approach ended, and where the tip was then.

    `to_nominal` and `to_true` are the tip's distances (m) at the last step
    to the robot's target (the perceived position of `nominal_id`, the bolt
    it believed in) and to the true bolt: where a stuck approach stalled.
    `last_progress_t` is, under the default "stall" rule, the t (s) of the step at
    which the tip last left its stall ball (the anchor step: the final stall
    window is the steps after it); under the "progress" rule, the t of the last
    step that made progress toward the true bolt. A stuck approach's window is
    exactly `config.trial.steps(stuck_window)` steps after that step.
    """

    outcome: str  # success | stuck | timeout
    duration: float  # t of the last step, s
    n_steps: int
    nominal_id: int = -1
    to_nominal: float = float("nan")
    to_true: float = float("nan")
    last_progress_t: float = 0.0

    def end_record(self) -> dict[str, Any]:
        """The stall fields of the approach-end event (docs/log-format.md)."""
        return {"nominal_id": self.nominal_id, "to_nominal": self.to_nominal,
                "to_true": self.to_true, "last_progress_t": self.last_progress_t}


class Engine:
    """Approaches stepped in lockstep from their home tips until each ends.

    Args:
        config: trial rules, model constants, human speed.
        specs: the approaches (one row each).
        kinematics: the robots (one arm per approach).
    """

    def __init__(self, config: Config, specs: Sequence[ApproachSpec], kinematics: Kinematics):
        self.config, self.specs, self.kin = config, list(specs), kinematics
        n = len(self.specs)
        plans = [s.plan for s in self.specs]
        for s in self.specs:
            config.check_sigma_n(s.estimates.sigma_n)
        self.true = np.array([p.true for p in plans], dtype=float).reshape(n, 3)
        self.true_id = np.array([p.bolt for p in plans], dtype=np.int64)
        self.perceived = [np.asarray(p.perceived, dtype=float) for p in plans]
        # one (n, bolts, 3) array when every plan has the same bolts' count (the sweep's)
        shapes = {p.shape for p in self.perceived}
        self._perceived = (np.stack(self.perceived) if len(shapes) == 1 and n else None)
        self.wrong = np.array([-1 if p.wrong_id is None else p.wrong_id for p in plans],
                              dtype=np.int64)
        self.tau = np.array([p.tau for p in plans], dtype=float)
        self.Theta = np.array([p.Theta for p in plans], dtype=float)
        self.axis_hint = np.array([p.axis_hint for p in plans], dtype=float).reshape(n, 3)
        self.sigma_n = np.array([s.estimates.sigma_n for s in self.specs], dtype=float)
        self.sigma_a = np.array([s.estimates.sigma_a for s in self.specs], dtype=float)
        # one policy call per step and policy, or per (policy, estimates) pair for a
        # policy that takes only one pair of estimates at a time
        keys: dict[tuple[int, Estimates | None], int] = {}
        self.group = np.array([keys.setdefault((id(s.policy), None if takes_array_estimates(
            s.policy) else s.estimates), len(keys)) for s in self.specs], dtype=np.int64)
        self._group_spec = {g: self.specs[int(np.flatnonzero(self.group == g)[0])]
                            for g in range(len(keys))}
        self.intents = [s.intent for s in self.specs]
        self._any_intent = any(i is not None for i in self.intents)
        self._groups: tuple[IntArr, list[tuple[Any, IntArr, Estimates]]] | None = None
        for s, p in zip(self.specs, plans, strict=True):
            if s.intent is not None:
                s.intent.start(p)
        self.tip = kinematics.home(n) if n else np.zeros((0, 3))
        self.best = np.sqrt(((self.tip - self.true) ** 2).sum(axis=1))
        # "progress" rule: the step of the last progress; "stall" rule: the step at which
        # the tip last left the stuck_radius ball around `anchor` (the stall's start).
        # Windows and the time limit are whole steps (round(W * rate_hz)): float times
        # t = i * dt make "t - t0 >= W" one step late for some anchors.
        self.anchor_step = np.zeros(n, dtype=np.int64)
        self.window_steps = config.trial.steps(config.trial.stuck_window)
        self.limit_steps = config.trial.steps(config.trial.time_limit)
        self.anchor = self.tip.copy()
        self.prev_nid = np.full(n, -1, dtype=np.int64)
        self.running = np.arange(n, dtype=np.int64)
        self.outcomes: list[Outcome | None] = [None] * n
        self._track_idx: list[IntArr] = []
        self._track_err: list[Arr] = []
        self._track_bounds: IntArr | None = None
        self.i = 0

    @property
    def done(self) -> bool:
        return len(self.running) == 0

    def _nominal(self, t: float, idx: IntArr) -> IntArr:
        injected = np.where((self.wrong[idx] >= 0) & (t < self.tau[idx]), self.wrong[idx],
                            self.true_id[idx])
        if self._any_intent:
            for r, k in enumerate(idx):
                source = self.intents[k]
                if source is not None:
                    injected[r] = source.nominal(t, self.tip[k])
        return injected

    def _policy_groups(self, idx: IntArr) -> list[tuple[Any, IntArr, Estimates]]:
        """(spec, rows of idx, estimates) per policy call; kept while the running set stays."""
        if self._groups is not None and self._groups[0] is idx:
            return self._groups[1]
        groups = self.group[idx]
        out = []
        for g in np.unique(groups):
            rows = np.flatnonzero(groups == g)
            spec = self._group_spec[int(g)]
            est = spec.estimates
            if takes_array_estimates(spec.policy):
                est = Estimates(sigma_n=self.sigma_n[idx[rows]],  # type: ignore[arg-type]
                                sigma_a=self.sigma_a[idx[rows]])  # type: ignore[arg-type]
            out.append((spec, rows, est))
        self._groups = (idx, out)
        return out

    def _alpha(self, d: Arr, idx: IntArr) -> Arr:
        alpha = np.empty(len(idx))
        model = self.config.model
        for spec, rows, est in self._policy_groups(idx):
            alpha[rows] = evaluate_policy(spec.policy, d[rows], est, model, spec.policy_name)
        return alpha

    def step(self, sink: StepSink | None = None, human: Arr | None = None,
             robot_speed: Arr | None = None) -> StepBatch:
        """One control step of every running approach; returns what it recorded.

        Args:
            sink: receives the step (before the tips move).
            human: the human inputs (rows of the running approaches) to use
                instead of the synthesized SS1-SS2, e.g. a live device's.
            robot_speed: the robot inputs' magnitude cap per row instead of A'
                (a live session's: the human input's magnitude, as in the
                paper's experiment).
        """
        cfg = self.config
        dt = 1.0 / cfg.trial.rate_hz
        idx = self.running
        t = self.i * dt
        tip = self.tip[idx]
        nid = self._nominal(t, idx)
        if self._perceived is not None:
            npos = self._perceived[idx, nid]
        else:
            npos = np.array([self.perceived[k][j] for k, j in zip(idx, nid, strict=True)],
                            dtype=float).reshape(len(idx), 3)
        true = self.true[idx]
        model, speed = cfg.model, cfg.human.speed
        if human is None:
            x = human_inputs(tip, true, self.Theta[idx], model.D, speed, self.axis_hint[idx])
        else:
            x = np.asarray(human, dtype=float).reshape(len(idx), 3)
        y = robot_inputs(tip, npos, speed if robot_speed is None else robot_speed,
                         cfg.trial.rate_hz)
        d = np.sqrt(((tip - npos) ** 2).sum(axis=1))
        # The two confidences are logged for every policy (docs/model.md §1).
        ci = conf_in(d, self.sigma_n[idx], model.D, model.E)
        ca = conf_au(d, self.sigma_a[idx], model.D, model.gamma)
        alpha = self._alpha(d, idx)
        m = blend(x, y, alpha)
        rec = StepBatch(self.i, t, idx, tip, x, y, m, alpha, ci, ca, nid, npos,
                        self.true_id[idx], true, nid != self.prev_nid[idx])
        self.prev_nid[idx] = nid
        ended = self._outcomes(t, idx, tip, true, d, nid, x)
        rec.ended = idx[ended]
        if sink is not None:
            sink(rec)
        go = ~ended
        if go.any():
            moving = idx[go]
            aim = tip[go] + m[go] * dt
            self.tip[moving] = self.kin.move(moving, aim)
            self._track_idx.append(moving)
            self._track_err.append(np.sqrt(((self.tip[moving] - aim) ** 2).sum(axis=1)))
        if not go.all():  # the same array while no approach ends (keeps `_policy_groups`)
            self.running = idx[go]
        self.i += 1
        return rec

    def _outcomes(self, t: float, idx: IntArr, tip: Arr, true: Arr, d: Arr, nid: IntArr,
                  x: Arr) -> NDArray[np.bool_]:
        trial = self.config.trial
        b = np.sqrt(((tip - true) ** 2).sum(axis=1))
        success = b <= trial.success_radius
        if trial.stuck_rule == "progress":
            stuck = ~success & self._no_progress(idx, b)
        else:
            stuck = ~success & self._stalled(idx, tip, x) & (d <= trial.stuck_nominal_radius)
        timeout = ~success & ~stuck & (self.i >= self.limit_steps)
        dt = 1.0 / trial.rate_hz
        for name, hit in (("success", success), ("stuck", stuck), ("timeout", timeout)):
            for r in np.flatnonzero(hit):
                k = idx[r]
                self.outcomes[k] = Outcome(name, t, self.i + 1, int(nid[r]), float(d[r]),
                                           float(b[r]), float(self.anchor_step[k] * dt))
        result: NDArray[np.bool_] = success | stuck | timeout
        return result

    @property
    def last_progress(self) -> Arr:
        """t (s) of each approach's anchor step (the start of its current window)."""
        result: Arr = np.asarray(self.anchor_step, dtype=np.float64) / self.config.trial.rate_hz
        return result

    def _no_progress(self, idx: IntArr, b: Arr) -> NDArray[np.bool_]:
        """The comparison rule: no 2 mm of progress toward the true bolt for the window."""
        trial = self.config.trial
        progress = b < self.best[idx] - trial.stuck_progress
        self.best[idx[progress]] = b[progress]
        self.anchor_step[idx[progress]] = self.i
        result: NDArray[np.bool_] = ~progress & (
            self.i - self.anchor_step[idx] >= self.window_steps)
        return result

    def _stalled(self, idx: IntArr, tip: Arr, x: Arr) -> NDArray[np.bool_]:
        """The tip has stayed within stuck_radius of one point for the window while pushed.

        A step whose human input is at most the measures' zero speed (the
        person is not pushing: a standstill, not a stall) starts the window anew.
        """
        trial = self.config.trial
        left = ((tip - self.anchor[idx]) ** 2).sum(axis=1) > trial.stuck_radius ** 2
        left |= (x ** 2).sum(axis=1) <= self.config.metrics.zero_speed ** 2
        moved = idx[left]
        self.anchor[moved] = tip[left]
        self.anchor_step[moved] = self.i
        result: NDArray[np.bool_] = ~left & (self.i - self.anchor_step[idx] >= self.window_steps)
        return result

    def tracking(self, approaches: Sequence[int] | None = None) -> TrackingStats:
        """How closely the tips followed their commands: |tip_{i+1} - (tip_i + m_i dt)|.

        Over the given approaches (rows of `specs`), default all.
        """
        stats = TrackingStats()
        if not self._track_err:
            return stats
        if len(self._track_err) > 1 or self._track_bounds is None:
            # join the steps once, grouped by approach, not once per call
            idx, err = np.concatenate(self._track_idx), np.concatenate(self._track_err)
            order = np.argsort(idx, kind="stable")
            self._track_idx, self._track_err = [idx[order]], [err[order]]
            self._track_bounds = np.searchsorted(self._track_idx[0],
                                                 np.arange(len(self.specs) + 1))
        err, bounds = self._track_err[0], self._track_bounds
        if approaches is None:
            stats.add(err)
            return stats
        rows = np.asarray(approaches, dtype=np.int64)
        if len(rows) and np.all(np.diff(rows) == 1):  # a trial's approaches: one range
            stats.add(err[bounds[rows[0]]:bounds[rows[-1] + 1]])
        elif len(rows):
            stats.add(np.concatenate([err[bounds[r]:bounds[r + 1]] for r in rows.tolist()]))
        return stats

    def run(self, sink: StepSink | None = None) -> list[Outcome]:
        """Step until every approach has ended; their outcomes in spec order."""
        while not self.done:
            self.step(sink)
        return [o for o in self.outcomes if o is not None]


def run_batch(config: Config, specs: Sequence[ApproachSpec], kinematics: Kinematics,
              sink: StepSink | None = None) -> list[Outcome]:
    """Run approaches to their ends in one lockstep batch."""
    return Engine(config, specs, kinematics).run(sink)


# The step record's numbers in its field order (docs/log-format.md), as StepTable keeps them.
MOVING_FIELDS = ("t", "tip", "x", "y", "m", "alpha", "conf_in", "conf_au")
"""The columns of `StepTable.moving`: t, then the 3-vectors and scalars, 16 numbers a step."""
_WIDTH = {"t": 1, "tip": 3, "x": 3, "y": 3, "m": 3, "alpha": 1, "conf_in": 1, "conf_au": 1}


class StepRecorder:
    """A `StepSink` that keeps every step of a batch, for writing logs when it ends.

    Args:
        kinematics: when given, the arms' joint angles are kept too (for the
            Foxglove link transforms).
    """

    def __init__(self, kinematics: Any = None):
        self.kin = kinematics
        self.batches: list[StepBatch] = []
        self.joints: list[Arr] = []

    def __call__(self, rec: StepBatch) -> None:
        self.batches.append(rec)
        if self.kin is not None:
            self.joints.append(self.kin.joints(rec.idx))

    def table(self) -> StepTable:
        """All kept steps, grouped by approach and in step order."""
        return StepTable(self.batches, self.joints)


class StepTable:
    """The steps of a batch in three blocks, the rows of each approach contiguous, in step order.

    `moving` (N, 16) holds t and the numbers that change at every step
    (`MOVING_FIELDS`), `targets` (N, 6) the nominal and true positions, `ids`
    (N, 2) the nominal and true bolt ids: the step record's numbers in its
    field order, so an approach's rows go to the log writer as they are
    (`rows`). Each block is one concatenation and one reordering copy.
    """

    def __init__(self, batches: list[StepBatch], joints: list[Arr]):
        cat = np.concatenate
        sizes = [len(b.idx) for b in batches]
        n = sum(sizes)
        idx = cat([b.idx for b in batches]) if batches else np.zeros(0, dtype=np.int64)
        i = np.repeat(np.array([b.i for b in batches], dtype=np.int64), sizes)
        # the batches come in step order, so a stable sort by approach keeps it in each
        order = np.argsort(idx, kind="stable")
        self.idx, self.i = idx[order], i[order]
        moving, targets = np.empty((n, 16)), np.empty((n, 6))
        ids = np.empty((n, 2), dtype=np.int64)
        if batches:
            moving[:, 0] = np.repeat(np.array([b.t for b in batches], dtype=float), sizes)
            col = 1
            for name in MOVING_FIELDS[1:]:
                w = _WIDTH[name]
                parts = [getattr(b, name) for b in batches]
                cat([p.reshape(-1, w) for p in parts], out=moving[:, col:col + w])
                col += w
            cat([b.nominal for b in batches], out=targets[:, :3])
            cat([b.true for b in batches], out=targets[:, 3:])
            cat([b.nominal_id for b in batches], out=ids[:, 0])
            cat([b.true_id for b in batches], out=ids[:, 1])
        self.moving, self.targets, self.ids = moving[order], targets[order], ids[order]
        self._changed = cat([b.changed for b in batches])[order] if batches else \
            np.zeros(0, dtype=bool)
        self.q = cat(joints)[order] if joints else None
        self._bounds = np.searchsorted(self.idx, np.arange(int(idx.max()) + 2)) if n else \
            np.zeros(1, dtype=np.int64)

    def span(self, first: int, last: int) -> slice:
        """The rows of approaches first..last (inclusive), one contiguous range."""
        return slice(int(self._bounds[first]), int(self._bounds[last + 1]))

    def _rows(self, approach: int) -> slice:
        return self.span(approach, approach)

    def rows(self, approach: int) -> tuple[Arr, Arr, IntArr]:
        """One approach's (moving, targets, ids) blocks, as `write_step_rows` takes them."""
        r = self._rows(approach)
        return self.moving[r], self.targets[r], self.ids[r]

    def steps(self, approach: int) -> IntArr:
        """The step indices of one approach's rows."""
        return self.i[self._rows(approach)]

    def approach(self, approach: int) -> tuple[list[np.ndarray], IntArr]:
        """One approach's record columns (in `write_steps` order) and its step indices."""
        m, g, ids = self.rows(approach)
        return [m[:, 0], m[:, 1:4], m[:, 4:7], m[:, 7:10], m[:, 10:13], m[:, 13], m[:, 14],
                m[:, 15], ids[:, 0], g[:, :3], ids[:, 1], g[:, 3:]], self.steps(approach)

    def changed(self, approach: int) -> NDArray[np.bool_]:
        """Where the nominal bolt changed (the first step counts as a change)."""
        return np.asarray(self._changed[self._rows(approach)], dtype=bool)

    def joints(self, approach: int) -> Arr:
        """Joint angles at each step of one approach (kept only with kinematics)."""
        assert self.q is not None, "joint angles were not kept"
        return self.q[self._rows(approach)]
