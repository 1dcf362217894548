"""The value checks a log must pass before any measure is computed from it.

A file that fails one is skipped with the reason, never averaged
(docs/robustness.md). Steps: every value is a finite JSON number (no
booleans, no numeric strings, no null, no NaN/Infinity literals), ids are
integers, alpha lies in [0, 1] within `inputs.alpha_tol`, and `t` strictly
increases within an approach. Approach events: integer indices, a start
only after the previous approach ended and never twice for one index, an
end only for the approach that started, numbers where numbers belong.
Metadata: integers are written as integers ("2.7" is not a level) within
their range, numbers are finite. This module owns these rules; it reads no
file and computes no measure.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "OUTCOMES",
    "bad_step_bytes",
    "event_problem",
    "meta_float",
    "meta_int",
    "step_array_problem",
    "summary_problem",
]

OUTCOMES = ("success", "stuck", "timeout")

# A value that is not a number or an object: a string, true/false/null, an array, or a
# NaN/Infinity literal. Only keys are strings in a step record, and a key is never preceded
# by ':', so a match is a value of the wrong JSON type (a key holding ':' can only give a
# false alarm, never let a wrong value through).
_NOT_NUMBER = re.compile(rb':\s*(?:[^\s\-0-9{]|-\s*[^\s0-9])')
_INT = re.compile(r"^[+-]?[0-9]{1,18}$")


def bad_step_bytes(data: bytes) -> str | None:
    """Why a raw step record holds a value of the wrong JSON type, or None."""
    m = _NOT_NUMBER.search(data)
    if m is None:
        return None
    start = max(0, m.start() - 24)
    near = data[start:m.end() + 12].decode("utf-8", "replace")
    return f"a value that is not a finite number (near {near!r})"


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool)
            and math.isfinite(float(v)))


def event_problem(d: Any) -> str | None:
    """What is wrong with one `/sbc/approach` record's fields, or None."""
    if not isinstance(d, dict):
        return "is not a JSON object"
    if not _is_int(d.get("approach")) or d["approach"] < 0:
        return f"approach {str(d.get('approach'))[:40]!r} is not a non-negative integer"
    if d.get("event") not in ("start", "end"):
        return f"unknown event {str(d.get('event'))[:40]!r}"
    bolt = d.get("bolt")
    if bolt is not None and (not _is_int(bolt) or bolt < 0):
        return f"bolt {str(bolt)[:40]!r} is not a non-negative integer"
    for key in ("t", "duration"):
        v = d.get(key)
        if v is not None and (not _is_number(v) or v < 0):
            return f"{key} {str(v)[:40]!r} is not a finite number >= 0"
    outcome = d.get("outcome")
    if outcome is not None and outcome not in OUTCOMES:
        return f"outcome {str(outcome)[:40]!r} is not one of {', '.join(OUTCOMES)}"
    summary = d.get("summary")
    if summary is not None:
        why = summary_problem(summary)
        if why:
            return f"summary: {why}"
    return None


_SUMMARY_RANGES = {"helpfulness": (-1.0, 1.0), "friendliness": (-1.0, 1.0),
                   "completion_time": (0.0, math.inf), "wrong_target_s": (0.0, math.inf),
                   "wrong_closest_m": (0.0, math.inf), "wrong_reached_s": (0.0, math.inf)}


def summary_problem(s: Any) -> str | None:
    """What is wrong with an end event's `summary` (an approach logged without steps)."""
    if not isinstance(s, dict):
        return "is not a JSON object"
    n: Any = s.get("n_steps")
    if not _is_int(n) or n < 0:
        return f"n_steps {str(n)[:40]!r} is not a non-negative integer"
    if not isinstance(s.get("success"), bool):
        return "success is not true or false"
    agrees = s.get("outcome_agrees")
    if agrees is not None and not isinstance(agrees, bool):
        return "outcome_agrees is not true, false or null"
    for key, (lo, hi) in _SUMMARY_RANGES.items():
        v = s.get(key)
        if v is not None and not (_is_number(v) and lo <= v <= hi):
            return f"{key} {str(v)[:40]!r} is not a finite number in [{lo:g}, {hi:g}]"
    return None


def step_array_problem(t: NDArray[np.float64], alpha: NDArray[np.float64],
                       segment: NDArray[np.int64], alpha_tol: float,
                       ids: dict[str, NDArray[np.float64]] | None = None) -> str | None:
    """Alpha out of range, t not increasing within an approach, or a non-integer id."""
    for name, v in (ids or {}).items():
        bad = np.flatnonzero(v != np.floor(v))
        if bad.size:
            return f"step {int(bad[0])}: {name} {v[bad[0]]!r} is not an integer"
    a = np.where(np.isnan(alpha), 0.5, alpha)
    bad = np.flatnonzero((a < -alpha_tol) | (a > 1 + alpha_tol))
    if bad.size:
        return (f"step {int(bad[0])}: alpha = {alpha[bad[0]]!r} is outside [0, 1] (tolerance "
                f"inputs.alpha_tol = {alpha_tol:g}); {bad.size} such step(s)")
    if t.size > 1:
        same = (segment[1:] == segment[:-1]) & (segment[1:] >= 0)
        back = np.flatnonzero(same & ~(np.diff(t) > 0))
        if back.size:
            i = int(back[0]) + 1
            return (f"step {i}: t = {t[i]!r} does not increase within its approach (the step "
                    f"before has t = {t[i - 1]!r})")
    return None


def meta_int(meta: dict[str, str], key: str, lo: int = 0, hi: int | None = None
             ) -> int | None:
    """An integer metadata value (written as an integer), in [lo, hi]; None when absent.

    Raises:
        ValueError: the problem, naming the key.
    """
    raw = meta.get(key)
    if raw is None or raw in ("", "None"):
        return None
    text = str(raw).strip()
    if not _INT.match(text):
        raise ValueError(f"metadata {key}={str(raw)[:40]!r} is not an integer")
    value = int(text)
    if value < lo or (hi is not None and value > hi):
        where = f"{lo}..{hi}" if hi is not None else f">= {lo}"
        raise ValueError(f"metadata {key}={value} is outside {where}")
    return value


def meta_float(meta: dict[str, str], key: str, lo: float = -math.inf) -> float | None:
    """A finite number from metadata, >= lo; None when absent.

    Raises:
        ValueError: the problem, naming the key.
    """
    raw = meta.get(key)
    if raw is None or raw in ("", "None"):
        return None
    try:
        value = float(str(raw)[:64])
    except ValueError:
        raise ValueError(f"metadata {key}={str(raw)[:40]!r} is not a number") from None
    if not math.isfinite(value) or len(str(raw)) > 64:
        raise ValueError(f"metadata {key}={str(raw)[:40]!r} is not a finite number")
    if value < lo:
        raise ValueError(f"metadata {key}={value!r} is below {lo:g}")
    return value
