"""`sbc simulate`: parse options, call `sbc_cli.sim.sweep.simulate`, print a summary."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from sbc_cli.cli.common import (
    Progress,
    finish,
    handle_errors,
    naming_config,
    parse_levels,
    resumed,
    sweep_executor,
)
from sbc_cli.cli.options import (
    config_option,
    executor_options,
    force_option,
    format_option,
    jobs_option,
    keep_steps_option,
    level_options,
    out_option,
    policy_option,
    resume_option,
    seed_option,
    sets_option,
)
from sbc_cli.config import MODES, load_config
from sbc_cli.model.names import INTENT_MODELS, PAPER_POLICIES
from sbc_cli.sim.defaults import PAPER_SETS
from sbc_cli.sim.executors import EXECUTORS

if TYPE_CHECKING:
    from sbc_cli.config import Config
    from sbc_cli.sim.sweep import SweepResult

__all__ = ["simulate_command"]


def sweep_arguments(given: dict[str, Any], out: Path, resume: bool) -> dict[str, Any]:
    """`simulate` keyword arguments from the options; with --resume, the run's own options
    fill in every option not given on the command line."""
    from sbc_cli.sim.design import all_conditions
    from sbc_cli.sim.sweep import Shard

    config = load_config(given.pop("config_path"))
    il, al, mode = given.pop("intent_levels"), given.pop("autonomy_levels"), given.pop("mode")
    conditions = None
    if il is not None or al is not None or not resume:
        levels = (parse_levels(il, len(config.trial.intent_levels_s), "intent"),
                  parse_levels(al, len(config.trial.autonomy_levels_m), "autonomy"))
        conditions = [c for c in all_conditions(config) if c.intent_level in levels[0]
                      and c.autonomy_level in levels[1]]
    args: dict[str, Any] = {"config": config, "conditions": conditions, **given,
                            "policies": given["policies"] or PAPER_POLICIES,
                            "shard": Shard.parse(given["shard"]) if given["shard"] else None}
    if resume:
        args = resumed(out, **args)
    if mode is not None:
        cfg: Config = args["config"]
        args["config"] = dataclasses.replace(cfg, trial=dataclasses.replace(cfg.trial, mode=mode))
    return args


def summary_lines(summary: dict[str, Any], out: Path, mode: str) -> list[str]:
    """The text summary of a sweep on stdout."""
    lines = [f"wrote {summary['trials']} logs ({summary['approaches']} approaches, "
             f"{summary['steps']} steps) to {out} in {summary['elapsed_s']:.1f} s, "
             f"{summary['bytes_per_approach'] / 1024:.1f} KiB per approach"]
    lines += [f"  {policy:>10}: success {100 * rate:5.1f} %"
              for policy, rate in summary["success_rate"].items()]
    tr = summary["tracking"]
    if tr["steps"]:
        lines.append(f"  tracking |dtip - m dt| over {tr['steps']} steps: "
                     f"p50 {1e3 * tr['p50_m']:.4f} mm, p99 {1e3 * tr['p99_m']:.4f} mm, "
                     f"max {1e3 * tr['max_m']:.4f} mm ({mode} mode)")
    cal = summary["calibration"]
    lines.append("  sigma_n (m): " + ", ".join(f"{v:.4f}" for v in cal["sigma_n"]))
    lines.append("  sigma_a (m): " + ", ".join(f"{v:.4f}" for v in cal["sigma_a"]))
    return lines


def _run(out: Path, args: dict[str, Any], executor: str, jobs: int | None,
         scheduler: str | None, force: bool, resume: bool) -> SweepResult:
    from sbc_cli.sim.sweep import simulate

    with sweep_executor(executor, jobs, scheduler) as runner:
        result: SweepResult = simulate(out, force=force, resume=resume, executor=runner,
                                       progress=Progress("simulate"), **args)
    return result


@click.command("simulate")
@out_option("Run folder for the logs and manifest.json.", folder=True)
@sets_option(PAPER_SETS, source=" (the paper's)")
@seed_option()
@jobs_option()
@policy_option()
@level_options()
@click.option("--mode", type=click.Choice(MODES), default=None,
              help=f"Stepping mode (default: the config's, {MODES[0]}).")
@click.option("--intent-model", type=click.Choice(INTENT_MODELS), default=INTENT_MODELS[0],
              show_default=True,
              help="injected: the paper's wrong-target period; inferred: eye-hand inference.")
@click.option("--foxglove", is_flag=True, help="Also write Foxglove 3D channels (/tf, /sbc/scene).")
@keep_steps_option("all", "")
@resume_option("Finish the interrupted run in OUT: its logs are verified by SHA-256 and only "
               "the missing ones run; the run's own options are used.")
@click.option("--shard", default=None, metavar="I/N",
              help="Run only part I of N of the plan (array jobs); `sbc merge` joins them.")
@executor_options(EXECUTORS)
@format_option("text", "json")
@config_option
@force_option
@handle_errors
def simulate_command(out: Path, jobs: int | None, resume: bool, executor: str,
                     scheduler: str | None, fmt: str, force: bool, **given: Any) -> None:
    """Run the paper's simulation sweep in the headless PyBullet MICO scene.

    Each set draws its initial condition once and runs every policy from it;
    each trial approaches all six bolts and is written as one MCAP log under
    OUT/logs/, with OUT/manifest.json listing what was planned and written.
    Ctrl-C stops within seconds and keeps the finished logs; --resume
    finishes the run with logs identical to an uninterrupted one.

    Exit codes: 0 ok, 1 failure or interrupted (the message gives the resume
    command), 2 usage error (including an existing run without --force or
    --resume).

    \b
    Examples:
      sbc simulate --sets 2 --out runs/smoke
      sbc simulate --resume --out runs/smoke
      sbc simulate --sets 100 --shard 3/10 --out runs/part3
      sbc simulate --sets 100 --executor dask --scheduler tcp://head:8786 --out runs/full
    """
    with naming_config(given["config_path"]):
        args = sweep_arguments(given, out, resume)
        result = _run(out, args, executor, jobs, scheduler, force, resume)
    summary = result.summary()
    if fmt == "json":
        click.echo(json.dumps(summary, indent=2))
    else:
        click.echo("\n".join(summary_lines(summary, out, args["config"].trial.mode)))
    finish(result.status)
