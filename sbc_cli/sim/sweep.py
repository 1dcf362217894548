"""`simulate()`: the sweep of docs/model.md §4 over conditions, sets and policies.

A work unit is one (condition, set): it draws the set's initial condition
once and runs every selected policy from it, writing one MCAP log per
policy (`sbc_cli.sim.unit`). Units run through an `Executor`
(`sbc_cli.sim.executors`: this process, worker processes or a Dask
cluster) and depend only on (seed, condition, set), so the result is the
same for any subset, shard and number of workers. This module owns the
orchestration around the units: the plan, the manifest (its header written
atomically through the run folder when the run starts and when it ends; its
record of written logs appended to as each batch of units finishes and
compacted at the end, docs/log-format.md), resuming (finished logs verified
by SHA-256, only the rest run), shards of a plan (`--shard I/N`), and
stopping (SIGINT or SIGTERM keep the finished units and name the resume
command; temporary files are removed). The parent holds no finished log as a
Python object: `SweepResult` keeps counts, the tracking summary and, with
`metrics=True`, the logs' metrics rows in a `RowSpool` on disk;
`SweepResult.trials` reads the records back when asked. What an existing
run folder means (refused, `--force`, `--resume`) is decided by
`sbc_cli.files.lifecycle`. It must not compute a unit itself.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sbc_cli import __version__
from sbc_cli.config import Config
from sbc_cli.errors import ConfigError, OutputError, RunInterruptedError, Status
from sbc_cli.files.lifecycle import (
    DERIVED_OUTPUTS,
    RUN,
    OutputFolder,
    prepare_output,
    resumable_manifest,
)
from sbc_cli.files.manifest import MANIFEST_FORMAT, MANIFEST_VERSION, read_manifest, verify_run
from sbc_cli.model.names import INTENT_MODELS
from sbc_cli.model.policies import canonical_policy_name
from sbc_cli.sim.approach import IntentSource
from sbc_cli.sim.calibration import Calibration, calibrate
from sbc_cli.sim.defaults import resolve_jobs
from sbc_cli.sim.design import Condition, all_conditions
from sbc_cli.sim.executors import (
    DaskExecutor,
    Executor,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
)
from sbc_cli.sim.rows import RowSpool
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
    "DaskExecutor",
    "make_executor",
    "WorkUnit",
    "TrialRecord",
    "SweepResult",
    "Shard",
    "simulate",
    "resume_options",
    "log_relpath",
    "run_unit",
    "run_units",
    "INTENT_MODELS",
    "RUN_OUTPUTS",
]

RUN_OUTPUTS = DERIVED_OUTPUTS
"""Files other commands write at the top of a run folder; --force removes them with the run
(`sbc_cli.files.lifecycle.DERIVED_OUTPUTS`)."""

# What must be the same for --resume to continue a run (and for sbc merge to join shards).
_SAME_KEYS = ("seed", "sets", "policies", "conditions", "intent_model", "config_digest",
              "keep_steps", "foxglove", "shard", "plan_digest")


@dataclass(frozen=True)
class Shard:
    """Part `index` (0-based) of `count` of a plan: every count-th unit from index."""

    index: int
    count: int

    @classmethod
    def parse(cls, text: str) -> Shard:
        """'I/N' with 0 <= I < N (array jobs: I = $SLURM_ARRAY_TASK_ID)."""
        try:
            i, n = (int(v) for v in str(text).split("/"))
        except ValueError:
            raise ConfigError(f"--shard {text!r}: use I/N, e.g. 0/4") from None
        if not (n >= 1 and 0 <= i < n):
            raise ConfigError(f"--shard {text!r}: need 0 <= I < N")
        return cls(i, n)

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"


@dataclass
class SweepResult:
    """What `simulate()` did: counts and summaries, not a record per log (see `trials`)."""

    out: Path
    manifest: Path
    calibration: Calibration
    elapsed_s: float = 0.0
    resumed: int = 0
    """Logs kept from an earlier, interrupted run of the same plan (verified by SHA-256)."""
    planned: int = 0
    """Logs the plan (or this shard of it) holds."""
    written: int = 0
    """Logs written, kept ones included."""
    n_approaches: int = 0
    n_steps: int = 0
    bytes: int = 0
    """Bytes of the written logs."""
    successes: dict[str, list[int]] = field(default_factory=dict)
    """Policy -> [successful approaches, approaches]."""
    tracking_stats: TrackingStats = field(default_factory=TrackingStats)
    rows: RowSpool | None = field(default=None, repr=False)
    """With `metrics=True`: each new log's metrics rows (`TrialRecord.metrics`), on disk."""
    units: list[WorkUnit] = field(default_factory=list, repr=False)
    run: Any = field(default=None, repr=False)

    def count(self, records: Sequence[TrialRecord]) -> None:
        """Add finished logs to the counts (and their metrics rows to `rows`)."""
        for t in records:
            self.written += 1
            self.n_approaches += len(t.outcomes)
            self.n_steps += t.n_steps
            self.bytes += t.size
            tally = self.successes.setdefault(t.policy, [0, 0])
            tally[0] += sum(o == "success" for o in t.outcomes)
            tally[1] += len(t.outcomes)
            if t.tracking:
                self.tracking_stats.merge(TrackingStats.from_dict(t.tracking))
            if self.rows is not None and t.metrics:
                self.rows.add(t.path, t.metrics)

    @property
    def trials(self) -> list[TrialRecord]:
        """Every written log's record, sorted by path, read back from the manifest's record,
        with its metrics rows when this call computed them (one object per log: for a
        large sweep prefer the counts)."""
        places = self.rows.places() if self.rows is not None else {}
        out = []
        for entry in read_manifest(self.manifest).iter_written():
            rec = record_from_entry(entry)
            if rec.path in places and self.rows is not None:
                rec = dataclasses.replace(rec, metrics=self.rows.rows(places[rec.path]))
            out.append(rec)
        return sorted(out, key=lambda t: t.path)

    @property
    def complete(self) -> bool:
        """True when every planned log is written."""
        return self.written == self.planned

    @property
    def status(self) -> Status:
        """A run with planned logs not written is incomplete (a returned sweep has none)."""
        missing = self.planned - self.written
        return Status(incomplete=[(self.out, f"incomplete run: {missing} of {self.planned} "
                                             "planned logs not written")] if missing else [])

    def success_rates(self) -> dict[str, float]:
        """Fraction of successful approaches per policy (in the order of their log names)."""
        order = sorted(self.successes, key=lambda p: log_relpath(Condition(0, 0), 0, p))
        return {p: self.successes[p][0] / self.successes[p][1] for p in order}

    @property
    def bytes_per_approach(self) -> float:
        """Log bytes written per approach (0 when nothing was written)."""
        return self.bytes / self.n_approaches if self.n_approaches else 0.0

    def tracking(self) -> TrackingStats:
        """How closely the tip followed its commands over every written trial."""
        return TrackingStats.combine([self.tracking_stats])

    def summary(self) -> dict[str, Any]:
        return {"out": str(self.out), "trials": self.written, "planned": self.planned,
                "resumed": self.resumed,
                "approaches": self.n_approaches, "steps": self.n_steps,
                "bytes_per_approach": round(self.bytes_per_approach, 1),
                "elapsed_s": round(self.elapsed_s, 3), "success_rate": self.success_rates(),
                "tracking": self.tracking().summary(),
                "calibration": self.calibration.to_dict()}


