"""Every finding's rule can say no: on an input built from a real run it is not "yes".

One small real sweep (all 36 conditions, 2 sets, the three policies, the
default world) and the policy illustration are the data; for each finding an
input is built from them by one of the operations a rule should notice (two
policies' labels swapped, a measure shifted, a level's order reversed, some
approaches of one cell made to fail, two illustration runs swapped), and the
finding's verdict on it must not be "yes". A rule that cannot be made to say
anything else on any such input would not be a check. The findings labelled
by construction are the exception they say they are: on data of their world
all their cases are certain; the inputs here contradict that world (a cell
the world fixes at 100 % below it), and the finding then counts those cases
as evidence and says so.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sbc_cli.check import FINDINGS, evaluate_findings
from sbc_cli.check.construction import world_for
from sbc_cli.config import Config
from sbc_cli.sim.illustration import Illustration, run_illustration
from sbc_cli.stats.compare import compare

CFG = Config()
Table = pd.DataFrame


@pytest.fixture(scope="module")
def real(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    from sbc_cli.pipelines.reproduce import sweep_metrics
    from sbc_cli.sim.sweep import simulate

    out = tmp_path_factory.mktemp("real") / "run"
    sweep = simulate(out, CFG, sets=2, seed=0, jobs=1, metrics=True, keep_steps="none")
    table = sweep_metrics(sweep, CFG)
    manifest = json.loads(sweep.manifest.read_text())
    return {"table": table, "world": world_for(CFG, manifest, table),
            "illus": run_illustration(CFG)}


def _verdict(real: dict[str, object], fid: str, table: Table | None = None,
             illus: Illustration | None = None) -> tuple[str, str]:
    t = table if table is not None else real["table"]
    assert isinstance(t, pd.DataFrame)
    finding = [f for f in FINDINGS if f.id == fid]
    r = evaluate_findings(t, compare(t, thresholds=CFG.stats.sim_thresholds),
                          illus if illus is not None else real["illus"], finding, CFG,
                          real["world"])[0]
    return r.verdict, r.evidence


# ---- the operations ------------------------------------------------------------------------

def swap(a: str, b: str) -> Callable[[Table], Table]:
    """Two policies' labels exchanged."""
    def f(t: Table) -> Table:
        t = t.copy()
        t["policy"] = t["policy"].map(lambda p: {a: b, b: a}.get(p, p))
        return t
    return f


def shift(policy: str, measure: str, by: float, where: Callable[[Table], pd.Series] | None = None
          ) -> Callable[[Table], Table]:
    """A policy's measure shifted (where `where` selects, default everywhere)."""
    def f(t: Table) -> Table:
        t = t.copy()
        rows = t["policy"] == policy
        if where is not None:
            rows &= where(t)
        t.loc[rows, measure] = t.loc[rows, measure] + by
        return t
    return f


def reverse(column: str) -> Callable[[Table], Table]:
    """A level's order reversed (L0 <-> L5, ...)."""
    def f(t: Table) -> Table:
        t = t.copy()
        t[column] = t[column].max() - t[column]
        return t
    return f


def fail(policy: str, i: int, a: int, share: float = 0.5) -> Callable[[Table], Table]:
    """The first `share` of a cell's approaches time out."""
    def f(t: Table) -> Table:
        t = t.copy()
        rows = np.flatnonzero(((t["policy"] == policy) & (t["intent_level"] == i)
                               & (t["autonomy_level"] == a)).to_numpy())
        hit = t.index[rows[: max(1, int(share * len(rows)))]]
        t.loc[hit, "success"] = False
        t.loc[hit, "completion_time"] = np.nan
        t.loc[hit, "sim_outcome"] = "timeout"
        return t
    return f


def succeed(policy: str, i: int, a: int) -> Callable[[Table], Table]:
    """Every approach of a cell succeeds (its rate shifted to 100 %)."""
    def f(t: Table) -> Table:
        t = t.copy()
        rows = (t["policy"] == policy) & (t["intent_level"] == i) & (t["autonomy_level"] == a)
        t.loc[rows, "success"] = True
        t.loc[rows, "sim_outcome"] = "success"
        t.loc[rows & t["completion_time"].isna(), "completion_time"] = 12.0
        return t
    return f


def copy_measure(measure: str, into: str, source: str) -> Callable[[Table], Table]:
    """One policy's measure replaced by another's, approach by approach (same sets)."""
    def f(t: Table) -> Table:
        t = t.copy()
        keys = ["intent_level", "autonomy_level", "set", "bolt"]
        src = t[t["policy"] == source].set_index(keys)[measure]
        rows = t["policy"] == into
        t.loc[rows, measure] = src.reindex(pd.MultiIndex.from_frame(t.loc[rows, keys])) \
            .to_numpy()
        return t
    return f


def _low(t: Table) -> pd.Series:
    return t["autonomy_level"] >= 1


