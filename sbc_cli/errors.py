"""Exceptions of sbc and the exit-code contract.

Library code raises these; the CLI turns them into one line on stderr and
the exit code below. Nothing here imports the rest of the package.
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
    "OutputExistsError",
    "PolicyError",
]

EXIT_OK = 0
"""Everything asked for was done."""
EXIT_FAILURE = 1
"""The command failed (or `check --strict` found a finding not reproduced)."""
EXIT_USAGE = 2
"""Bad arguments or options (click's own usage errors use 2 as well)."""
EXIT_PARTIAL = 3
"""Finished, but some inputs were skipped or some data was lost."""


class SbcError(Exception):
    """Base class; the message is the one line the CLI prints."""


class ConfigError(SbcError):
    """A config value the model or simulator cannot use."""


class LogError(SbcError):
    """A log file that cannot be read or lacks what is needed."""


class OutputExistsError(SbcError):
    """An output exists and --force was not given."""


class PolicyError(SbcError):
    """A policy that cannot be found or loaded."""
