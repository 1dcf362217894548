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

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sbc_cli.config import Config, config_from_dict
from sbc_cli.logs.writer import SessionLogWriter
from sbc_cli.model.policies import resolve_policy
from sbc_cli.sim.approach import InjectedIntent, IntentSource, run_approach
from sbc_cli.sim.calibration import Calibration
from sbc_cli.sim.design import STREAM_SET, Condition, draw_set, stream

__all__ = ["WorkUnit", "TrialRecord", "run_unit", "log_relpath", "scene_for", "intent_source"]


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


def _foxglove_scene(scene: Any) -> Any:
    """The Foxglove messages of a MICO scene (needs the teleop extra)."""
    from sbc_cli.logs.foxglove import FoxgloveScene
    from sbc_cli.scene.visuals import mico_visuals

    return FoxgloveScene(*mico_visuals(scene))


def run_unit(unit: WorkUnit) -> list[TrialRecord]:
    """Run every policy of one (condition, set) and write their logs."""
    config = config_from_dict(json.loads(unit.config_json))
    scene = scene_for(config)
    bolts = np.asarray(scene.bolts, dtype=float)
    cond = unit.condition
    tau, offset = cond.tau(config), cond.offset(config)
    draw = draw_set(stream(unit.seed, STREAM_SET, cond.intent_level, cond.autonomy_level,
                           unit.set_index), config, bolts, tau, offset)
    cal = Calibration(reading=unit.calibration["reading"],
                      sigma_n=tuple(unit.calibration["sigma_n"]),
                      sigma_a=tuple(unit.calibration["sigma_a"]), sets=unit.calibration["sets"])
    est = cal.estimates(cond)
    dt_ns = round(1e9 / config.trial.rate_hz)
    records = []
    fox = _foxglove_scene(scene) if unit.foxglove else None
    for name in unit.policies:
        policy = resolve_policy(name)
        rel = log_relpath(cond, unit.set_index, name)
        path = Path(unit.out) / rel
        meta = {
            "source": "sbc simulate", "policy": name, "intent_level": cond.intent_level,
            "autonomy_level": cond.autonomy_level, "intent_tau_s": tau,
            "autonomy_offset_m": offset, "set": unit.set_index, "seed": unit.seed,
            "theta_deg": float(np.degrees(draw.Theta)), "sigma_n": est.sigma_n,
            "sigma_a": est.sigma_a, "intent_model": unit.intent_model, "mode": config.trial.mode,
            "rate_hz": config.trial.rate_hz, "success_radius": config.trial.success_radius,
            "bolts": bolts.tolist(), "config": config.to_json(), "config_digest": config.digest(),
        }
        intent = intent_source(unit.intent_model, config, bolts, unit.seed, cond,
                                unit.set_index)
        outcomes, n_steps = [], 0
        clock = 0
        with SessionLogWriter(path, meta, foxglove=fox) as log:
            for k, plan in enumerate(draw.plans):
                t0 = clock
                true = {"x": float(plan.true[0]), "y": float(plan.true[1]),
                        "z": float(plan.true[2])}
                log.approach_event(t0, {"approach": k, "event": "start", "bolt": plan.bolt,
                                        "t": 0.0, "true": true, "outcome": None,
                                        "duration": None})

                def sink(i: int, t: float, tip: Any, x: Any, y: Any, m: Any, alpha: float,
                         ci: float, ca: float, nid: int, npos: Any, t0: int = t0,
                         log: Any = log, k: int = k, plan: Any = plan) -> None:
                    ns = t0 + i * dt_ns
                    log.write_step(ns, k, t, tip, x, y, m, alpha, ci, ca, nid, npos, plan.bolt,
                                   plan.true)
                    if log.foxglove is not None:
                        log.transforms(ns, scene.joint_positions())

                def nominal_changed(i: int, nid: int, t0: int = t0, log: Any = log,
                                    plan: Any = plan) -> None:
                    if log.foxglove is not None:
                        log.scene_update(t0 + i * dt_ns, plan.perceived[nid], plan.true)

                res = run_approach(scene, plan, policy, est, config, intent,
                                   approach_index=k, sink=sink, policy_name=name,
                                   on_nominal_change=nominal_changed)
                end = t0 + (res.n_steps - 1) * dt_ns
                log.approach_event(end, {"approach": k, "event": "end", "bolt": plan.bolt,
                                         "t": res.duration, "true": true,
                                         "outcome": res.outcome, "duration": res.duration})
                outcomes.append(res.outcome)
                n_steps += res.n_steps
                clock = end + dt_ns
        data = path.read_bytes()
        records.append(TrialRecord(path=rel, policy=name, intent_level=cond.intent_level,
                                   autonomy_level=cond.autonomy_level, set=unit.set_index,
                                   outcomes=tuple(outcomes), n_steps=n_steps, size=len(data),
                                   sha256=hashlib.sha256(data).hexdigest()))
    return records
