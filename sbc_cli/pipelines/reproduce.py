"""`reproduce()`: from a config to a verdict per finding, in one run folder.

The pipeline is the other commands' library calls in order: `simulate` (the
logs and manifest.json; with `metrics=True` each worker also reduces the logs it
writes to their metrics rows with `session_metrics`, the code `sbc metrics`
runs, so metrics.csv needs no second pass over the logs), `compare`
(compare.json, compare.csv), `check` (findings.json, findings.txt) and
`render_report` with the findings as an extra section (report.html). A
summary with the stage times goes to reproduce.json. Each stage is a small
function of the shared `_Pipeline` state, timed by `_Pipeline.stage`. Every
file is written atomically; the run folder is `simulate`'s (what an existing
one means, refused, `force`, `resume`, is `sbc_cli.files.lifecycle`'s), and
`parallel_metrics` runs its processes through the sweep's executor. `quick`
is the documented first look: all 36 conditions with `QUICK_SETS` sets. This
module orders the stages; it computes nothing itself.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sbc_cli import __version__
from sbc_cli.check.run import CheckError, CheckResult, check
from sbc_cli.config import Config
from sbc_cli.errors import Status
from sbc_cli.files.atomic import AtomicFile, write_text
from sbc_cli.files.discover import find_logs
from sbc_cli.files.manifest import read_manifest
from sbc_cli.files.tables import ANALYSIS_COLUMNS, read_columns
from sbc_cli.metrics.compute import APPROACH_COLUMNS, compute_metrics
from sbc_cli.model.names import REFERENCE_POLICY
from sbc_cli.sim.defaults import PAPER_SETS, QUICK_SETS, RESAMPLES, resolve_jobs, resolve_sets
from sbc_cli.sim.design import Condition
from sbc_cli.sim.executors import Executor
from sbc_cli.sim.sweep import SweepResult, simulate
from sbc_cli.stats.compare import CompareResult
from sbc_cli.stats.comparisons import compare_document, comparisons

__all__ = ["QUICK_SETS", "PAPER_SETS", "OUTPUT_FILES", "CSV_CHUNK_ROWS", "ReproduceResult",
           "reproduce", "parallel_metrics", "sweep_metrics",
           "write_sweep_metrics"]


OUTPUT_FILES: tuple[str, ...] = ("manifest.json", "metrics.csv", "compare.json", "compare.csv",
                                 "findings.json", "findings.txt", "report.html",
                                 "reproduce.json")
"""The files `reproduce` writes at the top of the run folder (the logs go to logs/)."""

CSV_CHUNK_ROWS = 20_000
"""Rows of metrics.csv made and written at a time (a few MB, whatever the number of sets)."""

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
    status: Status = field(default_factory=Status)
    """What the stages left out: the report's inputs skipped (logs not read back), its notes."""

    @property
    def skipped(self) -> list[tuple[Path | str, str]]:
        """The logs that could not be read back (the report's skipped inputs)."""
        return self.status.skipped

    @property
    def elapsed_s(self) -> float:
        """Total wall time of the pipeline."""
        return float(sum(self.timings.values()))

    def summary(self) -> dict[str, Any]:
        """The reproduce.json document."""
        return {
            "schema": "sbc.reproduce/2", "tool_version": __version__, "out": str(self.out),
            "sets": self.sets, "seed": self.seed, "quick": self.quick,
            "approaches": int(len(self.table)), "conditions": self.check.conditions,
            "config_digest": self.check.config_digest,
            "files": {k: str(v) for k, v in self.files.items()},
            "timings_s": {k: round(v, 2) for k, v in self.timings.items()},
            "elapsed_s": round(self.elapsed_s, 2),
            "findings": self.check.counts,
            "verdicts": {f.id: f.verdict for f in self.check.findings},
            "evidence": {f.id: f.cases.to_dict() for f in self.check.findings},
            "resampling": self.check.resampling,
            "stability": {f.id: None if f.stability is None or not f.stability.resamples
                          else round(f.stability.share, 4) for f in self.check.findings},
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

    The files are taken in `find_logs` order and split into contiguous chunks, run
    by the sweep's `ProcessExecutor` (workers that ignore Ctrl-C and die with this
    process) and put back in chunk order, so the concatenated table has the rows in
    exactly the serial order.
    """
    files, missing = find_logs([folder])
    if jobs <= 1 or len(files) < 2 * jobs:
        res = compute_metrics([folder], config)
        return res.approaches, list(res.skipped)
    from sbc_cli.metrics.compute import approaches_frame
    from sbc_cli.sim.executors import ProcessExecutor, enumerate_unordered

    n = max(1, -(-len(files) // (4 * jobs)))
    chunks = [[str(f) for f in files[k:k + n]] for k in range(0, len(files), n)]
    done = sorted(enumerate_unordered(ProcessExecutor(jobs), _metrics_chunk,
                                      [(c, config.to_json()) for c in chunks]),
                  key=lambda kv: kv[0])
    rows: list[dict[str, Any]] = []
    skipped: list[tuple[Path, str]] = list(missing)
    for _k, (chunk_rows, chunk_skipped) in done:
        rows.extend(chunk_rows)
        skipped.extend((Path(p), r) for p, r in chunk_skipped)

    table = approaches_frame(rows) if rows else pd.DataFrame(columns=list(APPROACH_COLUMNS))
    return table, skipped


def _sweep_rows(sweep: SweepResult, config: Config | None) -> Iterator[dict[str, Any]]:
    """Every approach's row of a sweep run with `metrics=True`, in `compute_metrics` order.

    The rows were reduced in the simulating processes by `session_metrics` from the
    steps each log holds (kept on disk by the sweep, `RowSpool`); logs kept from an
    interrupted run (`resume`) are read back, with the same code. One log's rows at a
    time: only the logs' paths are held.
    """
    spool = sweep.rows
    places = spool.places() if spool is not None else {}
    # compute_metrics order: find_logs sorts by the path's parts below the run folder
    paths = sorted((e["path"] for e in read_manifest(sweep.manifest).iter_written()),
                   key=lambda rel: rel.split("/")[1:])
    for rel in paths:
        k = places.get(rel)
        yield from (spool.rows(k) if spool is not None and k is not None
                    else _read_back(sweep.out / rel, config))


def sweep_metrics(sweep: SweepResult, config: Config | None = None) -> pd.DataFrame:
    """The metrics table of a sweep run with `metrics=True`, rows in `compute_metrics` order.

    It equals `compute_metrics` over the sweep's logs folder (a test), without reading
    the logs back (`_sweep_rows`). The whole table in memory: `write_sweep_metrics`
    writes it to a file in chunks instead.
    """
    from sbc_cli.metrics.compute import approaches_frame

    rows = list(_sweep_rows(sweep, config))
    return approaches_frame(rows) if rows else pd.DataFrame(columns=list(APPROACH_COLUMNS))


def write_sweep_metrics(sweep: SweepResult, path: Path, config: Config | None = None,
                        chunk_rows: int = CSV_CHUNK_ROWS) -> int:
    """Write `sweep_metrics(sweep)` as CSV to `path` (atomically), `chunk_rows` rows at a
    time; returns the number of rows.

    The bytes are those of `sweep_metrics(sweep).to_csv(index=False)`: each chunk is
    made by the same `approaches_frame`, whose column dtypes do not depend on the rows,
    and pandas writes a value's text from the value alone (a test compares the two).
    """
    from sbc_cli.metrics.compute import approaches_frame

    n = 0
    with AtomicFile(path, "w") as f:
        chunk: list[dict[str, Any]] = []
        for row in _sweep_rows(sweep, config):
            chunk.append(row)
            if len(chunk) >= chunk_rows:
                approaches_frame(chunk).to_csv(f.stream, index=False, header=n == 0)
                n += len(chunk)
                chunk = []
        if chunk or n == 0:
            frame = approaches_frame(chunk) if chunk else \
                pd.DataFrame(columns=list(APPROACH_COLUMNS))
            frame.to_csv(f.stream, index=False, header=n == 0)
            n += len(chunk)
    return n


def _read_back(path: Path, config: Config | None) -> list[dict[str, Any]]:
    """One log's rows computed from the log (a log kept from an interrupted run)."""
    res = compute_metrics([path], config)
    # pd.NA (nullable ints and booleans) does not survive approaches_frame's int(); None does.
    return [{k: None if v is pd.NA else v for k, v in r.items()}
            for r in res.approaches.to_dict(orient="records")]


