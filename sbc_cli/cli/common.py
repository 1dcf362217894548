"""Shared pieces of the click layer: error handling, output guards, formats.

The CLI is thin: a command parses options, calls one library function and
prints its result. Library errors (`SbcError`) become one line on stderr and
the exit code of `sbc_cli.errors`; `--debug` on the group shows the traceback.
"""

from __future__ import annotations

import functools
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from sbc_cli.errors import EXIT_FAILURE, EXIT_USAGE, ConfigError, OutputExistsError, SbcError

__all__ = ["handle_errors", "check_output", "fail", "warn", "config_option", "force_option"]

F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: int = EXIT_FAILURE) -> None:
    """Print one line on stderr and exit with code."""
    click.echo(f"sbc: error: {message}", err=True)
    sys.exit(code)


def warn(message: str) -> None:
    """Print one diagnostic line on stderr."""
    click.echo(f"sbc: {message}", err=True)


def handle_errors(func: F) -> F:
    """Turn library errors into one stderr line and the documented exit code."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        ctx = click.get_current_context()
        debug = bool(ctx.find_root().params.get("debug"))
        try:
            return func(*args, **kwargs)
        except (click.ClickException, click.exceptions.Exit, click.Abort, SystemExit):
            raise
        except (ConfigError, OutputExistsError) as e:
            if debug:
                traceback.print_exc()
            fail(str(e), EXIT_USAGE)
        except SbcError as e:
            if debug:
                traceback.print_exc()
            fail(str(e), EXIT_FAILURE)
        except KeyboardInterrupt:
            fail("interrupted", EXIT_FAILURE)
        except Exception as e:  # last resort: still one line, never a traceback
            if debug:
                traceback.print_exc()
            fail(f"internal error: {type(e).__name__}: {e} (rerun with --debug)", EXIT_FAILURE)

    return wrapper  # type: ignore[return-value]


def check_output(path: Path, force: bool) -> None:
    """Refuse to overwrite an existing output unless --force."""
    if path.exists() and not force:
        raise OutputExistsError(f"{path}: exists; use --force to overwrite")


config_option = click.option(
    "--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="TOML config file (see docs/config.md); defaults are the documented ones.",
)
force_option = click.option("--force", is_flag=True, help="Overwrite existing outputs.")
