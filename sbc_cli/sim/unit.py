"""What one work unit of a sweep computes and writes.

A work unit is one (condition, set): it draws the set's initial condition
once, runs every selected policy from it and writes one MCAP log per policy,
returning a `TrialRecord` (path, outcomes, size, SHA-256) per log. It depends
only on (seed, condition, set) and the config, never on which worker runs it
or what else runs, so any executor gives the same bytes. This module owns the
unit's computation and its log files; the sweep's orchestration (planning,
manifest, executors, resume) lives in `sbc_cli.sim.sweep` and must not be
done here.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sbc_cli.config import Config, config_from_dict
from sbc_cli.errors import ConfigError
from sbc_cli.logs.writer import SessionLogWriter, StagedSteps, session_metadata
from sbc_cli.metrics.compute import approach_summary
from sbc_cli.model.policies import resolve_policy
from sbc_cli.scene.kinematics import chain_for
from sbc_cli.sim.approach import InjectedIntent, IntentSource
from sbc_cli.sim.calibration import Calibration
from sbc_cli.sim.design import STREAM_SET, Condition, draw_set, stream
from sbc_cli.sim.engine import (
    ApproachSpec,
    Engine,
    Kinematics,
    MoverKinematics,
    Outcome,
    StepRecorder,
    StepTable,
)

__all__ = ["WorkUnit", "TrialRecord", "run_unit", "run_units", "chunk_units", "kinematics_for",
           "log_relpath", "scene_for", "intent_source", "BATCH_APPROACHES", "KeepSteps"]


@dataclass(frozen=True)
class WorkUnit:
    """One (condition, set) of a sweep, with what a worker needs to run it."""

    condition: Condition
    set_index: int
    policies: tuple[str, ...]
    config_json: str
    seed: int
    out: str
    calibration: dict[str, Any]
    foxglove: bool
    intent_model: str
    # also reduce each log to its metrics rows in this process (`TrialRecord.metrics`)
    metrics: bool = False
    # which approaches' step records the log keeps (`KeepSteps.parse`)
    keep_steps: str = "all"


@dataclass(frozen=True)
class KeepSteps:
    """Which approaches keep their `/sbc/step` records (docs/log-format.md).

    Spelled `all` (the default), `none`, `failures` (approaches that did not
    succeed), `sample:N` (every approach of the sets whose index is a multiple
    of N) or `failures+sample:N`. An approach without its steps keeps its
    start and end events, and the end event carries its measures.
    """

    everything: bool = True
    failures: bool = False
    every: int = 0

    @classmethod
    def parse(cls, text: str) -> KeepSteps:
        parts = [p.strip() for p in text.split("+")]
        if parts == ["all"]:
            return cls()
        if parts == ["none"]:
            return cls(everything=False)
        failures, every = False, 0
        for part in parts:
            if part == "failures" and not failures:
                failures = True
            elif part.startswith("sample:") and not every and part[7:].isdigit() \
                    and int(part[7:]) >= 1:
                every = int(part[7:])
            else:
                raise ConfigError(f"--keep-steps {text!r}: use all, none, failures, sample:N "
                                  "(N >= 1) or failures+sample:N")
        return cls(everything=False, failures=failures, every=every)

    def keeps(self, set_index: int, outcome: str) -> bool:
        """Whether an approach of set `set_index` that ended `outcome` keeps its steps."""
        return (self.everything or (self.failures and outcome != "success")
                or (self.every > 0 and set_index % self.every == 0))


@dataclass(frozen=True)
class TrialRecord:
    """One written log: what it holds and its checksum."""

    path: str
    policy: str
    intent_level: int
    autonomy_level: int
    set: int
    outcomes: tuple[str, ...]
    n_steps: int
    size: int
    sha256: str
    tracking: dict[str, Any] = field(default_factory=dict)
    # The log's per-approach metrics rows (`sbc_cli.metrics.compute.session_metrics` of the
    # steps just written), when the unit asked for them; not part of the manifest.
    metrics: tuple[dict[str, Any], ...] = field(default=(), compare=False, repr=False)

    def manifest_entry(self) -> dict[str, Any]:
        """The record as the manifest lists it (without the metrics rows)."""
        return {k: (list(v) if k == "outcomes" else v) for k, v in self.__dict__.items()
                if k != "metrics"}


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def log_relpath(condition: Condition, set_index: int, policy: str) -> str:
    """Where a trial's log goes inside the sweep folder."""
    return f"logs/{condition.label}/set{set_index:04d}_{_safe(policy)}.mcap"


# One scene per worker process, reused across units (building it costs ~ms).
_SCENES: dict[tuple[str, str], Any] = {}


