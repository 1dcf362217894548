"""`sbc report`: parse options, call `render_report`, print what was written.

The command owns the options only; its exit code is the one rule of the
result's `Status` (`sbc_cli.cli.common.finish`): 0 when every input was
used, 3 when the report was written but some inputs were skipped or logs a
sweep's manifest planned are not on disk, 1 when no input held any approach
(nothing written), 2 for usage errors (a bad config, an existing --out
without --force). The report is `sbc_cli.report.render.render_report`.
"""

from __future__ import annotations

from pathlib import Path

import click

from sbc_cli.cli.common import finish, handle_errors, warn, warn_incomplete, warn_skipped
from sbc_cli.cli.options import (
    config_option,
    force_option,
    mapping_option,
    out_option,
    strict_option,
)
from sbc_cli.config import Config, load_config
from sbc_cli.errors import ConfigError

__all__ = ["report_command"]


@click.command("report")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@out_option("The HTML file to write (one self-contained file).", folder=False)
@click.option("--title", default=None, help="Report title (default: names the inputs).")
@click.option("--findings", "with_findings", is_flag=True,
              help="Also evaluate the paper's findings (as sbc check does) and add them as a "
                   "section, with the verdict counts at the top of the report.")
@mapping_option
@config_option
@force_option
@strict_option
@handle_errors
def report_command(inputs: tuple[Path, ...], out: Path, title: str | None,
                   with_findings: bool, mapping_path: Path | None,
                   config_path: Path | None, force: bool, strict: bool) -> None:
    """One self-contained HTML report with the paper's figures, tables and config.

    INPUTS are run folders of `sbc simulate` (manifest.json, logs/, and
    perhaps a metrics table from `sbc metrics`), logs (MCAP, ROS bags read
    through --mapping or a session table), experiment folders, or
    per-approach metrics tables (.csv, .parquet, .json). Metrics are computed
    from the logs unless a folder's table covers all of its logs. Partial
    data is drawn as far as it goes and the report says what is missing.
    Without --config the config of the run's manifest is used.

    Exit codes: 0 ok, 1 no input held any approach, 2 usage error (including
    an existing --out without --force, or no input exists), 3 written but
    some inputs were skipped or planned logs are missing (or, with --strict,
    anything was warned about).

    \b
    Examples:
      sbc report runs/smoke --out runs/smoke/report.html
      sbc report runs/smoke/metrics.csv --out report.html --title "Smoke sweep"
      sbc report sample_logs --out r.html --findings
    """
    from sbc_cli.recordings.mapping import load_mapping
    from sbc_cli.report.render import render_report

    if with_findings and mapping_path is not None:
        raise ConfigError("--findings with --mapping: the findings read bags only through a "
                          "session table that names their mapping (sessions.toml beside the "
                          "bags, docs/mapping.md); add one, or drop --findings")
    config = load_config(config_path) if config_path is not None else None
    mapping = (load_mapping(mapping_path, (config or Config()).inputs.max_metadata_bytes)
               if mapping_path is not None else None)
    sections = []
    if with_findings:
        from sbc_cli.check.run import check

        sections = [check(list(inputs), config=config).report_section()]
    result = render_report(list(inputs), out, config=config, force=force, title=title,
                           sections=sections, mapping=mapping)
    warn_skipped(result.skipped)
    warn_skipped(result.dropped)
    warn_incomplete(result.incomplete)
    for path, note in result.file_warnings:
        warn(f"warning: {path}: {note}")
    for note in result.warnings:
        warn(f"note: {note}")
    click.echo(f"wrote {out} ({result.n_approaches} approaches: {result.described}; "
               f"{len(result.figures)} figures)")
    missing = [m for m in result.missing if not m.startswith("Input skipped")]
    if missing:
        click.echo(f"  {len(missing)} item(s) under 'What is missing' in the report")
    finish(result.status, strict)
