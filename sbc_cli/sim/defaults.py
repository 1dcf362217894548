"""How large a run is by default: sets per condition and worker processes, stated once.

The numbers every command and library call that runs a sweep shares: the
paper's sets per condition, the sets of `--quick` (every condition, a first
look and the edit-run loop of `sbc evaluate`), the sensitivity study's, the
resamples of the verdicts' stability, and what a `jobs` left out means.
`resolve_sets` and `resolve_jobs` turn what a caller gave into the numbers a
run uses, with the same usage errors for the CLI and the library;
`cli/options.py` builds its help texts from these values. Standard library
and `sbc_cli.config` only, so `sbc --help` can read them without loading
numpy.
"""

from __future__ import annotations

import os

from sbc_cli.config import Config
from sbc_cli.errors import ConfigError

__all__ = ["JOBS_DEFAULT", "PAPER_SETS", "QUICK_SETS", "RESAMPLES", "STUDY_QUICK_SETS",
           "STUDY_SETS", "resolve_jobs", "resolve_sets"]

PAPER_SETS = 100
"""The paper's sets per condition (600 approaches per policy and condition)."""
QUICK_SETS = 8
"""Sets per condition of `--quick` (`sbc reproduce`, `sbc evaluate`): all conditions, 48
approaches per policy and condition; docs/findings.md and docs/evaluate.md have the
measured times."""
STUDY_SETS = 6
"""Sets per condition of the sensitivity study (36 approaches per policy and condition)."""
STUDY_QUICK_SETS = 1
"""Sets per condition of `sbc sensitivity --quick`."""
RESAMPLES = 100
"""Resamples of a run's sets `sbc reproduce` makes by default for each finding's stability
(`sbc_cli.check.resample`; our choice, before any share was seen): the standard error of
a share is at most 5 points, 3 points at 90 %, enough to tell a verdict one resample in
ten overturns from a stable one; benchmarks/bench_resample.py measures what it adds."""
JOBS_DEFAULT = "one per CPU, os.cpu_count()"
"""What a `jobs` left out (None) means, in words, for the help texts and docstrings."""


def resolve_jobs(jobs: int | None) -> int:
    """Worker processes for `jobs`: as given, or one per CPU (`JOBS_DEFAULT`) when None.

    Raises:
        ConfigError: `jobs` below 1.
    """
    if jobs is None:
        return os.cpu_count() or 1
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"--jobs must be an integer >= 1, got {jobs!r}")
    return jobs


def resolve_sets(config: Config | None, sets: int | None, quick: bool, quick_sets: int,
                 default_sets: int) -> tuple[Config, int]:
    """A pipeline's validated config (default the documented one) and sets per condition:
    `default_sets`, or `quick_sets` with quick.

    Raises:
        ConfigError: a bad config, a --sets that contradicts --quick, or one below 1.
    """
    config = config if config is not None else Config()
    config.validate()
    if sets is None:
        sets = quick_sets if quick else default_sets
    elif quick and sets != quick_sets:
        raise ConfigError(f"--quick runs {quick_sets} set(s) per condition; do not also give "
                          f"--sets {sets}")
    if sets < 1:
        raise ConfigError(f"--sets must be >= 1, got {sets}")
    return config, sets
