"""The options every command shares, each defined once: --out, --format, --seed, --jobs,
--executor/--scheduler, --resamples, --force and --config.

A command takes the shared option it needs from here and adds only its own.
What differs between commands is a parameter of the one definition (what
--out names, which formats --format offers), never a second definition, so
a seed is checked against the same range everywhere and `--force` means the
same thing everywhere. This module imports click and the standard library
only: `sbc CMD --help` must not pay for numpy, pandas or scipy.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

__all__ = ["SEED", "config_option", "executor_options", "force_option", "format_option",
           "jobs_option", "out_option", "resamples_option", "seed_option"]

F = TypeVar("F", bound=Callable[..., Any])

class _Seed(click.IntRange):
    name = "integer"

    def _describe_range(self) -> str:  # click's would print 9223372036854775807
        return "0 to 2**63 - 1"


SEED = _Seed(min=0, max=2**63 - 1)
"""Every seed: non-negative (numpy's SeedSequence refuses negative ones) and within int64."""

FORCE_HELP = ("Replace what this command wrote before in the output (sbc's own files: a run's "
              "logs, manifest and outputs, a session's recorded logs and manifest); files sbc "
              "did not write are never removed.")


def out_option(help: str, *, folder: bool, required: bool = True) -> Callable[[F], F]:
    """--out: a run or session folder (`folder`) or one file; `help` says what goes there."""
    kind = click.Path(file_okay=not folder, dir_okay=folder, path_type=Path)
    return click.option("--out", "out", type=kind, required=required, default=None, help=help)


def format_option(*choices: str, help: str = "Summary format on stdout.") -> Callable[[F], F]:
    """--format (parameter `fmt`) with the command's choices; the first is the default."""
    return click.option("--format", "fmt", type=click.Choice(choices), default=choices[0],
                        show_default=True, help=help)


def seed_option(help: str = "Sweep seed.") -> Callable[[F], F]:
    """--seed in `SEED`, default 0."""
    return click.option("--seed", type=SEED, default=0, show_default=True, help=help)


def executor_options(choices: tuple[str, ...]) -> Callable[[F], F]:
    """--executor (`choices`, the first the default: `sbc_cli.sim.executors.EXECUTORS`) and
    --scheduler ADDRESS, where a sweep's units run."""
    executor = click.option(
        "--executor", type=click.Choice(choices), default=choices[0], show_default=True,
        help="local: this process or --jobs workers; dask: a dask.distributed cluster.")
    scheduler = click.option(
        "--scheduler", default=None, metavar="ADDRESS",
        help="Dask scheduler address for --executor dask, e.g. tcp://head:8786.")

    def both(f: F) -> F:
        return executor(scheduler(f))

    return both


def jobs_option(help: str = "Worker processes [default: os.cpu_count()]; results do not "
                            "depend on it.") -> Callable[[F], F]:
    """--jobs/-j, at least 1; None means one per CPU (the library's default)."""
    return click.option("--jobs", "-j", type=click.IntRange(min=1), default=None, help=help)


def resamples_option(default_text: str) -> Callable[[F], F]:
    """--resamples N (>= 0): resamples of a run's sets for each finding's stability
    (docs/findings.md); None means the command's library default, `default_text`."""
    return click.option("--resamples", type=click.IntRange(min=0), default=None,
                        help="Resamples of the run's sets (the paired unit) after which each "
                             "finding says how often its verdict came out the same; 0 for "
                             f"none [default: {default_text}].")


config_option = click.option(
    "--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="TOML config file (see docs/config.md); defaults are the documented ones.",
)
force_option = click.option("--force", is_flag=True, help=FORCE_HELP)
