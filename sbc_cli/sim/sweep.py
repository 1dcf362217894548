"""`simulate()`: the sweep of docs/model.md §4 over conditions, sets and policies.

A work unit is one (condition, set): it draws the set's initial condition
once and runs every selected policy from it, writing one MCAP log per
policy. Units run through an `Executor` (serial, or a process pool; the
interface lets a distributed executor be plugged in) and depend only on
(seed, condition, set), so the result is the same for any subset and any
number of workers. The manifest records what was planned and what was
written. This module owns the sweep's bookkeeping and files, not the math.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing as mp
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from sbc_cli import __version__
from sbc_cli.config import Config
from sbc_cli.errors import ConfigError, OutputExistsError
from sbc_cli.model.policies import resolve_policy
from sbc_cli.runs.atomic import write_text
from sbc_cli.sim.approach import IntentSource
from sbc_cli.sim.calibration import Calibration, calibrate
from sbc_cli.sim.design import Condition, all_conditions
from sbc_cli.sim.tracking import TrackingStats
from sbc_cli.sim.unit import (
    KeepSteps,
    TrialRecord,
    WorkUnit,
    chunk_units,
    intent_source,
    log_relpath,
    run_unit,
    run_units,
    scene_for,
)

__all__ = [
    "Executor",
    "SerialExecutor",
    "ProcessExecutor",
    "WorkUnit",
    "TrialRecord",
    "SweepResult",
    "simulate",
    "log_relpath",
    "run_unit",
    "run_units",
    "INTENT_MODELS",
]

INTENT_MODELS = ("injected", "inferred")


class Executor(Protocol):
    """Runs work units; results may arrive in any order."""

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]: ...


class SerialExecutor:
    """Runs units one after another in this process."""

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        for item in items:
            yield fn(item)


class ProcessExecutor:
    """Runs units in `jobs` spawned worker processes (each keeps its own scene)."""

    def __init__(self, jobs: int):
        self.jobs = jobs

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        ctx = mp.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=self.jobs, mp_context=ctx) as pool:
            futures = [pool.submit(fn, item) for item in items]
            try:
                for fut in cf.as_completed(futures):
                    yield fut.result()
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise


@dataclass
class SweepResult:
    """What `simulate()` did."""

    out: Path
    manifest: Path
    calibration: Calibration
    trials: list[TrialRecord] = field(default_factory=list)
    elapsed_s: float = 0.0

    @property
    def n_approaches(self) -> int:
        return sum(len(t.outcomes) for t in self.trials)

    @property
    def n_steps(self) -> int:
        return sum(t.n_steps for t in self.trials)

    def success_rates(self) -> dict[str, float]:
        """Fraction of successful approaches per policy."""
        rates: dict[str, list[int]] = {}
        for t in self.trials:
            rates.setdefault(t.policy, []).extend(int(o == "success") for o in t.outcomes)
        return {p: float(np.mean(v)) for p, v in rates.items()}

    @property
    def bytes_per_approach(self) -> float:
        """Log bytes written per approach (0 when nothing was written)."""
        return sum(t.size for t in self.trials) / self.n_approaches if self.n_approaches else 0.0
    def tracking(self) -> TrackingStats:
        """How closely the tip followed its commands over every written trial."""
        return TrackingStats.combine(TrackingStats.from_dict(t.tracking) for t in self.trials
                                     if t.tracking)

    def summary(self) -> dict[str, Any]:
        return {"out": str(self.out), "trials": len(self.trials),
                "approaches": self.n_approaches, "steps": self.n_steps,
                "bytes_per_approach": round(self.bytes_per_approach, 1),
                "elapsed_s": round(self.elapsed_s, 3), "success_rate": self.success_rates(),
                "tracking": self.tracking().summary(),
                "calibration": self.calibration.to_dict()}


def simulate(out: str | Path, config: Config, sets: int = 100, seed: int = 0,
             conditions: list[Condition] | None = None,
             policies: tuple[str, ...] = ("positive", "negative", "bell"), jobs: int = 1,
             foxglove: bool = False, intent_model: str = "injected", force: bool = False,
             executor: Executor | None = None,
             progress: Callable[[int, int], None] | None = None,
             metrics: bool = False, keep_steps: str = "all") -> SweepResult:
    """Run a sweep and write its logs and manifest into `out`.

    Args:
        out: the run folder (created); refused if it holds a manifest and not force.
        config: the validated config.
        sets: sets per condition (the paper: 100).
        seed: the sweep seed; every random stream derives from it.
        conditions: the conditions to run (default all 36).
        policies: policy names (built-in, entry point or module:function).
        jobs: worker processes when no executor is given (1 = in this process).
        foxglove: also write Foxglove 3D channels.
        intent_model: "injected" (the paper's) or "inferred" (docs/model.md §3 front end).
        force: overwrite an existing sweep folder's manifest and logs.
        executor: a custom Executor (overrides jobs).
        progress: called with (units done, units total) after each unit.
        metrics: also compute each log's metrics rows in the simulating process
            (`TrialRecord.metrics`, the same `session_metrics` as `sbc metrics`).
        keep_steps: which approaches keep their step records: all, none, failures,
            sample:N or failures+sample:N (docs/log-format.md).
    """
    t_start = time.perf_counter()
    KeepSteps.parse(keep_steps)
    if sets < 1:
        raise ConfigError(f"--sets must be >= 1, got {sets}")
    if intent_model not in INTENT_MODELS:
        raise ConfigError(f"intent model must be one of {', '.join(INTENT_MODELS)}")
    for name in policies:
        resolve_policy(name)
    if len(set(policies)) != len(policies):
        raise ConfigError("a policy is listed twice")
    conds = sorted(set(conditions)) if conditions else all_conditions(config)
    n_i, n_a = len(config.trial.intent_levels_s), len(config.trial.autonomy_levels_m)
    for c in conds:
        if not (0 <= c.intent_level < n_i and 0 <= c.autonomy_level < n_a):
            raise ConfigError(f"condition {c.label} is outside the config's levels")
    out_dir = Path(out)
    manifest_path = out_dir / "manifest.json"
    if manifest_path.exists() and not force:
        raise OutputExistsError(f"{manifest_path}: a sweep is already there; use --force")
    out_dir.mkdir(parents=True, exist_ok=True)

    scene = scene_for(config)
    bolts = np.asarray(scene.bolts, dtype=float)
    home_tip = np.asarray(scene.home_tip, dtype=float)
    cal_seed = seed + config.estimate.calibration_seed_offset

    def intent_factory(cond: Condition, s: int) -> IntentSource:
        return intent_source(intent_model, config, bolts, cal_seed, cond, s)

    cal = calibrate(config, bolts, home_tip, seed, intent_factory)

    units = [WorkUnit(condition=c, set_index=s, policies=tuple(policies),
                      config_json=config.to_json(), seed=seed, out=str(out_dir),
                      calibration=cal.to_dict(), foxglove=foxglove, intent_model=intent_model,
                      metrics=metrics, keep_steps=keep_steps)
             for c in conds for s in range(sets)]
    planned = [{"path": log_relpath(u.condition, u.set_index, p), "policy": p,
                "intent_level": u.condition.intent_level,
                "autonomy_level": u.condition.autonomy_level, "set": u.set_index}
               for u in units for p in u.policies]
    manifest: dict[str, Any] = {
        "format": "sbc-sweep", "format_version": "1", "tool_version": __version__,
        "complete": False, "seed": seed, "sets": sets, "policies": list(policies),
        "conditions": [c.label for c in conds], "intent_model": intent_model,
        "config": config.to_dict(), "config_digest": config.digest(),
        "calibration": cal.to_dict(), "bolts": bolts.tolist(), "home_tip": home_tip.tolist(),
        "planned": planned, "written": [],
    }
    write_text(manifest_path, json.dumps(manifest, indent=1))

    if executor is None:
        executor = SerialExecutor() if jobs <= 1 else ProcessExecutor(jobs)
    result = SweepResult(out=out_dir, manifest=manifest_path, calibration=cal)
    done = 0
    try:
        # A unit's logs do not depend on the batch it runs in (sbc_cli.sim.unit).
        # At least four batches per worker, so that the workers share the load evenly.
        parts = 4 * int(getattr(executor, "jobs", 1))
        for records in executor.map_unordered(run_units, chunk_units(units, parts)):
            result.trials.extend(records)
            done += len(records) // len(policies)
            if progress is not None:
                progress(done, len(units))
    finally:
        result.trials.sort(key=lambda r: r.path)
        manifest["written"] = [r.manifest_entry() for r in result.trials]
        manifest["complete"] = len(result.trials) == len(planned)
        manifest["tracking"] = {"mode": config.trial.mode, **result.tracking().to_dict()}
        result.elapsed_s = time.perf_counter() - t_start
        manifest["elapsed_s"] = round(result.elapsed_s, 3)
        write_text(manifest_path, json.dumps(manifest, indent=1))
    return result
