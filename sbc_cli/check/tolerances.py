"""The stated tolerances of the findings' rules, and the paper's numbers they compare with.

Every threshold a verdict rule uses that is not a config value: how small
"slightly" is, how large "undermined", the paper's 22 of 36 and its 8.1 s,
the experiment's "by 6 %" and "as low as 37 %". When each was set, and what
results were known then, is dated in docs/findings.md ("When each reading
was set"); the rule texts are
generated from these values, so changing one changes what `sbc check`
prints. This module holds numbers only.
"""

from __future__ import annotations

__all__ = [
    "AROUND", "CLOSE", "COUNT_TOLERANCE", "EPS", "GAP_TOLERANCE", "GREAT", "GREATLY",
    "HALF_CONTROL", "HARDLY", "ILLUS_MID", "ILLUS_NEAR", "LOW_MARGIN", "MAJORITY_FAILURES",
    "NEAR_ONE", "PAPER_BELL_FASTER", "PAPER_BELL_OVER_NEGATIVE", "PAPER_F_GAP",
    "PAPER_MIN_SUCCESS", "PAPER_NEGATIVE_HIGHEST", "PAPER_POLICIES", "PAPER_POSITIVE_LOW",
    "PAPER_START_F", "PAPER_TIMES", "SLIGHT", "SMALL", "SPREAD_FACTOR", "TIME_TOLERANCE",
    "UNDERMINED",
]

PAPER_POLICIES = ("positive", "negative", "bell")
"""The paper's three policies, in its order."""

# --------------------------------------------------------------------------- simulations

PAPER_MIN_SUCCESS = 0.20
"""The paper discards completion times of a policy with a success rate below 20 %."""
SLIGHT = 0.10
"""A median difference in friendliness below 0.1 is "slight"/"small": the paper's own
example of a numerically small friendliness difference (Discussion) is 0.1."""
HARDLY = 0.05
"""A friendliness decline below 0.05 (half of `SLIGHT`) is "hardly observable"."""
GREAT = 0.10
"""A friendliness drop of at least 0.1 (no longer `SLIGHT`) is "great"."""
SPREAD_FACTOR = 2.0
""""Greatly increased the distribution variance": the IQR at least doubles."""
PAPER_BELL_FASTER = (22, 36)
"""The paper: bell faster than negative "in 22 out of 36 uncertainty conditions"."""
COUNT_TOLERANCE = 3
"""The bell-faster count reproduces when within 3 of the paper's 22 (of 36 conditions)."""
PAPER_TIMES = {"negative": 8.1, "bell": 8.8}
"""The illustration's completion times in the paper (s)."""
TIME_TOLERANCE = 0.10
"""Illustration times reproduce within 10 % of the paper's 8.1 s and 8.8 s."""
PAPER_START_F = 0.5
"""The paper: the negative policy's friendliness at the illustration's start "around 0.5"."""
PAPER_F_GAP = 0.1
GAP_TOLERANCE = 0.05
"""The illustration's friendliness gap bell - negative: the paper's 0.1, within 0.05."""
NEAR_ONE = 0.9
"""Helpfulness "near 1": at least 0.9."""
AROUND = 0.15
"""A measure "around" a stated value: within 0.15 of it."""
UNDERMINED = 0.10
""""Undermined" a success rate: at least 10 percentage points lost (one approach in ten, a
difference a reader of the paper's Fig. 8 percentages sees; docs/world.md)."""
MAJORITY_FAILURES = 0.5
"""Most failures: more than this share of a cell's failures."""
HALF_CONTROL = 0.5
"""alpha below this returns "a majority of the control power" to the human (1 - alpha > alpha)."""
ILLUS_MID = 0.110
ILLUS_NEAR = 0.050
"""The illustration's marked points (m from the target): "110 mm away" and "50 mm away"."""
EPS = 1e-9
"""Rates are ratios of counts: a 10-point drop of 60 in 600 must not fail on rounding."""

# --------------------------------------------------------------------------- experiments

PAPER_BELL_OVER_NEGATIVE = 0.06
"""The paper: bell's success rate "was higher by 6% than the negative policy on average"."""
CLOSE = 2.0
"""A margin "by 6 %" reproduces up to CLOSE times the paper's 6 points (negative stays close)."""
GREATLY = 0.20
""""Greatly higher": at least 20 points (the gap the paper hides boxes at in simulations)."""
PAPER_POSITIVE_LOW = 0.37
"""The paper: the positive policy's success rate was "as low as 37%" in two settings."""
LOW_MARGIN = 0.10
"""A rate counts as "as low as 37 %" up to 10 points above it."""
SMALL = SLIGHT
"""A "small" friendliness change: below the simulation findings' `SLIGHT` (0.1)."""
PAPER_NEGATIVE_HIGHEST = (3, 4)
"""The paper: the negative policy had the highest helpfulness "in three uncertainty
conditions" of four."""
