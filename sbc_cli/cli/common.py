"""Shared pieces of the click layer: error handling, diagnostics, progress, --resume.

The CLI is thin: a command parses options, calls one library function and
prints its result; the options it shares with other commands are
`sbc_cli.cli.options`. Library errors (`SbcError`) become one line on stderr and
the exit code their class carries (`sbc_cli.errors`); `--debug` on the group
shows the traceback. Every diagnostic is one line: control characters from
file names or log contents are escaped, so a hostile string cannot break a
line or send terminal escapes. docs/robustness.md is the long form.
"""

from __future__ import annotations

import contextlib
import functools
import re
import sys
import time
import traceback
import unicodedata
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, NoReturn, TextIO, TypeVar

import click

from sbc_cli.errors import EXIT_FAILURE, EXIT_USAGE, ConfigError, SbcError, Status

__all__ = [
    "handle_errors",
    "fail",
    "error",
    "warn",
    "warn_skipped",
    "warn_incomplete",
    "one_line",
    "explicit",
    "finish",
    "naming_config",
    "parse_levels",
    "resumed",
    "Progress",
    "sweep_executor",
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


def fail(message: str, code: int = EXIT_FAILURE) -> NoReturn:
    """Print one line on stderr and exit with code (`handle_errors`' end of an error)."""
    error(message)
    sys.exit(code)


def error(message: str) -> None:
    """Print one error line on stderr (`sbc: error: ...`) without ending the command."""
    click.echo(f"sbc: error: {one_line(message)}", err=True)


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


def finish(status: Status, strict: bool = False) -> None:
    """End a command that finished with the exit code of its result's `status`, after its
    output: the one rule of `Status.exit_code` (0, 1 or 3; with `strict`, a warning makes
    it 3). The only place a command's exit code is decided (tests/test_exit_codes.py)."""
    code = status.exit_code(strict)
    if code:
        click.get_current_context().exit(code)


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


_CONFIG_KEY = re.compile(r"^[a-z_]+\.[A-Za-z_]+ ")


@contextlib.contextmanager
def naming_config(config_path: Path | None) -> Iterator[None]:
    """A config value refused later (e.g. model.E by the calibration) names the file too."""
    try:
        yield
    except ConfigError as e:
        if config_path is not None and _CONFIG_KEY.match(str(e)):
            raise ConfigError(f"{config_path}: {e}") from None
        raise


_GIVEN_BY = {"config": ("config_path",), "sets": ("sets", "quick"),
             "conditions": ("intent_levels", "autonomy_levels")}
"""The command-line options that stand for a run option (default: its own name)."""


def resumed(out: Path, **values: Any) -> dict[str, Any]:
    """--resume: `values` (named as the run's options: config, sets, seed, conditions, ...)
    with each one not given on the command line replaced by the run's own."""
    from sbc_cli.sim.sweep import resume_options

    run = resume_options(out)
    return {key: value if any(explicit(p) for p in _GIVEN_BY.get(key, (key,))) else run[key]
            for key, value in values.items()}


@contextlib.contextmanager
def sweep_executor(executor: str, jobs: int | None, scheduler: str | None) -> Iterator[Any]:
    """The executor --executor/--jobs/--scheduler name (`make_executor`), closed after use
    (a Dask client the command opened)."""
    from sbc_cli.sim.defaults import resolve_jobs
    from sbc_cli.sim.executors import DaskExecutor, make_executor

    runner = make_executor(executor, resolve_jobs(jobs), scheduler)
    try:
        yield runner
    finally:
        if isinstance(runner, DaskExecutor):
            runner.close()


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


_ = EXIT_USAGE  # re-exported meaning: click's usage errors exit 2 as well
