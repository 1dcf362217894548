"""`sbc metrics`: parse options, call `compute_metrics`, write the tables, print a summary.

The command owns only output formats and the exit code: tables are written
atomically (temporary name, then rename) and never over an existing file
without --force; each skipped input is one stderr line; exit 0 when every
input was used, 3 when some were skipped, 1 when none could be used, 2 for
usage errors. The computation is `sbc_cli.metrics.compute.compute_metrics`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import click

from sbc_cli.cli.common import (
    error,
    finish,
    handle_errors,
    one_line,
    warn,
    warn_incomplete,
    warn_skipped,
)
from sbc_cli.cli.options import (
    config_option,
    force_option,
    format_option,
    mapping_option,
    out_option,
    strict_option,
)
from sbc_cli.config import Config, load_config
from sbc_cli.errors import SbcError
from sbc_cli.files.atomic import check_outputs
from sbc_cli.files.formats import TABLE_FORMATS, output_format

if TYPE_CHECKING:
    from sbc_cli.metrics.compute import MetricsResult

__all__ = ["metrics_command"]

def _fmt(v: float | None, spec: str = ".3f") -> str:
    return "n/a" if v is None else format(v, spec)


def summary_text(result: MetricsResult, out: Path, steps_out: Path | None, rows: int,
                 data: str) -> str:
    """The human summary printed on stdout; `data` says what the approaches are."""
    s = result.summary
    lines = [
        f"sbc metrics: {s['inputs']} log(s), {s['processed']} processed, {s['skipped']} skipped;"
        f" {s['approaches']} approaches, {s['steps']} steps",
        f"  data: {data}",
    ]
    if s.get("approaches_without_end"):
        lines.append(f"  {s['approaches_without_end']} approach(es) whose end matched no rule: "
                     "marked incomplete, not measured (see the incomplete column)")
    if s["approaches"]:
        lines.append(f"  success {s['successes']}/{s['approaches']} "
                     f"({100 * s['success_rate']:.1f} %), mean completion time "
                     f"{_fmt(s['mean_completion_time'], '.2f')} s (successes only)")
        lines.append(f"  mean helpfulness {_fmt(s['mean_helpfulness'])}, "
                     f"mean friendliness {_fmt(s['mean_friendliness'])}")
    if s["outcomes_compared"]:
        lines.append(f"  recomputed outcome agrees with the recorded one on "
                     f"{s['outcomes_agree']}/{s['outcomes_compared']} approaches")
    for name, n in s["derived"].items():
        lines.append(f"  derived {name} in {n} file(s)")
    if s.get("partial_files"):
        lines.append(f"  {len(s['partial_files'])} file(s) support only some measures (see the "
                     "measures and measures_note columns)")
    if s.get("warnings"):
        lines.append(f"  {len(s['warnings'])} warning(s) on stderr")
    if s["by_policy"]:
        lines.append(f"  {'policy':<14}{'approaches':>11}{'success':>9}{'time_s':>8}"
                     f"{'helpful':>9}{'friendly':>9}")
        for p, b in s["by_policy"].items():
            lines.append(f"  {one_line(p) or '(none)':<14}{b['approaches']:>11}"
                         f"{_fmt(b['success_rate'], '.2f'):>9}"
                         f"{_fmt(b['mean_completion_time'], '.2f'):>8}"
                         f"{_fmt(b['mean_helpfulness']):>9}{_fmt(b['mean_friendliness']):>9}")
    lines.append(f"wrote {out} ({len(result.approaches)} rows)")
    if steps_out is not None:
        lines.append(f"wrote {steps_out} ({rows} rows)")
    return "\n".join(lines)


@click.command("metrics")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@out_option("Per-approach table (.csv, .parquet or .json).", folder=False)
@click.option("--format-out", "format_out", type=click.Choice(TABLE_FORMATS), default=None,
              help="Table format of --out and --steps (default: from the extension).")
@click.option("--steps", "steps_out", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="Also write the per-step table here (streamed).")
@mapping_option
@config_option
@format_option("text", "json")
@force_option
@strict_option
@handle_errors
def metrics_command(inputs: tuple[Path, ...], out: Path, format_out: str | None,
                    steps_out: Path | None, mapping_path: Path | None,
                    config_path: Path | None, fmt: str, force: bool, strict: bool) -> None:
    """Success, completion time, helpfulness and friendliness of every approach.

    INPUTS are logs and folders (searched recursively): MCAP files, ROS 2 bag
    folders (metadata.yaml; MCAP or SQLite3 storage, split or not), .db3 and
    ROS 1 .bag files. sbc's own logs are read as they are; every other
    recording needs --mapping, or a session table beside it that names one. A run folder
    gives only the logs its manifest verifies; without --config the run's
    manifest config is used. Each skipped file, and each warning (a typo in
    the mapping, implausible units), is one line on stderr; --format json
    prints its summary at every exit code.

    Exit codes: 0 ok, 1 nothing could be processed, 2 usage error (including
    an existing output without --force, or no input exists), 3 some inputs
    were skipped (or, with --strict, anything was warned about).

    \b
    Examples:
      sbc metrics runs/smoke --out runs/smoke/metrics.csv
      sbc metrics runs/smoke --out m.parquet --steps steps.parquet --format json
      sbc metrics bags/ --mapping sample_logs/phantom_mapping.toml --out exp.csv
    """
    from sbc_cli.metrics.compute import error_json

    try:
        _metrics(inputs, out, format_out, steps_out, mapping_path, config_path, fmt, force,
                 strict)
    except SbcError as e:
        if fmt == "json":  # the summary still comes, saying why nothing was done
            click.echo(json.dumps(error_json(inputs, e), indent=2))
        raise


def _metrics(inputs: tuple[Path, ...], out: Path, format_out: str | None,
             steps_out: Path | None, mapping_path: Path | None, config_path: Path | None,
             fmt: str, force: bool, strict: bool) -> None:
    from sbc_cli.files.tables import StepTableWriter, write_table
    from sbc_cli.metrics.compute import STEP_COLUMNS, compute_metrics
    from sbc_cli.recordings.mapping import load_mapping

    out_fmt = output_format(out, TABLE_FORMATS, format_out, override="--format-out")
    steps_fmt = output_format(steps_out, TABLE_FORMATS, format_out, option="--steps",
                              override="--format-out") if steps_out is not None else None
    check_outputs([out, steps_out], force, inputs)
    config = load_config(config_path) if config_path is not None else None
    mapping = load_mapping(mapping_path) if mapping_path is not None else None

    sink = StepTableWriter(steps_out, steps_fmt, STEP_COLUMNS) \
        if steps_out is not None and steps_fmt else None
    try:
        result = compute_metrics(list(inputs), config, mapping, step_sink=sink)
        warn_skipped(result.skipped)
        warn_incomplete(result.incomplete)
        for path, note in result.warnings:
            warn(f"warning: {path}: {note}")
        status = result.status
        if not status.failed:  # nothing processed: nothing is written
            write_table(result.approaches, out, out_fmt)
            if sink is not None:
                sink.commit()
    finally:
        if sink is not None:
            sink.discard()  # a no-op once committed
    if status.failed:
        if fmt == "json":
            click.echo(json.dumps(result.to_json(None, None, strict), indent=2,
                                  allow_nan=False))
        for line in status.failed:
            error(line)
    elif fmt == "json":
        click.echo(json.dumps(result.to_json(out, steps_out, strict), indent=2,
                              allow_nan=False))
    else:
        from sbc_cli.stats.comparisons import describe_table

        measured = result.approaches[result.approaches["incomplete"] == ""]
        data = describe_table(measured, config or Config())
        click.echo(summary_text(result, out, steps_out, sink.rows if sink else 0, data))
    finish(status, strict)