def _write_csv(df: pd.DataFrame, path: Path) -> None:
    write_text(path, df.to_csv(index=False))


@dataclass
class _Pipeline:
    """The state the stages share: the run folder, the options, the files and the times."""

    out: Path
    config: Config
    sets: int
    seed: int
    jobs: int
    say: Log
    files: dict[str, Path] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    def stage(self, name: str, line: str, run: Callable[[], Any]) -> Any:
        """Announce a stage, run it, and record its wall time under `name`."""
        t = time.perf_counter()
        self.say(line)
        value = run()
        self.timings[name] = time.perf_counter() - t
        return value


def _options(config: Config | None, sets: int | None, quick: bool, jobs: int | None
             ) -> tuple[Config, int, int]:
    """The validated config, sets per condition and worker count (usage errors first)."""
    config, sets = resolve_sets(config, sets, quick, QUICK_SETS, PAPER_SETS)
    return config, sets, resolve_jobs(jobs)


def _metrics_stage(p: _Pipeline, sweep: SweepResult) -> pd.DataFrame:
    """metrics.csv from the rows the workers reduced while simulating, written in chunks;
    then the columns the later stages read, from the file, in compact dtypes (the values
    `sbc check` and `sbc report` would read from it)."""
    p.files["metrics"] = p.out / "metrics.csv"
    write_sweep_metrics(sweep, p.files["metrics"], p.config)
    if sweep.rows is not None:
        sweep.rows.close()
    return read_columns(p.files["metrics"], ANALYSIS_COLUMNS)


