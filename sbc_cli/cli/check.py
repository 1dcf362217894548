"""`sbc check`: evaluate the paper's findings on a run; print a text table or JSON.

The command owns the options; its exit code is the one rule of the result's
`Status` (`sbc_cli.cli.common.finish`): 0 by default (also when findings are
not reproduced), 1 with `--strict` when any finding is "no" or "partly"
("n/a" does not fail), or when no approach could be read; 2 for usage errors
(a bad config, an existing --out without --force); 3 when the findings were
evaluated but some inputs were skipped (1 wins over 3 with --strict). The
evaluation is `sbc_cli.check.run.check`.
"""

from __future__ import annotations

from pathlib import Path

import click

from sbc_cli.cli.common import (
    explicit,
    finish,
    handle_errors,
    warn,
    warn_incomplete,
    warn_skipped,
)
from sbc_cli.cli.options import (
    config_option,
    force_option,
    format_option,
    jobs_option,
    out_option,
    resamples_option,
)
from sbc_cli.config import load_config
from sbc_cli.files.atomic import check_outputs, refuse_inputs, write_text
from sbc_cli.files.formats import output_format
from sbc_cli.sim.defaults import resolve_jobs

__all__ = ["check_command"]


@click.command("check")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@format_option("text", "json", help="Output format (JSON: docs/findings.md); with --out, the "
                                    "extension (.txt, .json) decides.")
@click.option("--strict", is_flag=True,
              help="Exit 1 when any finding is not reproduced (verdict no or partly; n/a "
                   "does not fail). For CI gates.")
@out_option("Write the output to this file (atomically) instead of stdout.", folder=False,
            required=False)
@resamples_option("0, none: opt-in")
@jobs_option("Worker processes for the resamples")
@config_option
@force_option
@handle_errors
def check_command(inputs: tuple[Path, ...], fmt: str, strict: bool, out: Path | None,
                  resamples: int | None, jobs: int | None, config_path: Path | None,
                  force: bool) -> None:
    """Say, finding by finding, whether a sweep reproduces the paper.

    INPUTS are run folders (of `sbc simulate` or `sbc reproduce`: the
    manifest gives the config, a current metrics.csv is read instead of the
    logs), per-approach metrics tables (.csv, .parquet, .json) or MCAP logs.
    Each of the paper's qualitative simulation findings (success rates,
    completion times, helpfulness, friendliness, the policy illustration) gets
    a verdict yes / partly / no / untestable / n/a with the measured numbers,
    how many cases of evidence it rests on and how many are certain by the
    world's construction (shown, never counted), and, with --resamples N, the
    share of resamples of the run's sets that give the same verdict. The
    rules are in docs/findings.md.

    Exit codes: 0 ok (whatever the verdicts), 1 with --strict when a finding
    is "no" or "partly", or when no approach could be read, 2 usage error
    (including no input exists), 3 some inputs were skipped or a run is
    incomplete. The same trial given twice is counted once.

    \b
    Examples:
      sbc check runs/quick
      sbc check runs/quick/metrics.csv --format json --out findings.json
      sbc check runs/full --strict
      sbc check runs/full --resamples 100
    """
    from sbc_cli.check.run import check

    if out is not None:
        fmt = output_format(out, ("text", "json"), fmt if explicit("fmt") else None,
                            default=fmt)
    check_outputs([out], force, inputs)
    config = load_config(config_path) if config_path is not None else None
    result = check(list(inputs), config=config, strict=strict, resamples=resamples or 0,
                   jobs=resolve_jobs(jobs))
    refuse_inputs([out], result.files)
    warn_skipped(result.skipped)
    warn_incomplete(result.incomplete)
    for note in result.warnings:
        warn(f"note: {note}")
    text = result.json_text() if fmt == "json" else result.to_text()
    if out is not None:
        write_text(out, text)
        warn(f"wrote {out}")
        click.echo(result.header_lines()[0])
    else:
        click.echo(text, nl=False)
    status = result.status
    for line in status.failed:
        warn(line)
    finish(status)
