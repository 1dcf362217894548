"""A small simulation at the experiment's own uncertainty levels, to compare experiments with.

The Discussion's "the positive policy still had the lowest success rates,
but they were not that low as in the simulations" is checked against a
simulation at the experiment's wrong-target periods and autonomy offsets
under the simulation's trial rules (docs/world.md, "Finding rules").
`levels_rows` finds such rows in the inputs; when there are none, `sbc
check` runs `levels_simulation`: `sbc_cli.sim.sweep.simulate` with
`trial.intent_levels_s` = the experiment's periods and
`trial.autonomy_levels_m` = its offsets (every other key the run's config),
the three policies, `LEVELS_SETS` sets, seed `LEVELS_SEED`, in a temporary
folder whose logs keep no steps, returning the per-approach metrics rows the
sweep computed in memory. The same config gives the same rows; a process
computes them once per config. This module owns that comparison run; it
must not judge the findings or print.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from sbc_cli.config import Config
from sbc_cli.errors import RunInterruptedError, SbcError

__all__ = ["LEVELS_SEED", "LEVELS_SETS", "LevelsRun", "levels_config", "levels_rows",
           "levels_simulation", "rate"]

LEVELS_SETS = 10
"""Sets per condition: 60 approaches per policy and condition (6 bolts a set), about the
experiment's 370 trials of three approaches spread over 12 (condition, policy) cells, and
a few seconds on a laptop core (docs/findings.md)."""
LEVELS_SEED = 0
"""The sweep seed of the comparison run (the sweep's default seed): the config has none,
and a fixed one keeps the comparison deterministic."""

_CACHE: dict[tuple[str, int, int], LevelsRun] = {}


@dataclass(frozen=True)
class LevelsRun:
    """The comparison run: its rows (metrics columns), parameters, time, or why it failed."""

    rows: pd.DataFrame
    sets: int
    seed: int
    elapsed_s: float
    error: str = ""


def levels_config(config: Config) -> Config:
    """The config with the experiment's periods and offsets as the simulation's levels."""
    ex = config.experiment
    return dataclasses.replace(config, trial=dataclasses.replace(
        config.trial, intent_levels_s=tuple(sorted(set(ex.condition_intent_s))),
        autonomy_levels_m=tuple(sorted(set(ex.condition_autonomy_m)))))


def levels_rows(table: pd.DataFrame, config: Config) -> dict[str, pd.DataFrame]:
    """Simulated rows at each experiment condition's (period, offset), by condition label.

    `table` holds simulated rows (sbc check passes the rows with levels). They
    are matched to the `[experiment]` conditions by the experiment analysis's
    own rule (`condition_labels` on their `intent_tau_s` and
    `autonomy_offset_m`); only conditions whose rows hold the positive policy
    are given, so an empty dict means no simulation at the experiment's levels.
    """
    from sbc_cli.stats.experiment import condition_labels

    if table.empty or not {"policy", "success"} <= set(table.columns):
        return {}
    # the levels mark a row as simulated to condition_labels; here every row is
    bare = table.drop(columns=[c for c in ("intent_level", "autonomy_level", "condition",
                                           "session_kind") if c in table.columns])
    labels = condition_labels(bare, config.experiment).to_numpy()
    out = {}
    for label in config.experiment.conditions:
        rows = table[labels == label]
        if (rows["policy"].astype(str) == "positive").any():
            out[label] = rows
    return out


def levels_simulation(config: Config, sets: int = LEVELS_SETS, seed: int = LEVELS_SEED
                      ) -> LevelsRun:
    """Simulate the experiment's levels (all their combinations, the three policies)."""
    from sbc_cli.sim.sweep import simulate

    cfg = levels_config(config)
    key = (cfg.digest(), sets, seed)
    if key in _CACHE:
        return _CACHE[key]
    t0 = time.perf_counter()
    try:
        cfg.validate()
        with tempfile.TemporaryDirectory(prefix="sbc-levels-") as tmp:
            res = simulate(Path(tmp) / "run", cfg, sets=sets, seed=seed, metrics=True,
                           keep_steps="none", jobs=1)
            rows = pd.DataFrame([r for t in res.trials for r in t.metrics])
    except RunInterruptedError:
        # Ctrl-C stops sbc check too; the temporary run is gone, so nothing to resume
        raise KeyboardInterrupt from None
    except (SbcError, OSError, ValueError) as e:  # the finding says why; never a traceback
        run = LevelsRun(pd.DataFrame(), sets, seed, time.perf_counter() - t0,
                        f"{type(e).__name__}: {e}")
    else:
        run = LevelsRun(rows, sets, seed, time.perf_counter() - t0)
    _CACHE[key] = run
    return run


def rate(rows: pd.DataFrame, policy: str) -> float:
    """The policy's success rate in the rows, NaN without any."""
    from sbc_cli.files.tables import as_bool

    sel = rows[rows["policy"].astype(str) == policy]
    if sel.empty:
        return math.nan
    return float(as_bool(sel["success"]).fillna(False).astype(bool).mean())
