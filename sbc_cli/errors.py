"""Exceptions of sbc and the exit-code contract.

Library code raises these; the CLI turns them into one line on stderr and
the exit code each class carries (`exit_code`). A command that finishes
ends with the code of its result's `Status` (what was skipped, what is
incomplete, what failed, its warnings): `Status.exit_code` is the one rule
that turns it into 0, 1 or 3, for every command. Nothing here imports the
rest of the package. docs/robustness.md lists every case and its code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "EXIT_OK",
    "EXIT_FAILURE",
    "EXIT_USAGE",
    "EXIT_PARTIAL",
    "Status",
    "SbcError",
    "ConfigError",
    "LogError",
    "NoDataError",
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


@dataclass
class Status:
    """What a finished command left out, in the one shape every result carries (`status`).

    Attributes:
        skipped: (input, reason) for every input, log or row that was not used.
        incomplete: (run, reason) for every run whose planned data is not all there.
        failed: one line per part of the job that failed although the command finished
            (a failed variant of a study, a gate, nothing usable among the inputs).
        warnings: one line per note that did not stop anything (a typo in a mapping,
            implausible units, a partial grid).
    """

    skipped: list[tuple[Path | str, str]] = field(default_factory=list)
    incomplete: list[tuple[Path | str, str]] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def exit_code(self, strict: bool = False) -> int:
        """The one rule: 1 when something failed; else 3 when an input was skipped, a run is
        incomplete or, with `strict`, there is a warning; else 0."""
        if self.failed:
            return EXIT_FAILURE
        if self.skipped or self.incomplete or (strict and self.warnings):
            return EXIT_PARTIAL
        return EXIT_OK

    def __add__(self, other: Status) -> Status:
        return Status([*self.skipped, *other.skipped], [*self.incomplete, *other.incomplete],
                      [*self.failed, *other.failed], [*self.warnings, *other.warnings])

    def to_json(self, strict: bool = False) -> dict[str, Any]:
        """The keys every JSON output of a command carries about what it left out."""
        return {"skipped_files": [{"file": str(p), "reason": r} for p, r in self.skipped],
                "incomplete": [{"run": str(p), "reason": r} for p, r in self.incomplete],
                "failed": list(self.failed), "warnings": list(self.warnings),
                "exit_code": self.exit_code(strict)}


class SbcError(Exception):
    """Base class; the message is the one line the CLI prints."""

    exit_code = EXIT_FAILURE


class ConfigError(SbcError):
    """A config value, option or argument the model, simulator or command cannot use."""

    exit_code = EXIT_USAGE


class LogError(SbcError):
    """A log file that cannot be read or lacks what is needed."""


class NoDataError(SbcError):
    """The inputs exist, but none of them held anything the command can use (exit 1)."""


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
