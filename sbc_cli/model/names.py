"""The names of the model's choices: the paper's policies, the reference, the intent models.

Plain strings with no numpy behind them, so the command line can offer them
in `--help` without loading the model; `policies` and the sweep import them
from here.
"""

from __future__ import annotations

__all__ = ["INTENT_MODELS", "PAPER_POLICIES", "REFERENCE_POLICY"]

PAPER_POLICIES: tuple[str, ...] = ("positive", "negative", "bell")
"""The paper's three policies, in the paper's order."""

REFERENCE_POLICY = "bell"
"""The policy every other one is compared against."""

INTENT_MODELS: tuple[str, ...] = ("injected", "inferred")
"""How the sweep forms the intent estimate: the paper's injected wrong-target period, or
eye-hand inference (`sbc_cli.sim.inferred`)."""
