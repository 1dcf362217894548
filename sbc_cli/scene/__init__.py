"""The headless PyBullet scene of the simulations (docs/model.md §4, §9).

`urdf` describes the Kinova MICO arm with a screwdriver as URDF text of
primitive shapes and gives its independent DH kinematics; `mico` holds the
bolt layout and `MicoScene`, one DIRECT PyBullet world that moves the tool
tip one 20 Hz step at a time within the arm's joint and speed limits and
renders Fig. 7a. The package knows nothing of policies, trials or logs.
Names from `mico` load on first use, so importing the package (or `urdf`)
does not load pybullet.
"""

from __future__ import annotations

import importlib
from typing import Any

from sbc_cli.scene.urdf import (
    EE_LINK,
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_SPEED,
    JOINT_UPPER,
    LINK_NAMES,
    TIP_LINK,
    TOOL_LINK,
    dh_forward,
    mico_urdf,
)

_LAZY = ("MAX_TIP_STEP", "MAX_TURN_RATE", "MODES", "TOOL_DOWN", "MicoScene", "bolt_layout")

__all__ = [
    "EE_LINK",
    "JOINT_LOWER",
    "JOINT_NAMES",
    "JOINT_SPEED",
    "JOINT_UPPER",
    "LINK_NAMES",
    "TIP_LINK",
    "TOOL_LINK",
    "dh_forward",
    "mico_urdf",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module("sbc_cli.scene.mico"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
