"""`sbc sensitivity`: rerun the sweep per moved parameter or rule; which findings survive.

This module owns the command's options and output only: it parses them,
calls `sbc_cli.pipelines.sensitivity.sensitivity` and prints the study's text
(also written to OUT/sensitivity.{txt,md,csv,json}).
Exit codes: 0 ok, 1 failure (the baseline or any variant failed: the study
is still written, a failed variant marked "error"), 2 usage error (including
an existing study without --force).
"""

from __future__ import annotations

from pathlib import Path

import click

from sbc_cli.cli.common import finish, handle_errors, parse_levels, warn
from sbc_cli.cli.options import (
    config_option,
    force_option,
    jobs_option,
    keep_steps_option,
    level_options,
    out_option,
    quick_option,
    seed_option,
    sets_option,
)
from sbc_cli.config import load_config
from sbc_cli.sim.defaults import STUDY_QUICK_SETS, STUDY_SETS

__all__ = ["sensitivity_command"]


@click.command("sensitivity")
@out_option("Study folder: variants/<name>/ runs and sensitivity.{txt,md,csv,json}.",
            folder=True)
@sets_option(STUDY_SETS, STUDY_QUICK_SETS)
@quick_option(STUDY_QUICK_SETS, "A first look", grid="the study's grid")
@jobs_option("Variants run in parallel")
@seed_option("Sweep seed (the same for every variant).")
@level_options("of the study's grid", default="all")
@keep_steps_option("none", "The verdicts are the same either way.")
@config_option
@force_option
@handle_errors
def sensitivity_command(out: Path, sets: int | None, quick: bool, jobs: int | None, seed: int,
                        intent_levels: str | None, autonomy_levels: str | None, keep_steps: str,
                        config_path: Path | None, force: bool) -> None:
    """Which of the paper's findings survive when each key parameter or rule moves?

    Moves D, E, Gamma, A', mu_theta, the success radius and the time limit by
    a stated amount (±25 %; E -15/+25/+100 %, D with E = D^2/0.8), runs the
    outcome rule's pre-registered grid (the stuck window W = 1, 2, 3, 5, 7,
    10 s under the stall rule and under the old progress rule, the
    nominal-target radius 1 cm, 4 cm or anywhere, the wrong bolt any or
    nearest) and switches the sigma-estimate reading. Each runs the same
    grid (all six intent x all six autonomy levels by default) with the
    baseline's seed, and every finding is re-evaluated as `sbc check` does. A
    finding survives a variant when its verdict equals the baseline's. The
    output gives the verdicts, the success rates per policy, intent and
    autonomy level of every run, and the outcome rule each ran under. See
    docs/calibration.md for the variants and the wall time.

    Exit codes: 0 ok, 1 the baseline or a variant failed (the study is still
    written, the variant marked "error"), 2 usage error.

    \b
    Examples:
      sbc sensitivity --out runs/sensitivity
      sbc sensitivity --out runs/sens-quick --quick
    """
    from sbc_cli.pipelines.sensitivity import sensitivity

    config = load_config(config_path)
    il = parse_levels(intent_levels, len(config.trial.intent_levels_s), "intent")
    al = parse_levels(autonomy_levels, len(config.trial.autonomy_levels_m), "autonomy")
    study = sensitivity(out, config, sets=sets, quick=quick,
                        jobs=jobs, seed=seed,
                        intent_levels=il, autonomy_levels=al, force=force,
                        keep_steps=keep_steps, log=lambda msg: warn(msg))
    click.echo(study.to_text(), nl=False)
    click.echo(f"wrote {out / 'sensitivity.md'} (and .txt, .csv, .json)")
    for line in study.status.failed:
        warn(line)
    finish(study.status)
