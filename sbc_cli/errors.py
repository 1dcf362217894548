"""Exceptions of sbc and the exit-code contract.

Library code raises these; the CLI turns them into one line on stderr and
the exit code each class carries (`exit_code`). Nothing here imports the
rest of the package. docs/robustness.md lists every case and its code.
"""

from __future__ import annotations

__all__ = [
    "EXIT_OK",
    "EXIT_FAILURE",
    "EXIT_USAGE",
    "EXIT_PARTIAL",
    "SbcError",
    "ConfigError",
    "LogError",
    "NoInputError",
    "OutputError",
    "OutputExistsError",
    "PolicyError",
    "PolicyFailedError",
    "RunInterruptedError",
]

EXIT_OK = 0
"""Everything asked for was done."""
EXIT_FAILURE = 1
"""The command failed (or `check --strict` found a finding not reproduced)."""
EXIT_USAGE = 2
"""Bad arguments, options, config values or policy specs (click's own usage errors use 2)."""
EXIT_PARTIAL = 3
"""Finished, but some inputs were skipped or some data was lost."""


class SbcError(Exception):
    """Base class; the message is the one line the CLI prints."""

    exit_code = EXIT_FAILURE


class ConfigError(SbcError):
    """A config value, option or argument the model, simulator or command cannot use."""

    exit_code = EXIT_USAGE


class LogError(SbcError):
    """A log file that cannot be read or lacks what is needed."""


class NoInputError(ConfigError):
    """None of the inputs named on the command line exists (a usage error)."""


class OutputExistsError(SbcError):
    """An output exists and --force was not given (or it names an input)."""

    exit_code = EXIT_USAGE


class OutputError(SbcError):
    """An output that could not be written (read-only folder, full disk, ...)."""

    def __init__(self, path: object, problem: str):
        super().__init__(f"{path}: cannot write: {problem}")
        self.path = path
        self.problem = problem

    def __reduce__(self) -> tuple[type, tuple[object, str]]:  # crosses process boundaries
        return type(self), (self.path, self.problem)


class PolicyError(SbcError):
    """A policy that cannot be found or loaded, or a spec that names none (exit 2)."""

    exit_code = EXIT_USAGE


class PolicyFailedError(PolicyError):
    """A policy raised or returned an unusable alpha while a sweep ran it (exit 1)."""

    exit_code = EXIT_FAILURE


class RunInterruptedError(SbcError):
    """A run stopped by SIGINT/SIGTERM; the message says how to resume it."""