def _compare_stage(p: _Pipeline, table: pd.DataFrame) -> CompareResult:
    """compare.json and compare.csv: every policy against the bell-shaped one."""
    found = comparisons(table, p.config)
    if found.simulation is None:
        raise CheckError(f"{p.out}: no approach could be read back from the sweep's logs")
    cmp, _, data = found.chosen(REFERENCE_POLICY)
    doc = compare_document(cmp, [p.files["metrics"]], found.status, data=data)
    p.files["compare_json"] = p.out / "compare.json"
    write_text(p.files["compare_json"], json.dumps(doc, indent=2, allow_nan=False) + "\n")
    p.files["compare_csv"] = p.out / "compare.csv"
    _write_csv(cmp.tests, p.files["compare_csv"])
    return cmp


def _check_stage(p: _Pipeline, table: pd.DataFrame, cmp: CompareResult,
                 resamples: int) -> CheckResult:
    """findings.json and findings.txt: the paper's findings on the run."""
    result = check([p.out / "manifest.json"], table=table, config=p.config,
                   compare_result=cmp, resamples=resamples, jobs=p.jobs)
    result.inputs = [str(p.out)]
    result.config_source = "the reproduce run's config, as in manifest.json"
    p.files["findings_json"] = p.out / "findings.json"
    write_text(p.files["findings_json"], result.json_text())
    p.files["findings_txt"] = p.out / "findings.txt"
    write_text(p.files["findings_txt"], result.to_text())
    return result


def _report_stage(p: _Pipeline, table: pd.DataFrame, cmp: CompareResult,
                  result: CheckResult) -> Any:
    """report.html with the findings as an extra section, from the table of the metrics
    stage and the comparison of the compare stage (read and computed once)."""
    from sbc_cli.report.render import render_report

    report = render_report([p.out / "manifest.json", p.files["metrics"]], p.out / "report.html",
                           config=p.config, force=True, table=table, compare=cmp,
                           title=f"sbc reproduce: {p.out} ({p.sets} set(s) per condition, seed "
                                 f"{p.seed})",
                           sections=[result.report_section()])
    p.files["report"] = report.out
    return report