@dataclass
class _Plan:
    """A sweep's validated arguments and everything derived from them."""

    config: Config
    sets: int
    seed: int
    conds: list[Condition]
    policies: tuple[str, ...]
    intent_model: str
    keep_steps: str
    foxglove: bool
    metrics: bool
    shard: Shard | None

    def fields(self) -> dict[str, Any]:
        """The manifest keys that say what the plan is (compared on --resume and merge)."""
        return {"seed": self.seed, "sets": self.sets, "policies": list(self.policies),
                "conditions": [c.label for c in self.conds], "intent_model": self.intent_model,
                "config_digest": self.config.digest(), "keep_steps": self.keep_steps,
                "foxglove": self.foxglove,
                "shard": ({"index": self.shard.index, "count": self.shard.count}
                          if self.shard else None)}


def _validate(plan: _Plan) -> None:
    KeepSteps.parse(plan.keep_steps)
    if isinstance(plan.seed, bool) or not isinstance(plan.seed, (int, np.integer)) \
            or plan.seed < 0:
        raise ConfigError(f"--seed must be an integer >= 0, got {plan.seed!r}")
    if isinstance(plan.sets, bool) or not isinstance(plan.sets, (int, np.integer)) \
            or plan.sets < 1:
        raise ConfigError(f"--sets must be an integer >= 1, got {plan.sets!r}")
    if plan.intent_model not in INTENT_MODELS:
        raise ConfigError(f"intent model must be one of {', '.join(INTENT_MODELS)}")
    if not plan.policies:
        raise ConfigError("no policy to run")
    canonical = [canonical_policy_name(name) for name in plan.policies]
    if len(set(canonical)) != len(canonical):
        raise ConfigError("a policy is listed twice")
    n_i = len(plan.config.trial.intent_levels_s)
    n_a = len(plan.config.trial.autonomy_levels_m)
    for c in plan.conds:
        if not (0 <= c.intent_level < n_i and 0 <= c.autonomy_level < n_a):
            raise ConfigError(f"condition {c.label} is outside the config's levels")


