"""Whole runs of several stages, each stage one library call of its command.

`reproduce` runs simulate -> metrics -> compare -> check -> report into one
run folder; `sensitivity` reruns a reduced sweep with each key parameter
moved and tabulates which findings survive. A pipeline orders stages and
computes nothing itself; it sits above every package whose calls it orders.
"""

from __future__ import annotations

__all__ = ["reproduce", "sensitivity"]
