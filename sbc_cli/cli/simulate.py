"""`sbc simulate`: parse options, call `sbc_cli.sim.sweep.simulate`, print a summary."""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import TextIO

import click

from sbc_cli.cli.common import config_option, force_option, handle_errors
from sbc_cli.config import load_config
from sbc_cli.errors import ConfigError
from sbc_cli.sim.design import all_conditions
from sbc_cli.sim.sweep import INTENT_MODELS, simulate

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


@click.command("simulate")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Run folder for the logs and manifest.json.")
@click.option("--sets", type=click.IntRange(min=1), default=100, show_default=True,
              help="Sets per condition (the paper: 100).")
@click.option("--seed", type=int, default=0, show_default=True, help="Sweep seed.")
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
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text",
              show_default=True, help="Summary format on stdout.")
@config_option
@force_option
@handle_errors
def simulate_command(out: Path, sets: int, seed: int, jobs: int | None, policies: tuple[str, ...],
                     intent_levels: str | None, autonomy_levels: str | None, mode: str | None,
                     intent_model: str, foxglove: bool, keep_steps: str, fmt: str,
                     config_path: Path | None, force: bool) -> None:
    """Run the paper's simulation sweep in the headless PyBullet MICO scene.

    Each set draws its initial condition once and runs every policy from it;
    each trial approaches all six bolts and is written as one MCAP log under
    OUT/logs/, with OUT/manifest.json listing what was planned and written.

    Example: sbc simulate --sets 2 --out runs/smoke
    """
    config = load_config(config_path)
    if mode is not None:
        config = dataclasses.replace(config, trial=dataclasses.replace(config.trial, mode=mode))
    il = parse_levels(intent_levels, len(config.trial.intent_levels_s), "intent")
    al = parse_levels(autonomy_levels, len(config.trial.autonomy_levels_m), "autonomy")
    conditions = [c for c in all_conditions(config) if c.intent_level in il
                  and c.autonomy_level in al]
    result = simulate(out, config, sets=sets, seed=seed, conditions=conditions,
                      policies=policies or ("positive", "negative", "bell"),
                      jobs=jobs or os.cpu_count() or 1,
                      foxglove=foxglove, intent_model=intent_model, force=force,
                      progress=Progress("simulate"), keep_steps=keep_steps)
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
