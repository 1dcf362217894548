"""The options several commands share, each defined once: --out, --format, --seed, --jobs,
--executor/--scheduler, --force, --config, --sets, --quick, --resume, --keep-steps, the
level selectors (--intent-levels, --autonomy-levels), --policy, --mapping and --resamples;
and the --strict of the commands that read recordings (metrics, compare, report: any
warning exits 3; `sbc check --strict` is its own gate, exit 1 on a finding not reproduced).

A command takes the shared option it needs from here and adds only its own
(tests/test_exit_codes.py fails when a command module declares one of these
itself). What differs between commands is a parameter of the one definition
(what --out names, which formats --format offers, a pipeline's default sets),
never a second definition, so a seed is checked against the same range
everywhere, `--force` means the same thing everywhere, and the sets of
`--quick` in a help text are the value the run uses
(`sbc_cli.sim.defaults`). This module imports click, the standard library
and sbc's light modules only: `sbc CMD --help` must not pay for numpy,
pandas or scipy.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from sbc_cli.config import TrialConfig
from sbc_cli.model.names import PAPER_POLICIES
from sbc_cli.sim.defaults import JOBS_DEFAULT

__all__ = ["SEED", "SHARED_OPTIONS", "config_option", "executor_options", "force_option",
           "format_option", "jobs_option", "keep_steps_option", "level_options",
           "mapping_option", "out_option", "policy_option", "quick_option", "resamples_option",
           "resume_option", "seed_option", "sets_option", "strict_option"]

SHARED_OPTIONS: tuple[str, ...] = (
    "--out", "--format", "--seed", "--jobs", "--executor", "--scheduler", "--force",
    "--config", "--sets", "--quick", "--resume", "--keep-steps", "--intent-levels",
    "--autonomy-levels", "--policy", "--mapping", "--resamples")
"""The options defined here and nowhere else."""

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


def jobs_option(what: str = "Worker processes") -> Callable[[F], F]:
    """--jobs/-j, at least 1; None means `JOBS_DEFAULT`, as in the library
    (`sbc_cli.sim.defaults.resolve_jobs`); `what` says what the workers run."""
    return click.option("--jobs", "-j", type=click.IntRange(min=1), default=None,
                        help=f"{what} [default: {JOBS_DEFAULT}]; results do not depend on it.")


def sets_option(default: int, quick: int | None = None, source: str = "") -> Callable[[F], F]:
    """--sets, at least 1: `default` sets per condition (`source` says whose), or with a
    --quick of `quick` sets, None (the pipeline resolves it, `resolve_sets`)."""
    kind = click.IntRange(min=1)
    if quick is None:
        return click.option("--sets", type=kind, default=default, show_default=True,
                            help=f"Sets per condition{source}.")
    return click.option("--sets", type=kind, default=None,
                        help=f"Sets per condition [default: {default}{source}; {quick} with "
                             "--quick].")


def quick_option(sets: int, purpose: str, grid: str = "") -> Callable[[F], F]:
    """--quick: `sets` sets per condition on every condition of the config (`grid` names
    another grid); `purpose` says what it is for."""
    t = TrialConfig()
    every = grid or f"all {len(t.intent_levels_s) * len(t.autonomy_levels_m)} conditions"
    return click.option("--quick", is_flag=True,
                        help=f"{purpose}: {every} with {sets} set(s) each.")


def resume_option(help: str) -> Callable[[F], F]:
    """--resume: finish the interrupted run in OUT (`help` says what reruns)."""
    return click.option("--resume", is_flag=True, help=help)


KEEP_STEPS = "all, none, failures, sample:N (every N-th set) or failures+sample:N"
"""The spellings of --keep-steps (`sbc_cli.sim.unit.KeepSteps` parses them)."""


def keep_steps_option(default: str, note: str) -> Callable[[F], F]:
    """--keep-steps (default `default`): which approaches keep their step records; `note`
    says what does not depend on it."""
    return click.option("--keep-steps", default=default, show_default=True,
                        help=f"Which approaches keep their per-step records in the logs: "
                             f"{KEEP_STEPS}; the others keep their measures in the end "
                             f"event (docs/log-format.md).{' ' + note if note else ''}")


def level_options(what: str = "to run", default: str = "", hidden: bool = False
                  ) -> Callable[[F], F]:
    """--intent-levels and --autonomy-levels, e.g. 0,2,5 or 0-3 (None: all; parsed against
    the config by `sbc_cli.cli.common.parse_levels`); `what` says which levels they are."""
    extra = f" [default: {default}]" if default else ""
    intent = click.option("--intent-levels", default=None, hidden=hidden,
                          help=f"Intent levels {what}, e.g. 0,2,5 or 0-3{extra}.")
    autonomy = click.option("--autonomy-levels", default=None, hidden=hidden,
                            help=f"Autonomy levels {what}, e.g. 0-5{extra}.")

    def both(f: F) -> F:
        return intent(autonomy(f))

    return both


POLICY_SPELLINGS = (", ".join(PAPER_POLICIES)
                    + ", an 'sbc.policies' entry point or module:function")
"""What names a policy (docs/policies.md)."""


def policy_option(default: str | None = None) -> Callable[[F], F]:
    """--policy: one policy (`default`), or repeatable (parameter `policies`) when None."""
    if default is not None:
        return click.option("--policy", default=default, show_default=True,
                            help=f"{POLICY_SPELLINGS}.")
    return click.option("--policy", "policies", multiple=True,
                        help=f"Policy to run (repeatable): {POLICY_SPELLINGS}. Default: the "
                             "paper's three.")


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


mapping_option = click.option(
    "--mapping", "mapping_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="TOML mapping for recordings that are not sbc logs: MCAP, ROS 2 and ROS 1 bags "
         "(docs/mapping.md); a session table's own mapping wins for the bags it lists, "
         "with a warning.")
"""--mapping (parameter `mapping_path`): metrics, compare and report read foreign logs alike."""

strict_option = click.option(
    "--strict", is_flag=True,
    help="Exit 3 when any warning was printed (a mapping rule that matched nothing, an "
         "approach without an end, implausible units), as when an input is skipped.")
"""--strict of the commands that read recordings: every warning counts as data lost."""