SWEEP: dict[str, Callable[[Table], Table]] = {
    "success-100-no-autonomy": fail("negative", 2, 0),
    "success-100-negative-bell-with-autonomy": fail("bell", 1, 2),
    "success-positive-under-20": swap("positive", "bell"),
    "success-intent-l5-lowers": reverse("intent_level"),
    "success-bell-best": swap("bell", "negative"),
    # an observed tie at 100 % that the world does not fix is evidence, not a waiver
    "success-l5-bell-more-successful": succeed("positive", 5, 1),
    "success-l5-rises-with-autonomy": reverse("autonomy_level"),
    "time-rises-with-uncertainty": lambda t: reverse("autonomy_level")(
        reverse("intent_level")(t)),
    "time-negative-faster-when-low": shift("negative", "completion_time", 2.0),
    "time-bell-faster-22-of-36": swap("bell", "negative"),
    "time-bell-efficient-overall": swap("bell", "negative"),
    "time-negative-advantage-shrinks": shift("negative", "completion_time", 5.0),
    "time-larger-steps-at-high-intent": reverse("intent_level"),
    "help-negative-highest": swap("negative", "bell"),
    "help-bell-lowest-in-most": shift("bell", "helpfulness", 1.0),
    "help-positive-equals-bell-no-autonomy": swap("negative", "bell"),
    "help-autonomy-lowers": reverse("autonomy_level"),
    "help-negative-bell-gap-shrinks": reverse("autonomy_level"),
    "help-positive-bell-same-when-low": swap("positive", "negative"),
    "help-bell-below-positive-at-higher": shift("bell", "helpfulness", 1.0),
    "help-autonomy-widens-spread": reverse("autonomy_level"),
    "friend-bell-highest-significant": swap("bell", "negative"),
    "friend-positive-equals-bell-no-autonomy": swap("bell", "negative"),
    "friend-autonomy-drops-positive": reverse("autonomy_level"),
    "friend-negative-bell-flat-with-autonomy": shift("negative", "friendliness", -0.2, _low),
    "friend-positive-least-friendly": swap("positive", "bell"),
    "friend-larger-declines-at-high-intent": reverse("intent_level"),
    "friend-bell-advantage-grows-with-intent": reverse("intent_level"),
    "help-bell-different-from-others": copy_measure("helpfulness", "bell", "negative"),
}
"""Per sweep finding the operation on the real run that it must not answer "yes" to."""


def swap_runs(a: str, b: str) -> Callable[[Illustration], Illustration]:
    """Two policies' illustration runs exchanged."""
    def f(illus: Illustration) -> Illustration:
        runs = dict(illus.runs)
        runs[a], runs[b] = illus.runs[b], illus.runs[a]
        return dataclasses.replace(illus, runs=runs)
    return f


ILLUSTRATION: dict[str, Callable[[Illustration], Illustration]] = {
    "illus-positive-stuck": swap_runs("positive", "negative"),
    "illus-negative-faster-than-bell": swap_runs("negative", "positive"),
    "illus-start-step": swap_runs("positive", "negative"),
    "illus-110mm-trends": swap_runs("positive", "negative"),
    "illus-50mm-returned": swap_runs("positive", "negative"),
    "illus-friendliness-gap-small": swap_runs("bell", "negative"),
    "illus-stuck-trail-minus-one": swap_runs("positive", "negative"),
}


def test_every_finding_has_an_input_that_can_fail():
    assert set(SWEEP) | set(ILLUSTRATION) == {f.id for f in FINDINGS}


@pytest.mark.parametrize("fid", sorted(SWEEP))
def test_a_sweep_finding_says_no_to_a_changed_run(real, fid: str):
    table = real["table"]
    assert isinstance(table, pd.DataFrame)
    verdict, evidence = _verdict(real, fid, SWEEP[fid](table))
    assert verdict not in ("yes", "n/a"), (fid, verdict, evidence)


@pytest.mark.parametrize("fid", sorted(ILLUSTRATION))
def test_an_illustration_finding_says_no_to_swapped_runs(real, fid: str):
    illus = real["illus"]
    assert isinstance(illus, Illustration)
    verdict, evidence = _verdict(real, fid, illus=ILLUSTRATION[fid](illus))
    assert verdict not in ("yes", "n/a"), (fid, verdict, evidence)


def test_the_by_construction_findings_say_so_on_their_own_world(real):
    # on the run itself every case of these two is certain: yes, by construction, no
    # evidence; the inputs above contradict the world and make them evidence
    table = real["table"]
    assert isinstance(table, pd.DataFrame)
    got = {r.id: r for r in evaluate_findings(
        table, compare(table, thresholds=CFG.stats.sim_thresholds), real["illus"],
        config=CFG, world=real["world"])}
    for fid in ("success-100-no-autonomy", "success-100-negative-bell-with-autonomy"):
        assert got[fid].by_construction and got[fid].cases.evidence == 0
    _, evidence = _verdict(real, "success-100-no-autonomy",
                           SWEEP["success-100-no-autonomy"](table))
    assert "the data contradict" in evidence


def test_the_operations_keep_the_real_run_otherwise(real, tmp_path: Path):
    table = real["table"]
    assert isinstance(table, pd.DataFrame)
    swapped = swap("bell", "negative")(swap("bell", "negative")(table))
    pd.testing.assert_frame_equal(swapped, table, check_dtype=False)
    assert len(fail("negative", 2, 0)(table)) == len(table)