def _calibration(plan: _Plan, old: Any) -> tuple[Calibration, np.ndarray, np.ndarray]:
    scene = scene_for(plan.config)
    bolts = np.asarray(scene.bolts, dtype=float)
    home_tip = np.asarray(scene.home_tip, dtype=float)
    if old is not None and isinstance(old.data.get("calibration"), dict):
        c = old.data["calibration"]
        return (Calibration(reading=c["reading"], sigma_n=tuple(c["sigma_n"]),
                            sigma_a=tuple(c["sigma_a"]), sets=c["sets"]), bolts, home_tip)
    cal_seed = plan.seed + plan.config.estimate.calibration_seed_offset

    def intent_factory(cond: Condition, s: int) -> IntentSource:
        return intent_source(plan.intent_model, plan.config, bolts, cal_seed, cond, s)

    return calibrate(plan.config, bolts, home_tip, plan.seed, intent_factory), bolts, home_tip


def _units(plan: _Plan, out_dir: Path, cal: Calibration) -> tuple[list[WorkUnit], str]:
    """The shard's units, and a digest of the whole plan's log paths (the same in every shard)."""
    # One config text and one calibration shared by every unit (read-only): a copy per
    # unit was 2.5 KB, 90 MB of the parent's memory at 1,000 sets.
    config_json, calibration, out = plan.config.to_json(), cal.to_dict(), str(out_dir)
    units = [WorkUnit(condition=c, set_index=s, policies=plan.policies,
                      config_json=config_json, seed=plan.seed, out=out,
                      calibration=calibration, foxglove=plan.foxglove,
                      intent_model=plan.intent_model, metrics=plan.metrics,
                      keep_steps=plan.keep_steps)
             for c in plan.conds for s in range(plan.sets)]
    h = hashlib.sha256()  # of "\n".join(every planned path), without holding the list
    for k, (unit, p) in enumerate((u, p) for u in units for p in u.policies):
        h.update((("\n" if k else "") + log_relpath(unit.condition, unit.set_index, p)).encode())
    digest = h.hexdigest()[:16]
    if plan.shard is not None:
        units = units[plan.shard.index::plan.shard.count]
    return units, digest


