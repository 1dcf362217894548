"""`sbc experiment`: parse options, call `sbc_cli.teleop.protocol.run_experiment`, report."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import click

from sbc_cli.cli.common import finish, handle_errors
from sbc_cli.cli.options import config_option, force_option, out_option, seed_option
from sbc_cli.cli.teleop import live_options, session_factory, with_device
from sbc_cli.config import load_config
from sbc_cli.errors import ConfigError, RunInterruptedError

__all__ = ["experiment_command"]


@click.command("experiment")
@click.option("--participant", required=True,
              help="The lab's participant id (free text; store no names here).")
@out_option("Session folder: manifest.json, logs/, questionnaire.csv.", folder=True)
@seed_option("Experiment seed: the conditions' draws and the trial order.")
@click.option("--questionnaire", type=click.Choice(["terminal", "window", "none"]),
              default="terminal", show_default=True,
              help="Where the participant answers the statements after each trial.")
@live_options
@config_option
@force_option
@handle_errors
def experiment_command(participant: str, out: Path, seed: int, questionnaire: str,
                       device: str | None, view: bool, live: bool, realtime: bool,
                       foxglove: bool, config_path: Path | None, force: bool) -> None:
    """Run the paper's experiment protocol for one participant, resumable.

    One trial per policy per condition (experiment.conditions: LL, LH, HL,
    HH), three bolts each, in a random order drawn from the seed and the
    participant id and recorded in OUT/manifest.json; after each trial the
    questionnaire goes to OUT/questionnaire.csv. Approaches end by the
    sweep's outcome rule with the experimenter's window and time limit
    (experiment.stuck_window, experiment.time_limit; 1 s and 40 s by
    default). Interrupted, the same command resumes at the first trial not
    done. The folder feeds sbc metrics, compare, report and check.

    Examples:

        sbc experiment --participant P07 --out sessions/P07 --device joystick

        SDL_VIDEODRIVER=dummy sbc experiment --participant dry --out /tmp/dry \\
            --device scripted --questionnaire none --no-live --no-realtime
    """
    from sbc_cli.teleop.protocol import run_experiment
    from sbc_cli.teleop.questionnaire import WindowQuestioner
    from sbc_cli.teleop.session import SessionInterruptedError

    config = with_device(load_config(config_path), device)
    if questionnaire == "window" and not view:
        raise ConfigError("--questionnaire window needs the live window (drop --no-view)")
    factory = session_factory(config, view, live, realtime, foxglove)
    questioners = {"terminal": lambda session: TerminalQuestioner(),
                   "window": lambda session: WindowQuestioner(session.view, session.events),
                   "none": None}
    try:
        res = run_experiment(out, participant, config, factory, seed=seed,
                             questioner=questioners[questionnaire],
                             force=force, progress=lambda line: click.echo(line, err=True))
    except SessionInterruptedError as e:
        raise RunInterruptedError(f"{e}; the trial under way was dropped; run the same "
                                  "command again to resume") from None
    if res.resumed_from:
        click.echo(f"resumed after {res.resumed_from} trial(s)")
    state = "complete" if res.complete else "incomplete"
    click.echo(f"session {participant}: {len(res.done)} trial(s) recorded, {state}; "
               f"{res.out}")
    finish(res.status)


class TerminalQuestioner:
    """click prompts on the terminal, one statement at a time, re-asked until valid."""

    def ask(self, statements: Sequence[str], low: int, high: int, title: str) -> list[int]:
        from sbc_cli.teleop.questionnaire import scale_help

        click.echo(f"\n{title}\nHow much do you agree? ({scale_help(low, high)})")
        return [int(click.prompt(f"  {k}. {text}", type=click.IntRange(low, high)))
                for k, text in enumerate(statements, start=1)]