def reproduce(out: str | Path, config: Config | None = None, sets: int | None = None,
              quick: bool = False, jobs: int | None = None, seed: int = 0,
              force: bool = False, conditions: Sequence[Condition] | None = None,
              progress: Callable[[int, int], None] | None = None,
              log: Log | None = None, keep_steps: str = "all",
              resume: bool = False, executor: Executor | None = None,
              resamples: int = RESAMPLES) -> ReproduceResult:
    """Run simulate -> metrics -> compare -> check -> report into one run folder.

    Args:
        out: the run folder (created; an existing run is refused without force or resume,
            as `simulate` decides through `sbc_cli.files.lifecycle`).
        config: the config (default: the documented defaults).
        sets: sets per condition (default: the paper's 100, or QUICK_SETS with quick).
        quick: the first look: QUICK_SETS sets per condition, all conditions.
        jobs: worker processes for the sweep (default one per CPU, `resolve_jobs`).
        seed: the sweep seed.
        force: replace an existing run folder's own files (its logs, manifest, outputs).
        conditions: a subset of conditions (default all; for tests and partial looks).
        progress: the sweep's progress callback (units done, units total).
        log: called with one line per stage (e.g. to print on stderr).
        keep_steps: which approaches keep their step records (`simulate`'s option);
            the metrics do not depend on it.
        resume: finish the interrupted run in `out` (`simulate(resume=True)`); every
            stage after the sweep reruns on the whole run.
        executor: where the sweep's units run (`sbc_cli.sim.executors`, e.g. a
            `DaskExecutor`; default `jobs` worker processes); the outputs do not depend
            on it.
        resamples: resamples of the sets for each finding's stability (`check`'s; 0 makes
            none, the summary line then says so).

    Raises:
        OutputExistsError: `out` holds a run and neither force nor resume.
        ConfigError: bad sets, jobs or config.
    """
    config, sets, jobs = _options(config, sets, quick, jobs)
    p = _Pipeline(Path(out), config, sets, seed, jobs, log or (lambda _msg: None))
    sweep = p.stage("simulate", f"simulate: {sets} set(s) per condition, seed {seed}, {jobs} "
                                f"job(s) -> {p.out}",
                    lambda: simulate(p.out, config, sets=sets, seed=seed,
                                     conditions=list(conditions) if conditions else None,
                                     jobs=jobs, force=force, progress=progress, metrics=True,
                                     keep_steps=keep_steps, resume=resume,
                                     executor=executor))
    p.files["manifest"] = sweep.manifest
    table = p.stage("metrics", f"metrics: {sweep.written} log(s), computed while "
                               "simulating", lambda: _metrics_stage(p, sweep))
    cmp = p.stage("compare", "compare: Mann-Whitney U per condition against the bell-shaped "
                             "policy", lambda: _compare_stage(p, table))
    result = p.stage("check", "check: the paper's findings" + (
        f", each again on {resamples} resamples of the sets" if resamples else ""),
        lambda: _check_stage(p, table, cmp, resamples))
    # the resampling's own time, apart (the benchmark of its cost reads it)
    p.timings["check"] -= result.resample_s
    p.timings["resample"] = result.resample_s
    report = p.stage("report", "report: report.html with the findings section",
                     lambda: _report_stage(p, table, cmp, result))
    res = ReproduceResult(out=p.out, sets=sets, seed=seed, quick=quick, sweep=sweep,
                          table=table, compare=cmp, check=result, report=report.out,
                          files=p.files, timings=p.timings, status=report.status)
    p.files["summary"] = p.out / "reproduce.json"
    write_text(p.files["summary"], json.dumps(res.summary(), indent=2) + "\n")
    return res
