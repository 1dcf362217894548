"""Does the sweep reproduce the paper? Findings as data, `check`, `reproduce`, `sensitivity`.

`findings` holds the paper's qualitative simulation findings and their
verdict rules, `experiment` its experiment findings; `construction` derives
from the run's config and calibration what the model makes certain (the
"by construction" label) or impossible (the untestable cases); `levels` is
the small simulation at the experiment's own levels the experiment
comparison needs; `evaluate` gathers a run and evaluates them all
(`check`); `reproduce` runs simulate -> metrics -> compare -> check ->
report into one run folder; `sensitivity` reruns a reduced sweep with each
key parameter moved and tabulates which findings survive. Nothing here
changes the simulator or the model.
"""

from __future__ import annotations

from sbc_cli.check.evaluate import CheckError, CheckResult, check
from sbc_cli.check.findings import (
    FINDINGS,
    NOT_REPRODUCED,
    VERDICTS,
    Finding,
    FindingResult,
    evaluate_findings,
    finding_ids,
)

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