def _planned(units: Sequence[WorkUnit]) -> Iterator[dict[str, Any]]:
    for u in units:
        for p in u.policies:
            yield {"path": log_relpath(u.condition, u.set_index, p), "policy": p,
                   "intent_level": u.condition.intent_level,
                   "autonomy_level": u.condition.autonomy_level, "set": u.set_index}


def record_from_entry(entry: dict[str, Any]) -> TrialRecord:
    """A manifest's `written` entry as the TrialRecord it was made from."""
    names = {f.name for f in dataclasses.fields(TrialRecord)} - {"metrics"}
    kw = {k: v for k, v in entry.items() if k in names}
    kw["outcomes"] = tuple(kw.get("outcomes", ()))
    return TrialRecord(**kw)


def _kept(old: Any, new: dict[str, Any], units: list[WorkUnit]) -> list[TrialRecord]:
    """The logs of the interrupted run that verify, by whole units; the rest are removed."""
    for key in _SAME_KEYS:
        if key in old.data and old.data[key] != new.get(key):
            raise ConfigError(f"{old.path}: --resume: the run has {key} = "
                              f"{old.data.get(key)!r}, not {new.get(key)!r}; resume with the "
                              "run's options, or use --force to start again")
    check = verify_run(old)
    ok = {f.relative_to(old.folder).as_posix() for f in check.usable}
    kept: list[TrialRecord] = []
    for u in units:
        rels = [log_relpath(u.condition, u.set_index, p) for p in u.policies]
        if all(r in ok and r in old.written for r in rels):
            kept.extend(record_from_entry(old.written[r]) for r in rels)
    redo = set(old.planned) - {r.path for r in kept}
    for f, _why in check.problems:  # changed or unrecorded planned logs are redone
        if f.relative_to(old.folder).as_posix() in redo and (f.exists() or f.is_symlink()):
            f.unlink()
    return kept


@contextlib.contextmanager
def _sigterm_stops() -> Iterator[None]:
    """SIGTERM (a scheduler's cancel, `kill`) stops a sweep like Ctrl-C does."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(_signum: int, _frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run_chunk(units: list[WorkUnit]) -> list[TrialRecord]:
    """run_units, and on a policy failure the condition and set it failed in."""
    from sbc_cli.errors import PolicyFailedError

    try:
        return run_units(units)
    except PolicyFailedError as first:
        for u in units:  # the batch does not say which unit; one at a time does
            try:
                run_units([u])
            except PolicyFailedError as e:
                raise PolicyFailedError(f"{e} (in condition {u.condition.label}, set "
                                        f"{u.set_index})") from None
        raise first


class _Run:
    """A running sweep's manifest: its header, and its record appended to as units finish."""

    def __init__(self, folder: OutputFolder, doc: dict[str, Any], result: SweepResult,
                 config: Config, t_start: float):
        self.folder, self.doc, self.result, self.config = folder, doc, result, config
        self.t_start = t_start

    def start(self, planned: Iterable[dict[str, Any]], kept: Sequence[TrialRecord]) -> None:
        """The record (the plan and the logs kept), then the header that points to it."""
        self.folder.write_record(planned, [t.manifest_entry() for t in kept])
        self._header()

    def add(self, records: list[TrialRecord]) -> None:
        """Record a finished batch's logs (one append to the record) and count them."""
        self.folder.append_record([t.manifest_entry() for t in records])
        self.result.count(records)

    def save(self, error: str | None = None) -> None:
        """The run ended or stopped: compact the record and write the header's summary."""
        self.folder.compact_record()
        self._header(error)

    def _header(self, error: str | None = None) -> None:
        r = self.result
        r.elapsed_s = time.perf_counter() - self.t_start
        self.doc.update(complete=r.complete, planned_logs=r.planned, written_logs=r.written,
                        tracking={"mode": self.config.trial.mode, **r.tracking().to_dict()},
                        elapsed_s=round(r.elapsed_s, 3))
        if error is None:
            self.doc.pop("error", None)
        else:
            self.doc["error"] = error
        self.folder.write_manifest(self.doc)


