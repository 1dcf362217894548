"""`reproduce()`: from a config to a verdict per finding, in one run folder.

The pipeline is the other commands' library calls in order: `simulate` (the
logs and manifest.json; with `metrics=True` each worker also reduces the logs it
writes to their metrics rows with `session_metrics`, the code `sbc metrics`
runs, so metrics.csv needs no second pass over the logs), `compare`
(compare.json, compare.csv), `check` (findings.json, findings.txt) and
`render_report` with the findings as an extra section (report.html). A
summary with the stage times goes to reproduce.json. Every file is written
atomically, and nothing is overwritten without `force`. `quick` is the
documented first look: all 36 conditions with `QUICK_SETS` sets. This module
orders the stages; it computes nothing itself.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sbc_cli import __version__
from sbc_cli.check.evaluate import CheckError, CheckResult, check
from sbc_cli.config import Config
from sbc_cli.errors import ConfigError, OutputExistsError
from sbc_cli.files.atomic import write_text
from sbc_cli.files.discover import find_logs
from sbc_cli.metrics.compute import APPROACH_COLUMNS, compute_metrics
from sbc_cli.sim.design import Condition
from sbc_cli.sim.sweep import SweepResult, simulate
from sbc_cli.stats.compare import CompareResult
from sbc_cli.stats.comparisons import comparisons

__all__ = ["QUICK_SETS", "PAPER_SETS", "OUTPUT_FILES", "ReproduceResult", "reproduce",
           "parallel_metrics", "sweep_metrics"]

PAPER_SETS = 100
"""The paper's sets per condition (600 approaches per policy and condition)."""
QUICK_SETS = 8
"""Sets per condition of `--quick`: all 36 conditions, 48 approaches per policy and
condition, a few minutes on two cores (docs/findings.md has the measured time)."""

OUTPUT_FILES: tuple[str, ...] = ("manifest.json", "metrics.csv", "compare.json", "compare.csv",
                                 "findings.json", "findings.txt", "report.html",
                                 "reproduce.json")
"""The files `reproduce` writes at the top of the run folder (the logs go to logs/)."""

Log = Callable[[str], None]


@dataclass
class ReproduceResult:
    """What `reproduce` did: the files, the stage results and the stage times."""

    out: Path
    sets: int
    seed: int
    quick: bool
    sweep: SweepResult
    table: pd.DataFrame
    compare: CompareResult
    check: CheckResult
    report: Path
    files: dict[str, Path] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    skipped: list[tuple[Path, str]] = field(default_factory=list)

    @property
    def elapsed_s(self) -> float:
        """Total wall time of the pipeline."""
        return float(sum(self.timings.values()))

    def summary(self) -> dict[str, Any]:
        """The reproduce.json document."""
        return {
            "schema": "sbc.reproduce/1", "tool_version": __version__, "out": str(self.out),
            "sets": self.sets, "seed": self.seed, "quick": self.quick,
            "approaches": int(len(self.table)), "conditions": self.check.conditions,
            "config_digest": self.check.config_digest,
            "files": {k: str(v) for k, v in self.files.items()},
            "timings_s": {k: round(v, 2) for k, v in self.timings.items()},
            "elapsed_s": round(self.elapsed_s, 2),
            "findings": self.check.counts,
            "verdicts": {f.id: f.verdict for f in self.check.findings},
            "skipped_files": [{"file": str(p), "reason": r} for p, r in self.skipped],
        }


def _metrics_chunk(args: tuple[list[str], str]) -> tuple[list[dict[str, Any]],
                                                        list[tuple[str, str]]]:
    files, config_json = args
    from sbc_cli.config import config_from_dict

    config = config_from_dict(json.loads(config_json))
    res = compute_metrics([Path(f) for f in files], config)
    # pd.NA (nullable ints and booleans) does not survive approaches_frame's int(); None does.
    rows = [{k: None if v is pd.NA else v for k, v in r.items()}
            for r in res.approaches.to_dict(orient="records")]
    return rows, [(str(p), r) for p, r in res.skipped]


