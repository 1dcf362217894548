"""`sbc reproduce`: simulate, metrics, compare, check and report into one run folder.

The command parses the options, calls `sbc_cli.pipelines.reproduce.reproduce`
and prints the verdict counts and the files. Exit codes: 0 ok, 1 failure,
2 usage error (including an existing run folder without --force), 3 when
some logs could not be read back.
"""

from __future__ import annotations

from pathlib import Path

import click

from sbc_cli.cli.common import (
    Progress,
    finish,
    handle_errors,
    naming_config,
    parse_levels,
    resumed,
    sweep_executor,
    warn,
    warn_skipped,
)
from sbc_cli.cli.options import (
    config_option,
    executor_options,
    force_option,
    jobs_option,
    keep_steps_option,
    level_options,
    out_option,
    quick_option,
    resamples_option,
    resume_option,
    seed_option,
    sets_option,
)
from sbc_cli.config import load_config
from sbc_cli.sim.defaults import PAPER_SETS, QUICK_SETS, RESAMPLES, resolve_jobs
from sbc_cli.sim.executors import EXECUTORS

__all__ = ["reproduce_command"]


@click.command("reproduce")
@out_option("The run folder (logs/, manifest.json, metrics.csv, compare.*, findings.*, "
            "report.html, reproduce.json).", folder=True)
@sets_option(PAPER_SETS, QUICK_SETS, ", the paper's")
@quick_option(QUICK_SETS, "A first look")
@jobs_option("Worker processes for the sweep and the metrics")
@seed_option()
@resume_option("Finish an interrupted reproduce run in OUT: its logs are verified by SHA-256, "
               "only the missing ones run, then every later stage reruns.")
@keep_steps_option("all", "The metrics are the same either way.")
@executor_options(EXECUTORS)
@resamples_option(str(RESAMPLES))
@level_options("to run (a partial look; tests)", hidden=True)
@config_option
@force_option
@handle_errors
def reproduce_command(out: Path, sets: int | None, quick: bool, jobs: int | None, seed: int,
                      resume: bool, keep_steps: str, executor: str, scheduler: str | None,
                      resamples: int | None, intent_levels: str | None,
                      autonomy_levels: str | None, config_path: Path | None,
                      force: bool) -> None:
    """Reproduce the paper's simulation results and say which findings hold.

    Runs the sweep (all 36 conditions, three policies), computes the metrics,
    the Mann-Whitney comparisons and the success rates, evaluates the paper's
    findings (`sbc check`) and renders the HTML report with a findings
    section, all into OUT. See docs/findings.md.

    Exit codes: 0 ok, 1 failure or interrupted (the message gives the
    resume command), 2 usage error (an existing OUT needs --force or
    --resume), 3 finished but some logs could not be read back.

    \b
    Examples:
      sbc reproduce --quick --out runs/quick
      sbc reproduce --out runs/full --jobs 2
      sbc reproduce --resume --out runs/full
      sbc reproduce --executor dask --scheduler tcp://head:8786 --out runs/full
    """
    from sbc_cli.pipelines.reproduce import reproduce
    from sbc_cli.sim.design import Condition

    config = load_config(config_path)
    conditions = None
    if resume:  # the run's own options, where none is given
        config, sets, seed, keep_steps, conditions = resumed(
            out, config=config, sets=sets, seed=seed, keep_steps=keep_steps,
            conditions=None).values()
    if intent_levels is not None or autonomy_levels is not None:
        il = parse_levels(intent_levels, len(config.trial.intent_levels_s), "intent")
        al = parse_levels(autonomy_levels, len(config.trial.autonomy_levels_m), "autonomy")
        conditions = [Condition(i, a) for i in il for a in al]
    jobs = resolve_jobs(jobs)
    with naming_config(config_path), sweep_executor(executor, jobs, scheduler) as runner:
        result = reproduce(out, config, sets=sets, quick=quick, jobs=jobs,
                           seed=seed, force=force, conditions=conditions,
                           progress=Progress("simulate"), log=lambda msg: warn(msg),
                           keep_steps=keep_steps, resume=resume, executor=runner,
                           **({} if resamples is None else {"resamples": resamples}))
    warn_skipped(result.skipped)
    click.echo(f"reproduced into {out} in {result.elapsed_s:.0f} s: {len(result.table)} "
               f"approaches, {len(result.check.conditions)} conditions, {result.sets} set(s)")
    click.echo(f"  findings: {result.check.counts_text()} (details: {out / 'findings.txt'})")
    click.echo(f"  report:   {result.report}")
    finish(result.status)