def _execute(run: _Run, executor: Executor, chunks: list[list[WorkUnit]], n_policies: int,
             progress: Callable[[int, int], None] | None, total: int) -> None:
    out = run.result.out
    done = run.result.written // n_policies
    resume = f"sbc simulate --resume --out {out}"
    try:
        with _sigterm_stops():
            for records in executor.map_unordered(_run_chunk, chunks):
                run.add(records)
                done += len(records) // n_policies
                if progress is not None:
                    progress(done, total)
    except KeyboardInterrupt:
        run.save(error="interrupted")
        raise RunInterruptedError(f"{out}: interrupted; {run.result.written} of "
                                  f"{run.result.planned} logs are written and kept; "
                                  f"`{resume}` finishes the run") from None
    except OSError as e:
        run.save(error=f"{type(e).__name__}: {e}")
        raise OutputError(e.filename or out, f"{e.strerror or e}; the finished logs are kept "
                                             f"(`{resume}` continues)") from None
    except BaseException as e:
        run.save(error=f"{type(e).__name__}: {e}")
        raise
    finally:
        run.folder.clean_temp(include_own=True)
    run.save()


def simulate(out: str | Path, config: Config, sets: int = 100, seed: int = 0,
             conditions: list[Condition] | None = None,
             policies: tuple[str, ...] = ("positive", "negative", "bell"),
             jobs: int | None = None,
             foxglove: bool = False, intent_model: str = "injected", force: bool = False,
             executor: Executor | None = None,
             progress: Callable[[int, int], None] | None = None,
             metrics: bool = False, keep_steps: str = "all", resume: bool = False,
             shard: Shard | None = None) -> SweepResult:
    """Run a sweep (or one shard of it) and write its logs and manifest into `out`.

    Args:
        out: the run folder (created). A folder holding a run is refused unless force
            (which first removes the old run's own files: `sbc_cli.files.lifecycle`) or
            resume (which keeps the logs that verify and runs the rest).
        config: the validated config.
        sets: sets per condition (the paper: 100).
        seed: the sweep seed (>= 0); every random stream derives from it.
        conditions: the conditions to run (default all 36).
        policies: policy names (built-in, entry point or module:function).
        jobs: worker processes when no executor is given (1 = in this process; default
            one per CPU, `sbc_cli.sim.defaults.resolve_jobs`).
        foxglove: also write Foxglove 3D channels.
        intent_model: "injected" (the paper's) or "inferred" (docs/model.md §3 front end).
        force: replace an existing run in `out`.
        executor: where units run (`sbc_cli.sim.executors`; overrides jobs).
        progress: called with (units done, units total) after each batch of units.
        metrics: also compute each log's metrics rows in the simulating process
            (`TrialRecord.metrics`, the same `session_metrics` as `sbc metrics`).
        keep_steps: which approaches keep their step records: all, none, failures,
            sample:N or failures+sample:N (docs/log-format.md).
        resume: continue the interrupted run in `out` with the same arguments.
        shard: run only this part of the plan (`sbc merge` joins the parts).

    Raises:
        ConfigError: a bad argument, or resume with arguments other than the run's.
        OutputExistsError: `out` holds a run or logs and neither force nor resume.
        RunInterruptedError: SIGINT/SIGTERM; the finished logs are in the manifest.
        OutputError: a log or the manifest could not be written.
    """
    t_start = time.perf_counter()
    plan = _Plan(config, sets, seed, sorted(set(conditions)) if conditions else
                 all_conditions(config), tuple(policies), intent_model, keep_steps, foxglove,
                 metrics, shard)
    _validate(plan)
    n = resolve_jobs(jobs)  # a usage error before the folder is touched
    folder = prepare_output(out, RUN, force=force, resume=resume, resumable=True)
    if executor is None:
        executor = SerialExecutor() if n == 1 else ProcessExecutor(n)
    return _sweep(folder, plan, executor, progress, t_start)


