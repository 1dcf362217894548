"""How closely the tip followed its commands: per-step tracking errors, summarised.

The tracking error of a step is |tip_{i+1} - (tip_i + m_i dt)|: how far the arm
missed the motion command m_t (docs/world.md asks for at most 0.1 mm at p99 and
0.5 mm at max in kinematic mode). `TrackingStats` summarises any number of
steps as a count, an exact maximum and a logarithmic histogram (20 bins per
decade), so summaries of work units merge exactly in any order and percentiles
are read off the histogram as the upper edge of their bin (at most 12 % above
the true value, never below it). This module owns that summary; it must not
run the simulator or touch files.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["TrackingStats", "TRACKING_BOUND_P99", "TRACKING_BOUND_MAX", "BINS_PER_DECADE"]

TRACKING_BOUND_P99 = 1e-4
"""Kinematic mode: the tip misses its command by at most 0.1 mm at p99 (docs/world.md)."""
TRACKING_BOUND_MAX = 5e-4
"""Kinematic mode: and by at most 0.5 mm at any step."""
BINS_PER_DECADE = 20
_FLOOR = 1e-12  # errors below a picometre share bin 0 with exact zeros


def _bin(errors: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        idx = np.floor(np.log10(np.maximum(errors, _FLOOR) / _FLOOR) * BINS_PER_DECADE) + 1
    return np.where(errors < _FLOOR, 0, idx).astype(np.int64)


def _upper_edge(index: int) -> float:
    return 0.0 if index == 0 else _FLOOR * 10.0 ** (index / BINS_PER_DECADE)


@dataclass
class TrackingStats:
    """Count, maximum and log histogram of tracking errors (m)."""

    steps: int = 0
    max_m: float = 0.0
    histogram: dict[int, int] = field(default_factory=dict)

    def add(self, errors: ArrayLike) -> None:
        """Add the errors of some steps."""
        e = np.asarray(errors, dtype=float).ravel()
        if e.size == 0:
            return
        self.steps += int(e.size)
        self.max_m = max(self.max_m, float(e.max()))
        idx = _bin(e)
        if idx.min() >= 0:  # the bins are small non-negative integers (NaN errors are not)
            counts = np.bincount(idx)
            bins = np.flatnonzero(counts)
            counts = counts[bins]
        else:
            bins, counts = np.unique(idx, return_counts=True)
        for b, c in zip(bins.tolist(), counts.tolist(), strict=True):
            self.histogram[b] = self.histogram.get(b, 0) + c

    def merge(self, other: TrackingStats) -> None:
        """Add another summary's steps to this one."""
        self.steps += other.steps
        self.max_m = max(self.max_m, other.max_m)
        for b, c in other.histogram.items():
            self.histogram[b] = self.histogram.get(b, 0) + c

    @classmethod
    def combine(cls, parts: Iterable[TrackingStats]) -> TrackingStats:
        """One summary of many."""
        out = cls()
        for p in parts:
            out.merge(p)
        return out

    def percentile(self, q: float) -> float:
        """Upper bound (m) of the q-th percentile (0-100); NaN with no steps."""
        if self.steps == 0:
            return math.nan
        rank = math.ceil(q / 100.0 * self.steps)
        seen = 0
        for b in sorted(self.histogram):
            seen += self.histogram[b]
            if seen >= max(rank, 1):
                return min(_upper_edge(b), self.max_m)
        return self.max_m

    def within(self, p99: float = TRACKING_BOUND_P99, worst: float = TRACKING_BOUND_MAX) -> bool:
        """True when p99 and max are within the given bounds (m)."""
        return self.steps > 0 and self.percentile(99) <= p99 and self.max_m <= worst

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: steps, p50/p99/max in metres and the sparse histogram."""
        return {"steps": self.steps, "p50_m": _num(self.percentile(50)),
                "p99_m": _num(self.percentile(99)), "max_m": self.max_m,
                "bins_per_decade": BINS_PER_DECADE,
                "histogram": {str(b): c for b, c in sorted(self.histogram.items())}}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrackingStats:
        """Inverse of `to_dict` (the percentiles are recomputed)."""
        if data.get("bins_per_decade", BINS_PER_DECADE) != BINS_PER_DECADE:
            raise ValueError("tracking histogram has a different bin width")
        hist = {int(b): int(c) for b, c in data.get("histogram", {}).items()}
        return cls(steps=int(data.get("steps", 0)), max_m=float(data.get("max_m", 0.0)),
                   histogram=hist)

    def summary(self) -> dict[str, Any]:
        """p50, p99 and max without the histogram (for printed summaries)."""
        return {"steps": self.steps, "p50_m": _num(self.percentile(50)),
                "p99_m": _num(self.percentile(99)), "max_m": self.max_m}


def _num(v: float) -> float | None:
    return None if math.isnan(v) else v
