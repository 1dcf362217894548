"""Does the sweep reproduce the paper? The findings as data and `check`.

`findings` holds the paper's qualitative simulation findings and their
verdict rules, `experiment` its experiment findings; `construction` derives
from the run's config and calibration what the model makes certain (the
"by construction" label) or impossible (the untestable cases); `levels` is
the small simulation at the experiment's own levels the experiment
comparison needs; `evaluate` gathers a run and evaluates them all
(`check`). The pipelines that end with a check (`reproduce`,
`sensitivity`) are `sbc_cli.pipelines`. Nothing here changes the simulator
or the model.
"""

from __future__ import annotations

from sbc_cli.check.evaluate import CheckError, CheckResult, check
from sbc_cli.check.findings import FINDINGS, evaluate_findings, finding_ids
from sbc_cli.check.rules import NOT_REPRODUCED, VERDICTS, Finding, FindingResult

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
