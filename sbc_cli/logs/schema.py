"""Names and JSON schemas of sbc's MCAP log format (docs/log-format.md).

This module is the single source of the format's constants; the writer, the
reader and the docs test all read them from here. The optional Foxglove 3D
channels use foxglove-sdk's own schemas (`sbc_cli.logs.foxglove`). It does
no I/O.
"""

from __future__ import annotations

import json
from typing import Any

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "STEP_TOPIC",
    "APPROACH_TOPIC",
    "SESSION_METADATA",
    "STEP_SCHEMA",
    "APPROACH_SCHEMA",
    "SESSION_KEYS",
    "schema_bytes",
]

FORMAT_NAME = "sbc-log"
FORMAT_VERSION = "1"

STEP_TOPIC = "/sbc/step"
APPROACH_TOPIC = "/sbc/approach"
SESSION_METADATA = "sbc.session"

_VEC3: dict[str, Any] = {
    "type": "object",
    "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}},
    "required": ["x", "y", "z"],
}


def _vec(description: str) -> dict[str, Any]:
    return {**_VEC3, "description": description}


STEP_SCHEMA: dict[str, Any] = {
    "title": "sbc.ControlStep",
    "description": "One 20 Hz control step of shared control (base frame, metres, m/s).",
    "type": "object",
    "properties": {
        "approach": {"type": "integer", "description": "approach index within the file"},
        "t": {"type": "number", "description": "seconds since the approach started"},
        "tip": _vec("tool-tip (end-effector) position at the start of the step, m"),
        "x": _vec("human input x_t, m/s"),
        "y": _vec("robot input y_t, m/s"),
        "m": _vec("final command m_t = (1 - alpha) x_t + alpha y_t, m/s"),
        "alpha": {"type": "number", "description": "arbitration weight of the robot"},
        "conf_in": {"type": "number", "description": "intent confidence (CIIU6)"},
        "conf_au": {"type": "number", "description": "autonomy confidence (CAU11)"},
        "nominal_id": {"type": "integer", "description": "bolt the robot believes in"},
        "nominal": _vec("position the robot approaches (perceived, with autonomy offset), m"),
        "true_id": {"type": "integer", "description": "bolt the human approaches"},
        "true": _vec("true bolt-head position, m"),
    },
    "required": [
        "approach", "t", "tip", "x", "y", "m", "alpha", "conf_in", "conf_au",
        "nominal_id", "nominal", "true_id", "true",
    ],
}

APPROACH_SCHEMA: dict[str, Any] = {
    "title": "sbc.ApproachEvent",
    "description": "Start or end of one approach to one bolt.",
    "type": "object",
    "properties": {
        "approach": {"type": "integer"},
        "event": {"type": "string", "enum": ["start", "end"]},
        "bolt": {"type": "integer", "description": "true target bolt id"},
        "t": {"type": "number", "description": "seconds since the approach started"},
        "true": _vec("true bolt-head position, m"),
        "outcome": {
            "type": ["string", "null"],
            "enum": ["success", "stuck", "timeout", None],
            "description": "simulator outcome (end events only)",
        },
        "duration": {"type": ["number", "null"], "description": "seconds (end events only)"},
        "summary": {
            "type": ["object", "null"],
            "description": "end events of approaches logged without their steps only: "
                           "n_steps, success, completion_time, helpfulness, friendliness, "
                           "outcome_agrees as the simulating process measured them",
        },
        "nominal_id": {"type": "integer",
                       "description": "end only: the bolt the robot believed in at the last step"},
        "to_nominal": {"type": "number", "description": "end only: distance (m) from the tip "
                       "to the robot's target (perceived position of nominal_id) at the last "
                       "step: where the tip stalled"},
        "to_true": {"type": "number",
                    "description": "end only: distance (m) from the tip to the true bolt"},
        "last_progress_t": {"type": "number", "description": "end only: t (s) of the last "
                            "step that made progress toward the true bolt"},
    },
    "required": ["approach", "event", "bolt", "t", "true"],
}

SESSION_KEYS: dict[str, str] = {
    "format": "always 'sbc-log'",
    "format_version": "format version, currently '1'",
    "source": "what wrote the file ('sbc simulate' or 'sbc teleop')",
    "tool_version": "sbc version that wrote it",
    "policy": "policy name (positive, negative, bell, or a plug-in's name)",
    "intent_level": "intent-uncertainty level index, 0..5",
    "autonomy_level": "autonomy-uncertainty level index, 0..5",
    "intent_tau_s": "wrong-target period, seconds",
    "autonomy_offset_m": "magnitude of the perceived-bolt offset, metres",
    "set": "set index within the condition",
    "seed": "sweep seed",
    "theta_deg": "the set's initial human offset angle Theta, degrees",
    "sigma_n": "the robot's intent-uncertainty estimate, metres",
    "sigma_a": "the robot's autonomy-uncertainty estimate, metres",
    "intent_model": "'injected' (the paper's wrong-target period) or 'inferred'",
    "mode": "'kinematic' or 'dynamic' stepping",
    "rate_hz": "control rate",
    "success_radius": "success radius used by the simulator, metres",
    "bolts": "JSON list of the six bolt-head positions (base frame, m)",
    "config": "the full config as canonical JSON",
    "config_digest": "short SHA-256 of the config JSON",
    "session_kind": "live logs only: 'experiment' (sbc experiment) or 'teleop' (sbc teleop)",
    "participant": "live logs only: the lab's participant id",
    "condition": "live logs only: the experiment condition label (e.g. LL, LH, HL, HH)",
    "trial": "experiment logs only: the design cell's index (conditions x policies, 0-based)",
    "trial_order": "experiment logs only: the position it ran at in the participant's order",
    "device": "live logs only: the input device (keyboard, sdl:<name>, spacemouse:<name>, "
              "scripted)",
    "bolts_in_trial": "live logs only: JSON list of the bolts approached, in order",
    "depth": "live logs only: the depth handling of the human input (follow or none)",
}
"""Keys of the `sbc.session` metadata record (all values are strings)."""


def schema_bytes(schema: dict[str, Any]) -> bytes:
    """Canonical encoding of a JSON schema for an MCAP schema record."""
    return json.dumps(schema, sort_keys=True, separators=(",", ":")).encode()
