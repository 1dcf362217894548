"""The `sbc` command group; each subcommand lives in its own module here.

Exit codes (the contract scripts rely on): 0 ok, 1 failure, 2 usage error
(bad option or config), 3 finished but some inputs were skipped or data lost.

Start-up: the command modules import click, the standard library and sbc's
light modules (errors, config, option vocabularies) at module level, and the
library a command calls inside the command, so `sbc --help` and `sbc CMD
--help` load no numpy, pandas, scipy or pybullet (tests/test_startup.py).
"""

from __future__ import annotations

import warnings

import click

__all__ = ["main"]


def _version(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    if not value or ctx.resilient_parsing:
        return
    from sbc_cli import __version__

    click.echo(f"sbc, version {__version__}")
    ctx.exit()


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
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
    from sbc_cli.cli.merge import merge_command
    from sbc_cli.cli.metrics import metrics_command
    from sbc_cli.cli.report import report_command
    from sbc_cli.cli.reproduce import reproduce_command
    from sbc_cli.cli.sensitivity import sensitivity_command
    from sbc_cli.cli.simulate import simulate_command
    from sbc_cli.cli.teleop import teleop_command

    for command in (simulate_command, merge_command, metrics_command, compare_command,
                    report_command, check_command, reproduce_command, evaluate_command,
                    sensitivity_command, teleop_command, experiment_command):
        main.add_command(command)


_register()