def scene_for(config: Config) -> Any:
    from sbc_cli.scene.mico import MicoScene

    key = (json.dumps(config.to_dict()["scene"], sort_keys=True), config.trial.mode)
    scene = _SCENES.get(key)
    if scene is None:
        scene = MicoScene(config.scene, mode=config.trial.mode, dt=config.dt,
                          substeps=config.trial.dynamic_substeps,
                          max_turn_rate=config.scene.max_turn_rate)
        _SCENES[key] = scene
    return scene


def intent_source(intent_model: str, config: Config, bolts: np.ndarray, seed: int,
                   condition: Condition, set_index: int) -> IntentSource:
    """The robot's intent front end for one set: injected (the paper's) or inferred."""
    if intent_model == "injected":
        return InjectedIntent()
    from sbc_cli.sim.inferred import InferredIntent

    return InferredIntent(config, bolts, seed, condition, set_index)


# Our choice, measured (docs/engine.md): about 200 approaches share a batch,
# enough to spread the batched arithmetic's per-call cost thin while the step
# records held until a batch ends stay some tens of MB.
BATCH_APPROACHES = 216


def chunk_units(units: Sequence[WorkUnit], parts: int = 1) -> list[list[WorkUnit]]:
    """Consecutive units grouped into batches of about `BATCH_APPROACHES` approaches.

    With `parts`, batches are small enough that there are at least that many
    (when there are enough units), so that parallel workers share the load.

    A unit's logs do not depend on the batch it runs in, so any grouping
    gives the same bytes; dynamic-mode units run alone (each arm keeps its
    own physics world).
    """
    total = sum(len(u.policies) * 6 for u in units)
    limit = min(BATCH_APPROACHES, max(1, -(-total // max(parts, 1))))
    chunks: list[list[WorkUnit]] = []
    size = 0
    for u in units:
        n = len(u.policies) * 6
        cfg = json.loads(u.config_json)
        single = cfg.get("trial", {}).get("mode") == "dynamic"
        last = chunks[-1][-1] if chunks else None
        if (last is None or single or size + n > limit
                or last.config_json != u.config_json):
            chunks.append([u])
            size = n
        else:
            chunks[-1].append(u)
            size += n
    return chunks


def _foxglove_scene(scene: Any) -> Any:
    """The Foxglove messages of a MICO scene (needs the teleop extra)."""
    from sbc_cli.logs.foxglove import FoxgloveScene
    from sbc_cli.scene.visuals import mico_visuals

    return FoxgloveScene(*mico_visuals(scene))


def run_unit(unit: WorkUnit) -> list[TrialRecord]:
    """Run every policy of one (condition, set) and write their logs."""
    return run_units([unit])


@dataclass
class _Trial:
    """One log to write: a unit's policy and the engine rows of its approaches."""

    unit: WorkUnit
    policy: str
    rows: list[int]
    meta: dict[str, Any]
    plans: tuple[Any, ...]


def run_units(units: Sequence[WorkUnit]) -> list[TrialRecord]:
    """Run several units in one lockstep batch and write their logs (same bytes as one by one)."""
    if not units:
        return []
    if len({u.config_json for u in units}) != 1:
        return [r for u in units for r in run_units([u])]
    config = config_from_dict(json.loads(units[0].config_json))
    scene = scene_for(config)
    bolts = np.asarray(scene.bolts, dtype=float)
    specs: list[ApproachSpec] = []
    trials: list[_Trial] = []
    config_text = (config.to_json(), config.digest())  # the same for every trial
    for unit in units:
        cond = unit.condition
        tau, offset = cond.tau(config), cond.offset(config)
        draw = draw_set(stream(unit.seed, STREAM_SET, cond.intent_level, cond.autonomy_level,
                               unit.set_index), config, bolts, tau, offset)
        cal = Calibration(reading=unit.calibration["reading"],
                          sigma_n=tuple(unit.calibration["sigma_n"]),
                          sigma_a=tuple(unit.calibration["sigma_a"]),
                          sets=unit.calibration["sets"])
        est = cal.estimates(cond)
        for name in unit.policies:
            policy = resolve_policy(name)
            rows = []
            for plan in draw.plans:
                intent = (None if unit.intent_model == "injected" else
                          intent_source(unit.intent_model, config, bolts, unit.seed, cond,
                                        unit.set_index))
                rows.append(len(specs))
                specs.append(ApproachSpec(plan, policy, est, name, intent))
            trials.append(_Trial(unit, name, rows, _metadata(unit, name, config, draw.Theta,
                                                              est, tau, offset, bolts,
                                                              config_text), draw.plans))
    foxglove = any(u.foxglove for u in units)
    kin = kinematics_for(config, len(specs))
    recorder = StepRecorder(kin if foxglove else None)
    engine = Engine(config, specs, kin)
    outcomes = engine.run(recorder)
    steps = recorder.table()
    return [_write_trial(t, steps, outcomes, config, scene, engine.tracking(t.rows).to_dict())
            for t in trials]


def _metadata(unit: WorkUnit, name: str, config: Config, Theta: float, est: Any, tau: float,
              offset: float, bolts: np.ndarray, config_text: tuple[str, str]) -> dict[str, Any]:
    cond = unit.condition
    return {
        "source": "sbc simulate", "policy": name, "intent_level": cond.intent_level,
        "autonomy_level": cond.autonomy_level, "intent_tau_s": tau,
        "autonomy_offset_m": offset, "set": unit.set_index, "seed": unit.seed,
        "theta_deg": float(np.degrees(Theta)), "sigma_n": est.sigma_n,
        "sigma_a": est.sigma_a, "intent_model": unit.intent_model, "mode": config.trial.mode,
        "engine": config.engine.kinematics if config.trial.mode == "kinematic" else "pybullet",
        "rate_hz": config.trial.rate_hz, "success_radius": config.trial.success_radius,
        "bolts": bolts.tolist(), "config": config_text[0], "config_digest": config_text[1],
    }


def _write_trial(trial: _Trial, steps: StepTable, outcomes: list[Outcome], config: Config,
                 scene: Any, tracking: dict[str, Any]) -> TrialRecord:
    unit, name = trial.unit, trial.policy
    cond = unit.condition
    rel = log_relpath(cond, unit.set_index, name)
    path = Path(unit.out) / rel
    dt_ns = round(1e9 / config.trial.rate_hz)
    fox = _foxglove_scene(scene) if unit.foxglove else None
    rule = KeepSteps.parse(unit.keep_steps)
    keep = [rule.keeps(unit.set_index, outcomes[r].outcome) for r in trial.rows]
    ended = [outcomes[r] for r in trial.rows]
    rows = (_metrics_rows(trial, steps, ended, config, path)
            if unit.metrics or not all(keep) else ())
    events = _events(trial, ended, keep, rows, dt_ns)
    with SessionLogWriter(path, trial.meta, foxglove=fox) as log:
        if unit.foxglove:
            for k, (row, plan) in enumerate(zip(trial.rows, trial.plans, strict=True)):
                start_ns, start, end_ns, end = events[k]
                log.approach_event(start_ns, start)
                if keep[k]:
                    ns = start_ns + steps.steps(row) * dt_ns
                    _write_foxglove_steps(log, k, ns.tolist(), steps.approach(row)[0],
                                          steps.changed(row), steps.joints(row), plan)
                log.approach_event(end_ns, end)
        else:  # every message of the trial laid out and added as one block
            log.write_approaches(events, _stage_steps(log, trial, steps, keep, ended, dt_ns)
                                 if any(keep) else None)
    for k, kept in enumerate(keep):
        if not kept:  # as `sbc metrics` reads it back from the summary
            rows[k]["derived"] = ",".join(d for d in (rows[k]["derived"], "summary") if d)
    return TrialRecord(path=rel, policy=name, intent_level=cond.intent_level,
                       autonomy_level=cond.autonomy_level, set=unit.set_index,
                       outcomes=tuple(o.outcome for o in ended),
                       n_steps=sum(o.n_steps for o in ended), size=log.size,
                       sha256=log.sha256(),
                       metrics=rows if unit.metrics else (), tracking=tracking)


def _events(trial: _Trial, ended: list[Outcome], keep: list[bool],
            rows: tuple[dict[str, Any], ...], dt_ns: int
            ) -> list[tuple[int, dict[str, Any], int, dict[str, Any]]]:
    """Each approach's (start log time, start event, end log time, end event).

    The trial's clock starts at 0 and runs on through its approaches, each
    one control period after the previous one's last step; an approach
    without its steps carries its measures in the end event (`summary`).
    """
    out = []
    clock = 0
    for k, (plan, o) in enumerate(zip(trial.plans, ended, strict=True)):
        true = {"x": float(plan.true[0]), "y": float(plan.true[1]), "z": float(plan.true[2])}
        start = {"approach": k, "event": "start", "bolt": plan.bolt, "t": 0.0, "true": true,
                 "outcome": None, "duration": None}
        end_ns = clock + (o.n_steps - 1) * dt_ns
        end = {"approach": k, "event": "end", "bolt": plan.bolt, "t": o.duration, "true": true,
               "outcome": o.outcome, "duration": o.duration, **o.end_record()}
        if not keep[k]:
            end["summary"] = approach_summary(rows[k])
        out.append((clock, start, end_ns, end))
        clock = end_ns + dt_ns
    return out


def _stage_steps(log: SessionLogWriter, trial: _Trial, steps: StepTable, keep: list[bool],
                 ended: list[Outcome], dt_ns: int) -> StagedSteps:
    """The step records of a trial's kept approaches, laid out at once (one contiguous range
    of the step table), at the log times the trial's clock gives them."""
    span = steps.span(trial.rows[0], trial.rows[-1])
    counts = [len(steps.steps(row)) for row in trial.rows]
    starts = np.cumsum([0, *(o.n_steps for o in ended[:-1])]) * dt_ns  # each approach's clock
    which = np.repeat(np.arange(len(counts)), counts)
    ns = starts[which] + steps.i[span] * dt_ns
    blocks = [ns, steps.moving[span], steps.targets[span], steps.ids[span]]
    if not all(keep):
        pick = np.repeat(np.array(keep), counts)
        which, blocks = which[pick], [b[pick] for b in blocks]
    return log.stage_steps(which, *blocks)


def _metrics_rows(trial: _Trial, steps: StepTable, outcomes: list[Outcome], config: Config,
                  path: Path) -> tuple[dict[str, Any], ...]:
    """The log's metrics from the steps in memory: the very arrays the log's JSON holds
    (repr round-trips), through the same `session_metrics` as `sbc metrics`.

    A trial's approaches are consecutive rows of the batch, so its steps are
    one contiguous range of the step table's blocks.
    """
    from sbc_cli.logs.reader import ApproachInfo, Session
    from sbc_cli.metrics.compute import session_metrics

    r = steps.span(trial.rows[0], trial.rows[-1])
    assert trial.rows == list(range(trial.rows[0], trial.rows[-1] + 1))
    moving, targets, ids = steps.moving[r], steps.targets[r], steps.ids[r]
    counts = [len(steps.steps(row)) for row in trial.rows]

    def col(block: np.ndarray, a: int, b: int) -> np.ndarray:
        return np.ascontiguousarray(block[:, a] if b == a + 1 else block[:, a:b])

    infos = [ApproachInfo(index=k, bolt=plan.bolt, outcome=out.outcome, duration=out.duration)
             for k, (plan, out) in enumerate(zip(trial.plans, outcomes, strict=True))]
    session = Session(path=path, metadata=session_metadata(trial.meta), t=col(moving, 0, 1),
                      tip=col(moving, 1, 4), x=col(moving, 4, 7), y=col(moving, 7, 10),
                      m=col(moving, 10, 13), alpha=col(moving, 13, 14),
                      true=col(targets, 3, 6), nominal=col(targets, 0, 3),
                      true_id=ids[:, 1].astype(float),
                      segment=np.repeat(np.arange(len(counts), dtype=np.int64), counts),
                      approaches=infos, nominal_id=ids[:, 0].astype(float))
    rows, _ = session_metrics(session, config)
    return tuple(rows)


def _write_foxglove_steps(log: SessionLogWriter, k: int, ns: list[int], cols: list[Any],
                          changed: np.ndarray, joints: np.ndarray, plan: Any) -> None:
    """Steps with the Foxglove channels: the targets where the nominal bolt changes, the step
    record, then the arm's transforms (the order of a live session's log)."""
    for j, stamp in enumerate(ns):
        if changed[j]:
            log.scene_update(stamp, plan.perceived[int(cols[8][j])], plan.true)
        log.write_steps([stamp], k, [c[j:j + 1] for c in cols])
        log.transforms(stamp, joints[j])


# Arms per worker process, reused across batches (building a scene costs ~ms).
_DYNAMIC: dict[tuple[str, str], list[Any]] = {}


def kinematics_for(config: Config, n: int) -> Kinematics:
    """The arms of `n` approaches as the config asks: numpy or PyBullet IK, or dynamic PyBullet."""
    from sbc_cli.scene.kinematics import ArmBatch, NumpyIK, PyBulletIK
    from sbc_cli.scene.mico import MicoScene

    scene = config.scene
    if config.trial.mode == "dynamic":
        key = (json.dumps(config.to_dict()["scene"], sort_keys=True), str(config.dt))
        pool = _DYNAMIC.setdefault(key, [])
        while len(pool) < n:
            pool.append(MicoScene(scene, mode="dynamic", dt=config.dt,
                                  substeps=config.trial.dynamic_substeps,
                                  max_turn_rate=scene.max_turn_rate))
        return MoverKinematics(pool[:n])
    chain = chain_for(scene.tool_length)
    ik: Any = (NumpyIK(chain) if config.engine.kinematics == "numpy"
               else PyBulletIK(scene_for(config)))
    return ArmBatch(chain, scene.home_q, n, ik, config.dt, scene.max_turn_rate)
