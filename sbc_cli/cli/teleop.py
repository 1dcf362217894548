"""`sbc teleop`: parse options, call `sbc_cli.teleop.protocol.run_teleop`, print the outcome.

The shared options of the live commands (device, view, live stream, pacing)
are defined here once and reused by `sbc experiment`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from sbc_cli.cli.common import finish, handle_errors
from sbc_cli.cli.options import (
    config_option,
    force_option,
    out_option,
    policy_option,
    seed_option,
)
from sbc_cli.config import DEVICES, Config, load_config
from sbc_cli.errors import ConfigError, RunInterruptedError
from sbc_cli.model.names import REFERENCE_POLICY

__all__ = ["teleop_command", "live_options", "session_factory", "with_device"]


def live_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """--device, --view/--no-view, --live/--no-live, --realtime/--no-realtime, --foxglove."""
    for opt in reversed([
        click.option("--device", type=click.Choice(DEVICES), default=None,
                     help="Input device (default: the config's teleop.device, keyboard). "
                          "'scripted' steers itself to the true bolt: a dry run, not a person."),
        click.option("--view/--no-view", default=True, show_default=True,
                     help="Open the live window (SDL_VIDEODRIVER=dummy runs it headless)."),
        click.option("--live/--no-live", default=True, show_default=True,
                     help="Stream to Foxglove on ws://127.0.0.1:<teleop.foxglove_port>."),
        click.option("--realtime/--no-realtime", default=True, show_default=True,
                     help="Pace the loop at the control rate (--no-realtime: as fast as "
                          "possible, for scripted dry runs)."),
        click.option("--foxglove", is_flag=True,
                     help="Also write the Foxglove 3D channels into the logs."),
    ]):
        func = opt(func)
    return func


def with_device(config: Config, device: str | None) -> Config:
    """The config with --device applied."""
    if device is None:
        return config
    return dataclasses.replace(config, teleop=dataclasses.replace(config.teleop, device=device))


def session_factory(config: Config, view: bool, live: bool, realtime: bool,
                    foxglove: bool) -> Callable[[], Any]:
    """A callable opening the `LiveSession` the options ask for."""
    def open_session() -> Any:
        from sbc_cli.teleop.session import LiveSession

        return LiveSession(config, view=view, live_port=config.teleop.foxglove_port if live
                           else None, foxglove_log=foxglove, realtime=realtime)
    return open_session


def parse_bolts(text: str | None) -> tuple[int, ...] | None:
    if text is None:
        return None
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"--bolts: cannot read {text!r} (use e.g. 0,3,5)") from None


@click.command("teleop")
@out_option("The trial's log (.mcap), sbc's log format with source 'sbc teleop'.",
            folder=False)
@policy_option(REFERENCE_POLICY)
@click.option("--condition", default=None,
              help="Experiment condition label (experiment.conditions; default the first, LL).")
@click.option("--bolts", default=None, help="Bolts to approach in order, e.g. 0,3,5 "
                                              "(default: the condition's three).")
@seed_option("Seed of the condition's draws (as in sbc experiment).")
@live_options
@config_option
@force_option
@handle_errors
def teleop_command(out: Path, policy: str, condition: str | None, bolts: str | None, seed: int,
                   device: str | None, view: bool, live: bool, realtime: bool, foxglove: bool,
                   config_path: Path | None, force: bool) -> None:
    """Drive the MICO live with a device under shared control; write one trial's log.

    The device's two axes move the tip in the camera's X-Y plane (depth is
    left to the true bolt, as in the paper); the robot input, policy,
    uncertainty injection, outcome rules and log are the sweep's. Esc, the
    window's close button or button 1 stops (the log is then not written).

    Examples:

        sbc teleop --out trial.mcap --device joystick --policy bell --condition HH

        SDL_VIDEODRIVER=dummy sbc teleop --out dry.mcap --device scripted --no-live --no-realtime
    """
    from sbc_cli.teleop.protocol import run_teleop
    from sbc_cli.teleop.session import SessionInterruptedError

    config = with_device(load_config(config_path), device)
    factory = session_factory(config, view, live, realtime, foxglove)
    if live:
        click.echo(f"Foxglove: ws://127.0.0.1:{config.teleop.foxglove_port}", err=True)
    try:
        res = run_teleop(out, config, factory, policy=policy, condition=condition, seed=seed,
                         bolts=parse_bolts(bolts), force=force)
    except SessionInterruptedError as e:
        raise RunInterruptedError(f"{e}; no log written") from None
    click.echo(f"wrote {res.path} ({res.condition}, {res.policy}, bolts "
               f"{','.join(map(str, res.bolts))}, {res.n_steps} steps, {res.size} bytes)")
    for b, o, d in zip(res.bolts, res.outcomes, res.durations, strict=True):
        click.echo(f"  bolt {b}: {o} after {d:.2f} s")
    finish(res.status)
