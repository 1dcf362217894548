"""`sbc evaluate`: a researcher's own policies against the paper's three (docs/evaluate.md).

`evaluate()` runs the protocol and writes the scorecard; `score()` computes
a scorecard from any per-approach table of one sweep; `ask_claims()` re-asks
the paper's claims about the bell-shaped policy of every policy.
"""

from sbc_cli.evaluate.claims import CLAIMS, ClaimResult, ask_claims
from sbc_cli.evaluate.run import QUICK_SETS, EvaluateResult, evaluate
from sbc_cli.evaluate.scorecard import Scorecard, parse_gate, parse_margins, score

__all__ = ["CLAIMS", "ClaimResult", "ask_claims", "QUICK_SETS", "EvaluateResult", "evaluate",
           "Scorecard", "parse_gate", "parse_margins", "score"]