def parallel_metrics(folder: Path, config: Config, jobs: int = 1
                     ) -> tuple[pd.DataFrame, list[tuple[Path, str]]]:
    """`compute_metrics` of a folder's logs, split over `jobs` processes by file.

    The files are taken in `find_logs` order and split into contiguous chunks, so
    the concatenated table has the rows in exactly the serial order.
    """
    files, missing = find_logs([folder])
    if jobs <= 1 or len(files) < 2 * jobs:
        res = compute_metrics([folder], config)
        return res.approaches, list(res.skipped)
    n = max(1, -(-len(files) // (4 * jobs)))
    chunks = [[str(f) for f in files[k:k + n]] for k in range(0, len(files), n)]
    ctx = mp.get_context("spawn")
    rows: list[dict[str, Any]] = []
    skipped: list[tuple[Path, str]] = list(missing)
    with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        for chunk_rows, chunk_skipped in pool.map(_metrics_chunk,
                                                  [(c, config.to_json()) for c in chunks]):
            rows.extend(chunk_rows)
            skipped.extend((Path(p), r) for p, r in chunk_skipped)
    from sbc_cli.metrics.compute import approaches_frame

    table = approaches_frame(rows) if rows else pd.DataFrame(columns=list(APPROACH_COLUMNS))
    return table, skipped


def sweep_metrics(sweep: SweepResult, config: Config | None = None) -> pd.DataFrame:
    """The metrics table of a sweep run with `metrics=True`, rows in `compute_metrics` order.

    The rows were reduced in the simulating processes by `session_metrics`
    from the steps each log holds; the table equals `compute_metrics` over
    the sweep's logs folder (a test), without reading the logs back. Logs
    kept from an interrupted run (`resume`) are read back, with the same code.
    """
    from sbc_cli.metrics.compute import approaches_frame

    trials = sorted(sweep.trials, key=lambda r: Path(r.path).parts[1:])
    rows = [row for r in trials for row in (r.metrics or _read_back(sweep.out / r.path,
                                                                     config))]
    return approaches_frame(rows) if rows else pd.DataFrame(columns=list(APPROACH_COLUMNS))


def _read_back(path: Path, config: Config | None) -> list[dict[str, Any]]:
    res = compute_metrics([path], config)
    # pd.NA (nullable ints and booleans) does not survive approaches_frame's int(); None does.
    return [{k: None if v is pd.NA else v for k, v in r.items()}
            for r in res.approaches.to_dict(orient="records")]


def _write_csv(df: pd.DataFrame, path: Path) -> None:
    write_text(path, df.to_csv(index=False))


def reproduce(out: str | Path, config: Config | None = None, sets: int | None = None,
              quick: bool = False, jobs: int | None = None, seed: int = 0,
              force: bool = False, conditions: Sequence[Condition] | None = None,
              progress: Callable[[int, int], None] | None = None,
              log: Log | None = None, keep_steps: str = "all",
              resume: bool = False) -> ReproduceResult:
    """Run simulate -> metrics -> compare -> check -> report into one run folder.

    Args:
        out: the run folder (created).
        config: the config (default: the documented defaults).
        sets: sets per condition (default: the paper's 100, or QUICK_SETS with quick).
        quick: the first look: QUICK_SETS sets per condition, all conditions.
        jobs: worker processes for the sweep and the metrics (default os.cpu_count()).
        seed: the sweep seed.
        force: overwrite an existing run folder's outputs.
        conditions: a subset of conditions (default all; for tests and partial looks).
        progress: the sweep's progress callback (units done, units total).
        log: called with one line per stage (e.g. to print on stderr).
        keep_steps: which approaches keep their step records (`simulate`'s option);
            the metrics do not depend on it.
        resume: finish the interrupted run in `out` (`simulate(resume=True)`); every
            stage after the sweep reruns on the whole run.

    Returns:
        A ReproduceResult.

    Raises:
        OutputExistsError: an output exists and not force.
        ConfigError: bad sets, jobs or config.
    """
    config = config if config is not None else Config()
    config.validate()
    if sets is None:
        sets = QUICK_SETS if quick else PAPER_SETS
    elif quick and sets != QUICK_SETS:
        raise ConfigError(f"--quick runs {QUICK_SETS} sets per condition; do not also give "
                          f"--sets {sets}")
    if sets < 1:
        raise ConfigError(f"--sets must be >= 1, got {sets}")
    jobs = jobs if jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {jobs}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"{out}: exists and is not a folder")
    existing = [name for name in OUTPUT_FILES if (out / name).exists()]
    if existing and not force and not resume:
        raise OutputExistsError(f"{out}: holds {', '.join(existing)}; use --force to overwrite")
    say = log or (lambda _msg: None)
    timings: dict[str, float] = {}
    files: dict[str, Path] = {}

    t = time.perf_counter()
    say(f"simulate: {sets} set(s) per condition, seed {seed}, {jobs} job(s) -> {out}")
    sweep = simulate(out, config, sets=sets, seed=seed,
                     conditions=list(conditions) if conditions else None, jobs=jobs,
                     force=force, progress=progress, metrics=True, keep_steps=keep_steps,
                     resume=resume)
    timings["simulate"] = time.perf_counter() - t
    files["manifest"] = sweep.manifest

    t = time.perf_counter()
    say(f"metrics: {len(sweep.trials)} log(s), computed while simulating")
    table = sweep_metrics(sweep, config)
    skipped: list[tuple[Path, str]] = []
    files["metrics"] = out / "metrics.csv"
    _write_csv(table, files["metrics"])
    timings["metrics"] = time.perf_counter() - t

    t = time.perf_counter()
    say("compare: Mann-Whitney U per condition against the bell-shaped policy")
    cmp = comparisons(table, config).simulation
    if cmp is None:
        raise CheckError(f"{out}: no approach could be read back from the sweep's logs")
    doc = cmp.to_json()
    doc["inputs"] = [str(files["metrics"])]
    files["compare_json"] = out / "compare.json"
    write_text(files["compare_json"], json.dumps(doc, indent=2, allow_nan=False) + "\n")
    files["compare_csv"] = out / "compare.csv"
    _write_csv(cmp.tests, files["compare_csv"])
    timings["compare"] = time.perf_counter() - t

    t = time.perf_counter()
    say("check: the paper's findings")
    result = check([out / "manifest.json", files["metrics"]], config=config,
                   compare_result=cmp)
    result.inputs = [str(out)]
    result.config_source = "the reproduce run's config, as in manifest.json"
    files["findings_json"] = out / "findings.json"
    write_text(files["findings_json"], result.json_text())
    files["findings_txt"] = out / "findings.txt"
    write_text(files["findings_txt"], result.to_text())
    timings["check"] = time.perf_counter() - t

    t = time.perf_counter()
    say("report: report.html with the findings section")
    from sbc_cli.report.render import render_report

    report = render_report([out / "manifest.json", files["metrics"]], out / "report.html",
                           config=config, force=True,
                           title=f"sbc reproduce: {out} ({sets} set(s) per condition, seed "
                                 f"{seed})",
                           sections=[result.report_section()])
    files["report"] = report.out
    timings["report"] = time.perf_counter() - t

    res = ReproduceResult(out=out, sets=sets, seed=seed, quick=quick, sweep=sweep, table=table,
                          compare=cmp, check=result, report=report.out, files=files,
                          timings=timings, skipped=skipped + list(report.skipped))
    files["summary"] = out / "reproduce.json"
    write_text(files["summary"], json.dumps(res.summary(), indent=2) + "\n")
    return res
