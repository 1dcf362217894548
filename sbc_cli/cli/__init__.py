"""The `sbc` command group; each subcommand lives in its own module here.

Exit codes (the contract scripts rely on): 0 ok, 1 failure, 2 usage error
(bad option or config), 3 finished but some inputs were skipped or data lost.

Start-up: the command modules import click, the standard library and sbc's
light modules (errors, config, option vocabularies) at module level, and the
library a command calls inside the command, so `sbc --help` and `sbc CMD
--help` load no numpy, pandas, scipy or pybullet (tests/test_startup.py).
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from typing import Any

import click

from sbc_cli.cli.common import one_line

__all__ = ["main"]


class _UsageLine(click.UsageError):
    """A usage error shown as sbc shows every error: one `sbc: error:` line on stderr."""

    def show(self, file: Any = None) -> None:
        where = f" (see '{self.ctx.command_path} --help')" if self.ctx is not None else ""
        click.echo(f"sbc: error: {one_line(self.format_message())}{where}", file=file,
                   err=file is None)


@contextlib.contextmanager
def _usage_on_one_line() -> Iterator[None]:
    try:
        yield
    except _UsageLine:
        raise
    except click.UsageError as e:  # click's own is a usage block of four lines
        raise _UsageLine(e.format_message(), e.ctx) from None


class _Group(click.Group):
    """The `sbc` group: a usage error of the group or of any command is one line, exit 2."""

    def make_context(self, info_name: str | None, args: list[str],
                     parent: click.Context | None = None, **extra: Any) -> click.Context:
        with _usage_on_one_line():
            return super().make_context(info_name, args, parent, **extra)

    def invoke(self, ctx: click.Context) -> Any:
        with _usage_on_one_line():
            return super().invoke(ctx)


def _version(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    if not value or ctx.resilient_parsing:
        return
    from sbc_cli import __version__

    click.echo(f"sbc, version {__version__}")
    ctx.exit()


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"],
                                           "max_content_width": 100})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True, callback=_version,
              help="Show the version and exit.")
@click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
def main(debug: bool) -> None:
    """Uncertainty-aware shared-control arbitration: simulate, measure, compare, report.

    Exit codes: 0 ok, 1 failure, 2 usage error, 3 finished but some inputs
    were skipped.

    Example: sbc simulate --sets 2 --out runs/smoke
    """
    if not debug:  # stderr carries sbc's own lines only; --debug shows library warnings
        warnings.simplefilter("ignore")


def _register() -> None:
    # Imported here so each command module stays independent of the others.
    from sbc_cli.cli.check import check_command
    from sbc_cli.cli.compare import compare_command
    from sbc_cli.cli.evaluate import evaluate_command
    from sbc_cli.cli.experiment import experiment_command
    from sbc_cli.cli.inspect import inspect_command
    from sbc_cli.cli.merge import merge_command
    from sbc_cli.cli.metrics import metrics_command
    from sbc_cli.cli.report import report_command
    from sbc_cli.cli.reproduce import reproduce_command
    from sbc_cli.cli.sensitivity import sensitivity_command
    from sbc_cli.cli.simulate import simulate_command
    from sbc_cli.cli.teleop import teleop_command

    for command in (simulate_command, merge_command, inspect_command, metrics_command,
                    compare_command,
                    report_command, check_command, reproduce_command, evaluate_command,
                    sensitivity_command, teleop_command, experiment_command):
        main.add_command(command)


_register()
