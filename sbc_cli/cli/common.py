"""Shared pieces of the click layer: error handling, diagnostics, shared options.

The CLI is thin: a command parses options, calls one library function and
prints its result. Library errors (`SbcError`) become one line on stderr and
the exit code their class carries (`sbc_cli.errors`); `--debug` on the group
shows the traceback. Every diagnostic is one line: control characters from
file names or log contents are escaped, so a hostile string cannot break a
line or send terminal escapes. docs/robustness.md is the long form.
"""

from __future__ import annotations

import functools
import sys
import traceback
import unicodedata
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

import click

from sbc_cli.errors import EXIT_FAILURE, EXIT_USAGE, SbcError

__all__ = [
    "handle_errors",
    "fail",
    "warn",
    "warn_skipped",
    "warn_incomplete",
    "one_line",
    "config_option",
    "force_option",
    "explicit",
]

F = TypeVar("F", bound=Callable[..., Any])

MAX_LINE = 2000
"""Longest diagnostic printed; longer ones are cut with an ellipsis."""


def one_line(text: str) -> str:
    """`text` as one printable line: control and separator characters escaped, length capped."""
    out = []
    for ch in str(text):
        if ch == "\t":
            out.append(" ")
        elif unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp", "Cs"):
            out.append(ch.encode("unicode_escape").decode("ascii") if ord(ch) < 0x10000
                       else f"\\U{ord(ch):08x}")
        else:
            out.append(ch)
    line = "".join(out)
    return line if len(line) <= MAX_LINE else line[:MAX_LINE - 1] + "\u2026"


def fail(message: str, code: int = EXIT_FAILURE) -> None:
    """Print one line on stderr and exit with code."""
    click.echo(f"sbc: error: {one_line(message)}", err=True)
    sys.exit(code)


def warn(message: str) -> None:
    """Print one diagnostic line on stderr."""
    click.echo(f"sbc: {one_line(message)}", err=True)


def warn_skipped(skipped: Iterable[tuple[Path | str, str]]) -> None:
    """One stderr line per input that was not used: `sbc: skipped FILE: REASON`."""
    for path, reason in skipped:
        warn(f"skipped {path}: {reason}")


def warn_incomplete(runs: Iterable[tuple[Path | str, str]]) -> None:
    """One stderr line per run folder whose manifest plans logs that were never written."""
    for path, reason in runs:
        warn(f"{path}: {reason}")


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
        except SbcError as e:
            if debug:
                traceback.print_exc()
            fail(str(e), e.exit_code)
        except KeyboardInterrupt:
            fail("interrupted", EXIT_FAILURE)
        except MemoryError:
            if debug:
                traceback.print_exc()
            fail("out of memory", EXIT_FAILURE)
        except OSError as e:  # the environment (disk full, permissions), not a bug in sbc
            if debug:
                traceback.print_exc()
            where = f"{e.filename}: " if e.filename else ""
            fail(f"{where}{e.strerror or e}", EXIT_FAILURE)
        except Exception as e:  # last resort: still one line, never a traceback
            if debug:
                traceback.print_exc()
            fail(f"internal error: {type(e).__name__}: {e} (rerun with --debug)", EXIT_FAILURE)

    return wrapper  # type: ignore[return-value]


def explicit(name: str) -> bool:
    """True when the option `name` of the current command was given on the command line."""
    ctx = click.get_current_context()
    source = ctx.get_parameter_source(name)
    return source is not None and source.name == "COMMANDLINE"


config_option = click.option(
    "--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="TOML config file (see docs/config.md); defaults are the documented ones.",
)
force_option = click.option("--force", is_flag=True, help="Overwrite existing outputs.")

_ = EXIT_USAGE  # re-exported meaning: click's usage errors exit 2 as well
