"""How sure each verdict is: the simulation findings again on resamples of the run's sets.

The set is a sweep's paired unit: every policy of a set starts from the set's
initial condition (docs/evaluate.md, "Paired and unpaired tests"), and the
sets of a condition are independent draws. A resample draws, in every
condition, as many sets as the run has there, uniformly with replacement,
and keeps every policy's approaches of each drawn set; the compare result is
computed again on it at the run's thresholds, and every simulation finding
is evaluated with the run's world (the illustration is one deterministic
run without sets: its findings are not resampled). A finding's stability is
the share of resamples that give the run's own verdict; under
`FRAGILE_BELOW` it is marked fragile. Resample b draws from
`stream(seed, STREAM_RESAMPLE, b)`, so the shares are the same on any number
of workers. This module resamples and counts; the findings' rules are
theirs, every test `sbc_cli.stats`'.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from sbc_cli.check.construction import World
from sbc_cli.check.rules import Finding, FindingResult, Stability
from sbc_cli.config import Config
from sbc_cli.sim.defaults import RESAMPLES

__all__ = ["FRAGILE_BELOW", "RESAMPLES", "ResampleRun", "resample_verdicts"]

FRAGILE_BELOW = 0.90
"""A verdict is fragile when fewer than 90 % of the resamples give it (our choice, before
any share was seen): more than one resample in ten telling another story is a verdict a
reader should not take without that caveat."""

_COLUMNS = ("intent_level", "autonomy_level", "set", "policy", "success", "completion_time",
            "helpfulness", "friendliness", "sim_outcome", "intent_tau_s", "wrong_closest_m",
            "wrong_reached_s", "end_to_nominal_m")
"""The columns the simulation findings read (sim_view), all a resample needs to carry."""


@dataclass(frozen=True)
class ResampleRun:
    """What was resampled and how: the JSON's `resampling` key."""

    resamples: int
    threshold: float
    seed: int
    unit: str = "set (per condition, with replacement; every policy of a drawn set kept)"
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"resamples": self.resamples, "threshold": self.threshold, "seed": self.seed,
                "unit": self.unit, "note": self.note}


def _set_rows(table: pd.DataFrame) -> list[list[np.ndarray]]:
    """Per condition (sorted), the row positions of each of its sets (sorted)."""
    groups = table.groupby(["intent_level", "autonomy_level", "set"], sort=True).indices
    by_cond: dict[tuple[Any, Any], list[np.ndarray]] = {}
    for (i, a, _s), rows in sorted(groups.items()):
        by_cond.setdefault((i, a), []).append(np.asarray(rows))
    return [by_cond[k] for k in sorted(by_cond)]


def _draw(sets: list[list[np.ndarray]], seed: int, b: int) -> np.ndarray:
    """The row positions of resample b: per condition, its sets drawn with replacement."""
    from sbc_cli.sim.design import STREAM_RESAMPLE, stream

    rng = stream(seed, STREAM_RESAMPLE, b)
    picked = [cond[k] for cond in sets for k in rng.integers(0, len(cond), size=len(cond))]
    return np.concatenate(picked) if picked else np.zeros(0, dtype=np.int64)


def _verdicts(args: tuple[pd.DataFrame, str, World, list[str], int, list[int]]
              ) -> list[dict[str, str]]:
    """The findings' verdicts on each of the given resamples (a worker's chunk)."""
    from sbc_cli.check.simulation import FINDINGS, evaluate_findings
    from sbc_cli.config import config_from_dict
    from sbc_cli.stats.compare import compare

    table, config_json, world, ids, seed, chunk = args
    config = config_from_dict(json.loads(config_json))
    chosen = [f for f in FINDINGS if f.id in set(ids)]
    sets = _set_rows(table)
    out = []
    for b in chunk:
        t = table.iloc[_draw(sets, seed, b)].reset_index(drop=True)
        # the findings read the compare result's tests, not its rates (SimData has its own)
        cmp = compare(t, thresholds=config.stats.sim_thresholds, rates=False)
        out.append({r.id: r.verdict for r in
                    evaluate_findings(t, cmp, None, chosen, config, world)})
    return out


def resample_verdicts(table: pd.DataFrame, results: Sequence[FindingResult],
                      findings: Sequence[Finding], config: Config, world: World,
                      resamples: int = RESAMPLES, seed: int = 0, jobs: int = 1,
                      threshold: float = FRAGILE_BELOW) -> tuple[dict[str, Stability],
                                                                 ResampleRun]:
    """Each simulation finding's share of resamples with its verdict.

    Args:
        table: the run's simulated per-approach rows (with `set`).
        results: the findings' verdicts on the run itself.
        findings: the findings evaluated (those that need the sweep are resampled).
        resamples: how many resamples; 0 makes none.
        seed: the resamples' seed (the run's sweep seed).
        jobs: worker processes (the shares do not depend on it).
    """
    run = ResampleRun(resamples, threshold, seed)
    needs = {f.id: f.needs for f in findings}
    sweep = [r for r in results if needs.get(r.id) == "sweep" and r.verdict != "n/a"]
    missing = [c for c in ("intent_level", "autonomy_level", "set") if c not in table.columns]
    if resamples <= 0 or not sweep or missing or table.empty:
        why = ("opt-in: --resamples N" if resamples <= 0 else
               f"the table has no {', '.join(missing)} column" if missing else
               "no simulation finding to resample")
        return {}, ResampleRun(0, threshold, seed, note=why)
    cols = [c for c in _COLUMNS if c in table.columns]
    sub = table[cols].reset_index(drop=True)
    ids = [r.id for r in sweep]
    chunks = [list(range(resamples))[k::max(1, jobs)] for k in range(max(1, jobs))]
    chunks = [c for c in chunks if c]
    items = [(sub, config.to_json(), world, ids, seed, c) for c in chunks]
    if len(items) == 1:
        got = [_verdicts(items[0])]
    else:
        from sbc_cli.sim.executors import ProcessExecutor, enumerate_unordered

        done = dict(enumerate_unordered(ProcessExecutor(len(items)), _verdicts, items))
        got = [done[k] for k in range(len(items))]
    verdicts = [v for chunk in got for v in chunk]
    own = {r.id: r.verdict for r in sweep}
    out = {fid: Stability(sum(v.get(fid) == own[fid] for v in verdicts), len(verdicts),
                          threshold) for fid in ids}
    return out, run