def _sweep(folder: OutputFolder, plan: _Plan, executor: Executor,
           progress: Callable[[int, int], None] | None, t_start: float) -> SweepResult:
    """Start the run in the prepared folder and run what is left of the plan.

    A call that fails before any log is written leaves no folder it created.
    """
    folder.make()
    result: SweepResult | None = None
    try:
        result = _start(plan, folder, t_start)
        _run_plan(result, plan, executor, progress)
    except (RunInterruptedError, OutputError):
        raise
    except BaseException:
        if result is None or not result.written:
            if result is not None and result.rows is not None:
                result.rows.close()
            folder.discard()
        raise
    return result


def _start(plan: _Plan, folder: OutputFolder, t_start: float) -> SweepResult:
    """Calibrate (or take the run's calibration), plan the units, write the first manifest."""
    old, out_dir = folder.manifest, folder.path
    cal, bolts, home_tip = _calibration(plan, old)
    units, digest = _units(plan, out_dir, cal)
    doc: dict[str, Any] = {
        "format": MANIFEST_FORMAT, "format_version": MANIFEST_VERSION,
        "tool_version": __version__, "complete": False, **plan.fields(), "plan_digest": digest,
        "config": plan.config.to_dict(), "calibration": cal.to_dict(), "bolts": bolts.tolist(),
        "home_tip": home_tip.tolist(),
    }
    kept = _kept(old, doc, units) if old is not None else []
    result = SweepResult(out=out_dir, manifest=folder.manifest_path, calibration=cal,
                         resumed=len(kept), planned=sum(len(u.policies) for u in units),
                         rows=RowSpool() if plan.metrics else None)
    result.count(kept)
    result.units = units
    result.run = _Run(folder, doc, result, plan.config, t_start)
    result.run.start(_planned(units), kept)
    return result


def _run_plan(result: SweepResult, plan: _Plan, executor: Executor,
              progress: Callable[[int, int], None] | None) -> None:
    done = {e["path"] for e in read_manifest(result.manifest).iter_written()}
    todo = [u for u in result.units
            if log_relpath(u.condition, u.set_index, u.policies[0]) not in done]
    del done
    # At least four batches per worker, so that the workers share the load evenly.
    parts = 4 * int(getattr(executor, "jobs", 1))
    chunks = chunk_units(todo, parts)
    del todo
    total, result.units = len(result.units), []  # what is left to run is in the chunks
    _execute(result.run, executor, chunks, len(plan.policies), progress, total)


def resume_options(out: str | Path) -> dict[str, Any]:
    """The arguments of `simulate` that the run in `out` was started with (for --resume).

    Raises:
        ConfigError: no sweep manifest in `out`, or one whose config cannot be used.
    """
    from sbc_cli.config import config_from_dict

    m = resumable_manifest(out, RUN)
    d, path = m.data, m.path
    if not isinstance(d.get("config"), dict):
        raise ConfigError(f"{path}: not a sweep's manifest; cannot resume it")
    config = config_from_dict(d["config"], where=str(path))
    labels = set(d.get("conditions") or [])
    conds = [c for c in all_conditions(config) if c.label in labels]
    shard = d.get("shard")
    return {"config": config, "sets": d.get("sets"), "seed": d.get("seed"),
            "conditions": conds, "policies": tuple(d.get("policies") or ()),
            "intent_model": d.get("intent_model", "injected"),
            "keep_steps": d.get("keep_steps", "all"), "foxglove": bool(d.get("foxglove")),
            "shard": Shard(shard["index"], shard["count"]) if isinstance(shard, dict) else None}
