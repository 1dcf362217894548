"""Does the sweep reproduce the paper? The findings as data and `check`.

One rule engine: `rules` holds the verdicts, outcomes, cases and the
`Finding` record every finding shares, `predicates` the generic predicates
(a policy's measure against others' per condition) the findings that compare
policies are written in, `tolerances` the stated thresholds. `simulation` lists the
paper's simulation findings and `experiment` its experiment findings, each
evaluated on a view of the data (`sim_view`, `exp_view`); the findings whose
logic is their own are hand-written in `sim_checks`, `illus_checks` and
`exp_checks`. `construction` derives from the run's config, calibration and
draws what the world fixes (a measure's exact value or bounds, policies that
are one function), which the engine turns into certain cases (shown, never
counted) and impossible ones (untestable); `levels` is the small simulation
at the experiment's own levels the experiment comparison needs; `resample`
evaluates the simulation findings again on resamples of the run's sets
(each verdict's stability); `run` gathers a run and evaluates them all
(`check`). The pipelines that end with
a check (`reproduce`, `sensitivity`) are `sbc_cli.pipelines`. Nothing here
changes the simulator or the model, and every statistical test is
`sbc_cli.stats`'.
"""

from __future__ import annotations

from sbc_cli.check.rules import NOT_REPRODUCED, VERDICTS, Finding, FindingResult
from sbc_cli.check.run import CheckError, CheckResult, check
from sbc_cli.check.simulation import FINDINGS, evaluate_findings, finding_ids

__all__ = [
    "FINDINGS",
    "NOT_REPRODUCED",
    "VERDICTS",
    "CheckError",
    "CheckResult",
    "Finding",
    "FindingResult",
    "check",
    "evaluate_findings",
    "finding_ids",
]
