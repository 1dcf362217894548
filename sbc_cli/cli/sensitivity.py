"""`sbc sensitivity`: rerun a reduced sweep per moved parameter; which findings survive.

The command parses the options, calls `sbc_cli.check.sensitivity.sensitivity`
and prints the table (also written to OUT/sensitivity.{txt,md,csv,json}).
Exit codes: 0 ok, 1 failure (the baseline run failed), 2 usage error
(including an existing study without --force), 3 when some variants failed.
"""

from __future__ import annotations

import os
from pathlib import Path

import click

from sbc_cli.cli.common import config_option, force_option, handle_errors, warn
from sbc_cli.cli.simulate import parse_levels
from sbc_cli.config import load_config
from sbc_cli.errors import EXIT_OK, EXIT_PARTIAL

__all__ = ["sensitivity_command"]


@click.command("sensitivity")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Study folder: variants/<name>/ runs and sensitivity.{txt,md,csv,json}.")
@click.option("--sets", type=click.IntRange(min=1), default=None,
              help="Sets per condition [default: 6; 1 with --quick].")
@click.option("--quick", is_flag=True, help="One set per condition.")
@click.option("--jobs", "-j", type=click.IntRange(min=1), default=None,
              help="Variants run in parallel [default: os.cpu_count()].")
@click.option("--seed", type=int, default=0, show_default=True,
              help="Sweep seed (the same for every variant).")
@click.option("--intent-levels", default="0,2,5", show_default=True,
              help="Intent levels of the reduced sweep.")
@click.option("--autonomy-levels", default="0,2,5", show_default=True,
              help="Autonomy levels of the reduced sweep.")
@config_option
@force_option
@handle_errors
def sensitivity_command(out: Path, sets: int | None, quick: bool, jobs: int | None, seed: int,
                        intent_levels: str, autonomy_levels: str, config_path: Path | None,
                        force: bool) -> None:
    """Which of the paper's findings survive when each key parameter moves?

    Moves D, E, Gamma, A', mu_theta, the success radius, the stuck window and
    the time limit by a stated amount (±25 %; E +25 %/-15 %, D with E =
    D^2/0.8) and switches the sigma-estimate reading, reruns a reduced sweep
    (intent L0/L2/L5 x autonomy L0/L2/L5 by default) with the same seed for
    the baseline and each variant, and re-evaluates every finding. A finding
    survives a variant when its verdict equals the baseline's. The default
    run takes about 10 minutes on two cores. See docs/calibration.md.

    Exit codes: 0 ok, 1 the baseline failed, 2 usage error, 3 some variants
    failed.

    \b
    Examples:
      sbc sensitivity --out runs/sensitivity
      sbc sensitivity --out runs/sens-quick --quick
    """
    from sbc_cli.check.sensitivity import sensitivity

    config = load_config(config_path)
    il = parse_levels(intent_levels, len(config.trial.intent_levels_s), "intent")
    al = parse_levels(autonomy_levels, len(config.trial.autonomy_levels_m), "autonomy")
    study = sensitivity(out, config, sets=sets, quick=quick,
                        jobs=jobs if jobs is not None else (os.cpu_count() or 1), seed=seed,
                        intent_levels=il, autonomy_levels=al, force=force,
                        log=lambda msg: warn(msg))
    click.echo(study.to_text(), nl=False)
    click.echo(f"wrote {out / 'sensitivity.md'} (and .txt, .csv, .json)")
    failed = [v for v in study.variants if v.error]
    for v in failed:
        warn(f"variant {v.variant.name} failed: {v.error}")
    code = EXIT_PARTIAL if failed else EXIT_OK
    if code:
        click.get_current_context().exit(code)
