"""What the comparisons compare by default: the measures and the grouping.

Tuples of column names with no pandas or scipy behind them, so `sbc compare
--help` can show them without loading the statistics; `compare` imports them
from here.
"""

from __future__ import annotations

__all__ = ["DEFAULT_GROUP_BY", "DEFAULT_MEASURES"]

DEFAULT_MEASURES: tuple[str, ...] = ("completion_time", "helpfulness", "friendliness")
DEFAULT_GROUP_BY: tuple[str, ...] = ("intent_level", "autonomy_level")
"""The simulation's condition: the intent and the autonomy uncertainty level."""
