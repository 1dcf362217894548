"""`sbc simulate`: parse options, call `sbc_cli.sim.sweep.simulate`, print a summary."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import re
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TextIO

import click

from sbc_cli.cli.common import config_option, explicit, force_option, handle_errors
from sbc_cli.config import load_config
from sbc_cli.errors import ConfigError
from sbc_cli.sim.design import all_conditions
from sbc_cli.sim.executors import EXECUTORS, DaskExecutor, make_executor
from sbc_cli.sim.sweep import INTENT_MODELS, Shard, resume_options, simulate

__all__ = ["simulate_command", "Progress", "parse_levels"]


class Progress:
    """A progress bar with ETA on a terminal; plain lines otherwise (CI logs)."""

    def __init__(self, label: str, stream: TextIO | None = None, every_s: float = 10.0):
        self.label = label
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.start = time.monotonic()
        self.last = 0.0
        self.every_s = every_s

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        elapsed = now - self.start
        eta = elapsed / done * (total - done) if done else float("nan")
        if self.tty:
            width = 30
            filled = int(width * done / total)
            bar = "#" * filled + "-" * (width - filled)
            msg = f"\r{self.label} [{bar}] {done}/{total} {elapsed:5.0f}s ETA {eta:5.0f}s"
            print(msg, end="\n" if done == total else "", file=self.stream, flush=True)
        elif done == total or now - self.last >= self.every_s:
            self.last = now
            print(f"{self.label}: {done}/{total} units, {elapsed:.0f}s elapsed, ETA {eta:.0f}s",
                  file=self.stream, flush=True)


def parse_levels(text: str | None, n: int, what: str) -> list[int]:
    """'0,2,5' or '0-3' or None (all) to a list of level indices."""
    if text is None:
        return list(range(n))
    levels: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                lo, hi = (int(v) for v in part.split("-", 1))
                levels.extend(range(lo, hi + 1))
            else:
                levels.append(int(part))
        except ValueError:
            raise ConfigError(
                f"--{what}-levels: cannot read {part!r} (use e.g. 0,2,5 or 0-3)"
            ) from None
    bad = [v for v in levels if not 0 <= v < n]
    if bad:
        raise ConfigError(f"--{what}-levels: {bad} outside 0..{n - 1}")
    return sorted(set(levels))


_CONFIG_KEY = re.compile(r"^[a-z_]+\.[A-Za-z_]+ ")


@contextlib.contextmanager
def naming_config(config_path: Path | None) -> Iterator[None]:
    """A config value refused later (e.g. model.E by the calibration) names the file too."""
    try:
        yield
    except ConfigError as e:
        if config_path is not None and _CONFIG_KEY.match(str(e)):
            raise ConfigError(f"{config_path}: {e}") from None
        raise


def sweep_arguments(given: dict[str, Any], out: Path, resume: bool) -> dict[str, Any]:
    """`simulate` keyword arguments from the options; with --resume, the run's own options
    fill in every option not given on the command line."""
    config = load_config(given["config_path"])
    if given["mode"] is not None:
        config = dataclasses.replace(config, trial=dataclasses.replace(config.trial,
                                                                       mode=given["mode"]))
    if resume:
        run = resume_options(out)
        if not (explicit("config_path") or explicit("mode")):
            config = run["config"]
    il = parse_levels(given["intent_levels"], len(config.trial.intent_levels_s), "intent")
    al = parse_levels(given["autonomy_levels"], len(config.trial.autonomy_levels_m), "autonomy")
    args: dict[str, Any] = {
        "config": config, "sets": given["sets"], "seed": given["seed"],
        "conditions": [c for c in all_conditions(config) if c.intent_level in il
                       and c.autonomy_level in al],
        "policies": given["policies"] or ("positive", "negative", "bell"),
        "intent_model": given["intent_model"], "foxglove": given["foxglove"],
        "keep_steps": given["keep_steps"],
        "shard": Shard.parse(given["shard"]) if given["shard"] else None,
    }
    if resume:
        option = {"sets": "sets", "seed": "seed", "policies": "policies",
                  "intent_model": "intent_model", "foxglove": "foxglove",
                  "keep_steps": "keep_steps", "shard": "shard"}
        for key, name in option.items():
            if not explicit(name):
                args[key] = run[key]
        if not (explicit("intent_levels") or explicit("autonomy_levels")):
            args["conditions"] = run["conditions"]
    return args


@click.command("simulate")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Run folder for the logs and manifest.json.")
@click.option("--sets", type=click.IntRange(min=1), default=100, show_default=True,
              help="Sets per condition (the paper: 100).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Sweep seed (>= 0).")
@click.option("--jobs", "-j", type=click.IntRange(min=1), default=None,
              help="Worker processes [default: os.cpu_count()]; results do not depend on it.")
@click.option("--policy", "policies", multiple=True,
              help="Policy to run (repeatable): positive, negative, bell, an 'sbc.policies' "
                   "entry point or module:function. Default: the paper's three.")
@click.option("--intent-levels", default=None, help="Intent levels to run, e.g. 0,2,5 or 0-3.")
@click.option("--autonomy-levels", default=None, help="Autonomy levels to run, e.g. 0-5.")
@click.option("--mode", type=click.Choice(["kinematic", "dynamic"]), default=None,
              help="Stepping mode (default: the config's, kinematic).")
@click.option("--intent-model", type=click.Choice(list(INTENT_MODELS)), default="injected",
              show_default=True,
              help="injected: the paper's wrong-target period; inferred: eye-hand inference.")
@click.option("--foxglove", is_flag=True, help="Also write Foxglove 3D channels (/tf, /sbc/scene).")
@click.option("--keep-steps", default="all", show_default=True,
              help="Which approaches keep their per-step records: all, none, failures, "
                   "sample:N (every N-th set) or failures+sample:N; the others keep their "
                   "measures in the end event (docs/log-format.md).")
@click.option("--resume", is_flag=True,
              help="Finish the interrupted run in OUT: its logs are verified by SHA-256 and "
                   "only the missing ones run; the run's own options are used.")
@click.option("--shard", default=None, metavar="I/N",
              help="Run only part I of N of the plan (array jobs); `sbc merge` joins them.")
@click.option("--executor", type=click.Choice(list(EXECUTORS)), default="local",
              show_default=True,
              help="local: this process or --jobs workers; dask: a dask.distributed cluster.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Dask scheduler address for --executor dask, e.g. tcp://head:8786.")
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text",
              show_default=True, help="Summary format on stdout.")
@config_option
@force_option
@handle_errors
def simulate_command(out: Path, sets: int, seed: int, jobs: int | None, policies: tuple[str, ...],
                     intent_levels: str | None, autonomy_levels: str | None, mode: str | None,
                     intent_model: str, foxglove: bool, keep_steps: str, resume: bool,
                     shard: str | None, executor: str, scheduler: str | None, fmt: str,
                     config_path: Path | None, force: bool) -> None:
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
    given = dict(config_path=config_path, mode=mode, intent_levels=intent_levels,
                 autonomy_levels=autonomy_levels, sets=sets, seed=seed, policies=policies,
                 intent_model=intent_model, foxglove=foxglove, keep_steps=keep_steps,
                 shard=shard)
    with naming_config(config_path):
        args = sweep_arguments(given, out, resume)
        runner = make_executor(executor, jobs or os.cpu_count() or 1, scheduler)
        try:
            result = simulate(out, force=force, resume=resume, executor=runner,
                              progress=Progress("simulate"), **args)
        finally:
            if isinstance(runner, DaskExecutor):
                runner.close()
    config = args["config"]
    summary = result.summary()
    if fmt == "json":
        click.echo(json.dumps(summary, indent=2))
        return
    click.echo(f"wrote {summary['trials']} logs ({summary['approaches']} approaches, "
               f"{summary['steps']} steps) to {out} in {summary['elapsed_s']:.1f} s, "
               f"{summary['bytes_per_approach'] / 1024:.1f} KiB per approach")
    for policy, rate in summary["success_rate"].items():
        click.echo(f"  {policy:>10}: success {100 * rate:5.1f} %")
    tr = summary["tracking"]
    if tr["steps"]:
        click.echo(f"  tracking |dtip - m dt| over {tr['steps']} steps: "
                   f"p50 {1e3 * tr['p50_m']:.4f} mm, p99 {1e3 * tr['p99_m']:.4f} mm, "
                   f"max {1e3 * tr['max_m']:.4f} mm ({config.trial.mode} mode)")
    cal = summary["calibration"]
    click.echo("  sigma_n (m): " + ", ".join(f"{v:.4f}" for v in cal["sigma_n"]))
    click.echo("  sigma_a (m): " + ", ".join(f"{v:.4f}" for v in cal["sigma_a"]))
