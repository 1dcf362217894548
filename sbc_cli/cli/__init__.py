"""The `sbc` command group; each subcommand lives in its own module here.

Exit codes (the contract scripts rely on): 0 ok, 1 failure, 2 usage error
(bad option or config), 3 finished but some inputs were skipped or data lost.
"""

from __future__ import annotations

import warnings

import click

from sbc_cli import __version__

__all__ = ["main"]


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, "--version", prog_name="sbc")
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
    from sbc_cli.cli.simulate import simulate_command

    main.add_command(simulate_command)
    from sbc_cli.cli.merge import merge_command
    main.add_command(merge_command)
    from sbc_cli.cli.metrics import metrics_command
    main.add_command(metrics_command)
    from sbc_cli.cli.compare import compare_command
    main.add_command(compare_command)
    from sbc_cli.cli.report import report_command
    main.add_command(report_command)
    from sbc_cli.cli.check import check_command
    main.add_command(check_command)
    from sbc_cli.cli.reproduce import reproduce_command
    main.add_command(reproduce_command)
    from sbc_cli.cli.evaluate import evaluate_command
    main.add_command(evaluate_command)
    from sbc_cli.cli.sensitivity import sensitivity_command
    main.add_command(sensitivity_command)
    from sbc_cli.cli.teleop import teleop_command
    main.add_command(teleop_command)
    from sbc_cli.cli.experiment import experiment_command
    main.add_command(experiment_command)


_register()
