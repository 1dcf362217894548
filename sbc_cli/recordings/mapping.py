"""The mapping format: a TOML file that says where a foreign recording keeps each quantity.

A mapping (docs/mapping.md) names, for each quantity the metrics need, the
topic, the field path, the units and the frame, plus the control clock on
which all quantities are resampled, the approach boundaries and the session
metadata. This module parses and validates it into a `Mapping` (every error
names the file, the table and the key); reading a recording through one is
`sbc_cli.recordings.resample`. It opens no recording and computes nothing.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from sbc_cli.errors import ConfigError

__all__ = [
    "Mapping",
    "Frame",
    "QuantitySpec",
    "ClockSpec",
    "ApproachSpec",
    "MetaSource",
    "QUANTITIES",
    "METADATA_KEYS",
    "load_mapping",
    "mapping_from_dict",
    "parse_chain",
    "parse_path",
    "get_path",
    "fields_of",
    "missing_field",
    "quat_matrix",
    "path_text",
    "MEASURE_NEEDS",
    "EVENT_GROUPS",
]

Array = NDArray[np.float64]

# name -> (kind, required). Only the tip and the true target are needed (success
# and completion time); without the others helpfulness and/or friendliness are
# left empty with the reason. "command" is derived when absent; "nominal_target"
# is carried into the per-step table and the plausibility checks.
QUANTITIES: dict[str, tuple[str, bool]] = {
    "human_input": ("velocity", False),
    "robot_input": ("velocity", False),
    "command": ("velocity", False),
    "alpha": ("scalar", False),
    "tip": ("position", True),
    "true_target": ("position", True),
    "nominal_target": ("position", False),
}

METADATA_KEYS = (
    "policy", "participant", "condition", "trial", "trial_order", "session_kind", "synthetic",
    "intent_level", "autonomy_level", "intent_tau_s", "autonomy_offset_m", "set", "seed",
    "config_digest", "success_radius",
)
"""Session metadata a mapping may supply (the metrics' metadata columns)."""

EVENT_GROUPS = ("bolt", "outcome", "duration")
"""Named groups an approach event pattern may capture (docs/mapping.md)."""

MEASURE_NEEDS: dict[str, tuple[str, ...]] = {
    "helpfulness": ("alpha", "robot_input"),
    "friendliness": ("human_input", "command"),
}
"""The quantities each per-step measure needs beyond the tip and the true target."""

TF_TOPICS = ("/tf", "/tf_static")
"""Where a tf chain is read from by default; the last is the static one."""

UNITS: dict[str, dict[str, float]] = {
    "position": {"m": 1.0, "cm": 0.01, "mm": 0.001},
    "velocity": {"m/s": 1.0, "cm/s": 0.01, "mm/s": 0.001},
    "scalar": {"1": 1.0, "%": 0.01},
}
DEFAULT_UNITS = {"position": "m", "velocity": "m/s", "scalar": "1"}

_PATH_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
FieldPath = tuple[str | int, ...]


def parse_path(text: Any, where: str) -> FieldPath:
    """Parse a dotted field path with list indices, e.g. `pose.position` or `axes[2]`."""
    if not isinstance(text, str) or not text:
        raise ConfigError(f"{where}: a field path must be a non-empty string")
    parts: list[str | int] = []
    for piece in text.split("."):
        mt = _PATH_PART.match(piece)
        if mt is None:
            raise ConfigError(f"{where}: bad field path {text!r} (at {piece!r})")
        parts.append(mt.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", mt.group(2)))
    return tuple(parts)


def get_path(obj: Any, path: FieldPath) -> Any:
    """Follow a parsed field path through dicts, lists and decoded ROS objects."""
    for part in path:
        obj = obj[part] if isinstance(part, int) or isinstance(obj, dict) else getattr(obj, part)
    return obj


def fields_of(obj: Any) -> list[str] | None:
    """The field names of a decoded message (a dict, a rosbags or mcap_ros2 object, a
    protobuf message), in their order; None for a value that has no fields."""
    if isinstance(obj, dict):
        return [str(k) for k in obj]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        # rosbags' classes carry their type name as a field `__msgtype__`
        return [f.name for f in dataclasses.fields(obj) if not f.name.startswith("__")]
    desc = getattr(obj, "DESCRIPTOR", None)
    if desc is not None and hasattr(desc, "fields"):
        return [f.name for f in desc.fields]
    slots = getattr(type(obj), "__slots__", None)
    if isinstance(slots, (list, tuple)) and slots:
        return [str(n) for n in slots]
    if hasattr(obj, "__dict__") and not isinstance(obj, (str, bytes, int, float)):
        return [k for k in vars(obj) if not k.startswith("_")]
    return None


def missing_field(obj: Any, path: FieldPath) -> str:
    """Where `path` leaves `obj`, with the fields there ("" when the whole path exists)."""
    cur, done = obj, 0
    for part in path:
        try:
            nxt = get_path(cur, (part,))
        except (KeyError, AttributeError, IndexError, TypeError):
            where = path_text(path[:done]) or "the message"
            if isinstance(part, int):
                size = f" (it has {len(cur)})" if hasattr(cur, "__len__") else ""
                return f"{where} has no item [{part}]{size}"
            names = fields_of(cur)
            if not names:
                return f"{where} is {_kind(cur)}, which has no field {part!r}"
            close = difflib.get_close_matches(part, names, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            return f"{where} has no field {part!r}{hint}; its fields: {', '.join(names)}"
        cur, done = nxt, done + 1
    return ""


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if hasattr(v, "__len__"):
        return f"a list of {len(v)}"
    return f"a {type(v).__name__}"


def path_text(path: FieldPath) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return out


@dataclass(frozen=True)
class Frame:
    """A fixed transform into the robot base frame: p_base = scale R p + translation."""

    name: str = "base"
    rotation: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: float = 1.0

    def positions(self, p: Array) -> Array:
        """Transform positions (N, 3), metres."""
        result: Array = self.scale * p @ np.asarray(self.rotation).T + np.asarray(self.translation)
        return result

    def vectors(self, v: Array) -> Array:
        """Transform free vectors such as velocities (N, 3); no translation."""
        result: Array = self.scale * v @ np.asarray(self.rotation).T
        return result


@dataclass(frozen=True)
class QuantitySpec:
    """Where one quantity lives in the foreign log."""

    name: str
    topic: str
    fields: tuple[FieldPath, ...]
    units: str
    factor: float
    frame: Frame
    stamp: FieldPath | None = None
    orientation: FieldPath | None = None
    tool_offset: tuple[float, float, float] | None = None
    tf: tuple[str, ...] | None = None
    """A position read from the tf tree: the frames of the chain, first to last."""
    tf_topics: tuple[str, ...] = TF_TOPICS

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics this quantity is read from."""
        return self.tf_topics if self.tf is not None else (self.topic,)

    @property
    def kind(self) -> str:
        """`position`, `velocity` or `scalar`."""
        return QUANTITIES[self.name][0]


@dataclass(frozen=True)
class ClockSpec:
    """The control clock: the messages of one topic, or a fixed rate."""

    topic: str | None = None
    rate_hz: float | None = None
    stamp: FieldPath | None = None
    max_age_s: float | None = None


@dataclass(frozen=True)
class ApproachSpec:
    """Approach boundaries: string events matched by first word or by a pattern.

    `start`/`end` match the first word (`start bolt=2`, with `key=value` words
    captured); `start_pattern`/`end_pattern` are regular expressions searched
    in the text whose named groups (`EVENT_GROUPS`) are captured instead.
    `outcome`/`time` say whether success and completion time come from the
    tip ("tip", the default) or from the end event ("event").
    """

    topic: str
    field: FieldPath = ("data",)
    start: str = "start"
    end: str = "end"
    stamp: FieldPath | None = None
    start_pattern: re.Pattern[str] | None = None
    end_pattern: re.Pattern[str] | None = None
    outcome: str = "tip"
    time: str = "tip"
    success_outcomes: tuple[str, ...] = ("success",)
    json: bool = False
    """The field is JSON text of an object with `event`, `bolt`, `outcome` keys."""

    def rule(self, kind: str) -> str:
        """The rule that matches `kind` ("start" or "end") events, as the mapping gives it."""
        pattern = self.start_pattern if kind == "start" else self.end_pattern
        if pattern is not None:
            return f"{kind}_pattern {pattern.pattern!r}"
        return f"{kind} word {(self.start if kind == 'start' else self.end)!r}"

    def classify(self, text: str) -> tuple[str, dict[str, str]] | None:
        """("start" | "end", captured fields) of one event text, or None."""
        for kind, word, pattern in (("start", self.start, self.start_pattern),
                                    ("end", self.end, self.end_pattern)):
            if pattern is not None:
                mt = pattern.search(text)
                if mt is not None:
                    return kind, {k: v for k, v in mt.groupdict().items() if v is not None}
            else:
                tokens = text.split()
                if tokens and tokens[0] == word:
                    return kind, dict(tok.split("=", 1) for tok in tokens[1:] if "=" in tok)
        return None


@dataclass(frozen=True)
class MetaSource:
    """One metadata value: a constant, an MCAP metadata record key, or a topic field."""

    constant: str | None = None
    record: str | None = None
    key: str | None = None
    topic: str | None = None
    field: FieldPath | None = None
    json: FieldPath | None = None
    """With a topic: the field holds JSON text and this key path of it is the value."""


@dataclass(frozen=True)
class Mapping:
    """A parsed mapping file (docs/mapping.md)."""

    name: str
    clock: ClockSpec
    quantities: dict[str, QuantitySpec]
    approach: ApproachSpec | None = None
    metadata: dict[str, MetaSource] = field(default_factory=dict)
    derive_command: str = "blend"
    target_change_tol: float = 0.001
    path: Path | None = None
    types: dict[str, str] = field(default_factory=dict)
    """Message type name -> .msg definition, for custom types a bag does not define."""


# ---------------------------------------------------------------- parsing


def _table(data: Any, where: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a table")
    return data


def _keys(data: dict[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s): {', '.join(unknown)}")


def _number(v: Any, where: str, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where} must be a finite number")
    if positive and not v > 0:
        raise ConfigError(f"{where} must be > 0")
    return float(v)


def _vec3(v: Any, where: str) -> tuple[float, float, float]:
    if not isinstance(v, list) or len(v) != 3:
        raise ConfigError(f"{where} must be a list of three numbers")
    a, b, c = (_number(x, where) for x in v)
    return (a, b, c)


def _string(v: Any, where: str) -> str:
    if not isinstance(v, str) or not v:
        raise ConfigError(f"{where} must be a non-empty string")
    return v


def _rotation(spec: dict[str, Any], where: str) -> NDArray[np.float64]:
    given = [k for k in ("rotation", "quaternion", "rpy_deg") if k in spec]
    if len(given) > 1:
        raise ConfigError(f"{where}: give only one of rotation, quaternion, rpy_deg")
    if not given:
        return np.eye(3)
    kind = given[0]
    if kind == "rotation":
        rows = spec["rotation"]
        if not isinstance(rows, list) or len(rows) != 3:
            raise ConfigError(f"{where}.rotation must be a 3x3 list of rows")
        R = np.array([_vec3(r, f"{where}.rotation") for r in rows])
    elif kind == "quaternion":
        q = spec["quaternion"]
        if not isinstance(q, list) or len(q) != 4:
            raise ConfigError(f"{where}.quaternion must be [x, y, z, w]")
        qa = np.array([_number(c, f"{where}.quaternion") for c in q])
        n = np.linalg.norm(qa)
        if not abs(n - 1.0) < 1e-6:
            raise ConfigError(f"{where}.quaternion must have unit norm, got {n:.6g}")
        R = quat_matrix(qa / n)
    else:
        r, p, y = np.radians(_vec3(spec["rpy_deg"], f"{where}.rpy_deg"))
        cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
        Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
        Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
        R = Rz @ Ry @ Rx
    if not (np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0):
        raise ConfigError(f"{where}: rotation is not a proper rotation matrix (R R^T != I "
                          "or det R != 1)")
    return R


def quat_matrix(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix of a unit quaternion [x, y, z, w]."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _frame(name: str, spec: dict[str, Any], where: str) -> Frame:
    _keys(spec, {"rotation", "quaternion", "rpy_deg", "translation", "scale"}, where)
    R = _rotation(spec, where)
    translation = _vec3(spec["translation"], f"{where}.translation") if "translation" in spec \
        else (0.0, 0.0, 0.0)
    scale = _number(spec.get("scale", 1.0), f"{where}.scale", positive=True)
    return Frame(name, tuple(tuple(float(v) for v in row) for row in R), translation, scale)


def parse_chain(text: str) -> tuple[str, ...]:
    """`"base_link -> link_6 -> tool_frame"` as frame names (two at least); leading '/'
    (ROS 1 frame ids) dropped."""
    frames = tuple(f.strip().lstrip("/") for f in text.split("->"))
    if len(frames) < 2 or not all(frames):
        raise ValueError(f"{text!r} is not a chain of frames such as 'base_link -> tool_frame'")
    if len(set(frames)) != len(frames):
        raise ValueError(f"{text!r} names a frame twice")
    return frames


def _tf_quantity(name: str, spec: dict[str, Any], frames: dict[str, Frame], where: str
                 ) -> QuantitySpec:
    """A position given as a tf chain: `tf = "base_link -> tool_frame"`."""
    if QUANTITIES[name][0] != "position":
        raise ConfigError(f"{where}.tf: only positions (tip, targets) come from a tf tree")
    _keys(spec, {"tf", "tf_topics", "units", "frame", "tool_offset"}, where)
    try:
        chain = parse_chain(_string(spec["tf"], f"{where}.tf"))
    except ValueError as e:
        raise ConfigError(f"{where}.tf: {e}") from None
    topics = spec.get("tf_topics", list(TF_TOPICS))
    if not isinstance(topics, list) or not 1 <= len(topics) <= 2:
        raise ConfigError(f"{where}.tf_topics must be a list of one or two topics (the "
                          "second holds static transforms)")
    units = spec.get("units", "m")
    if units not in UNITS["position"]:
        raise ConfigError(f"{where}.units: {units!r} is not a position unit "
                          f"(one of {', '.join(UNITS['position'])})")
    frame_name = spec.get("frame", "base")
    if frame_name != "base" and frame_name not in frames:
        raise ConfigError(f"{where}.frame: no [frames.{frame_name}] table")
    offset = _vec3(spec["tool_offset"], f"{where}.tool_offset") if "tool_offset" in spec \
        else None
    names = tuple(_string(t, f"{where}.tf_topics") for t in topics)
    return QuantitySpec(name, names[0], (), units, UNITS["position"][units],
                        frames.get(frame_name, Frame()), tool_offset=offset, tf=chain,
                        tf_topics=names)


def _quantity(name: str, spec: dict[str, Any], frames: dict[str, Frame], where: str
              ) -> QuantitySpec:
    if "tf" in spec:
        return _tf_quantity(name, spec, frames, where)
    kind = QUANTITIES[name][0]
    allowed = {"topic", "field", "units", "frame", "stamp"}
    if name == "tip":
        allowed |= {"orientation", "tool_offset"}
    _keys(spec, allowed, where)
    topic = _string(spec.get("topic"), f"{where}.topic")
    raw = spec.get("field")
    if isinstance(raw, list):
        if kind == "scalar" or len(raw) != 3:
            raise ConfigError(f"{where}.field: a list of paths must name the x, y and z fields"
                              + (" (alpha is a scalar)" if kind == "scalar" else ""))
        fields = tuple(parse_path(p, f"{where}.field") for p in raw)
    else:
        fields = (parse_path(raw, f"{where}.field"),)
    units = spec.get("units", DEFAULT_UNITS[kind])
    if units not in UNITS[kind]:
        raise ConfigError(f"{where}.units: {units!r} is not a {kind} unit "
                          f"(one of {', '.join(UNITS[kind])})")
    frame_name = spec.get("frame", "base")
    if kind == "scalar" and "frame" in spec:
        raise ConfigError(f"{where}: alpha is a scalar and has no frame")
    if frame_name != "base" and frame_name not in frames:
        raise ConfigError(f"{where}.frame: no [frames.{frame_name}] table")
    stamp = parse_path(spec["stamp"], f"{where}.stamp") if "stamp" in spec else None
    orientation = parse_path(spec["orientation"], f"{where}.orientation") \
        if "orientation" in spec else None
    offset = _vec3(spec["tool_offset"], f"{where}.tool_offset") if "tool_offset" in spec \
        else None
    if offset is not None and orientation is None:
        raise ConfigError(f"{where}: tool_offset needs an orientation field path")
    return QuantitySpec(name, topic, fields, units, UNITS[kind][units],
                        frames.get(frame_name, Frame()), stamp, orientation, offset)


def _meta(key: str, v: Any, where: str) -> MetaSource:
    if isinstance(v, bool):
        raise ConfigError(f"{where}: a boolean is not a metadata value")
    if isinstance(v, (str, int, float)):
        return MetaSource(constant=repr(v) if isinstance(v, float) else str(v))
    spec = _table(v, where)
    if "record" in spec:
        _keys(spec, {"record", "key"}, where)
        return MetaSource(record=_string(spec["record"], f"{where}.record"),
                          key=_string(spec.get("key", key), f"{where}.key"))
    if "topic" in spec:
        _keys(spec, {"topic", "field", "json"}, where)
        return MetaSource(topic=_string(spec["topic"], f"{where}.topic"),
                          field=parse_path(spec.get("field", "data"), f"{where}.field"),
                          json=parse_path(spec["json"], f"{where}.json") if "json" in spec
                          else None)
    raise ConfigError(f"{where}: give a value, {{ record, key }} or {{ topic, field[, json] }}")


def _pattern(v: Any, where: str) -> re.Pattern[str]:
    text = _string(v, where)
    try:
        pat = re.compile(text)
    except re.error as e:
        raise ConfigError(f"{where}: not a regular expression ({e})") from None
    unknown = sorted(set(pat.groupindex) - set(EVENT_GROUPS))
    if unknown:
        raise ConfigError(f"{where}: unknown named group(s) {', '.join(unknown)} (use "
                          f"{', '.join(EVENT_GROUPS)})")
    return pat


def _approach(at: dict[str, Any], where: str) -> ApproachSpec:
    _keys(at, {"topic", "field", "start", "end", "stamp", "start_pattern", "end_pattern",
               "outcome", "time", "success_outcomes", "json"}, where)
    if not isinstance(at.get("json", False), bool):
        raise ConfigError(f"{where}.json must be true or false")
    for kind in ("start", "end"):
        if kind in at and f"{kind}_pattern" in at:
            raise ConfigError(f"{where}: give {kind} (a first word) or {kind}_pattern, not both")
    for key in ("outcome", "time"):
        if at.get(key, "tip") not in ("tip", "event"):
            raise ConfigError(f"{where}.{key} must be 'tip' or 'event', got {at[key]!r}")
    words = at.get("success_outcomes", ["success"])
    if not isinstance(words, list) or not words or not all(
            isinstance(w, str) and w for w in words):
        raise ConfigError(f"{where}.success_outcomes must be a list of outcome words")
    return ApproachSpec(
        topic=_string(at.get("topic"), f"{where}.topic"),
        field=parse_path(at.get("field", "data"), f"{where}.field"),
        start=_string(at.get("start", "start"), f"{where}.start"),
        end=_string(at.get("end", "end"), f"{where}.end"),
        stamp=parse_path(at["stamp"], f"{where}.stamp") if "stamp" in at else None,
        start_pattern=_pattern(at["start_pattern"], f"{where}.start_pattern")
        if "start_pattern" in at else None,
        end_pattern=_pattern(at["end_pattern"], f"{where}.end_pattern")
        if "end_pattern" in at else None,
        outcome=str(at.get("outcome", "tip")), time=str(at.get("time", "tip")),
        success_outcomes=tuple(w.lower() for w in words), json=bool(at.get("json", False)),
    )


def mapping_from_dict(data: dict[str, Any], where: str = "mapping") -> Mapping:
    """Build and validate a Mapping from the parsed TOML tables."""
    _keys(data, {"mapping", "clock", "frames", "quantities", "approach", "metadata", "derive",
                 "types"}, where)
    head = _table(data.get("mapping", {}), f"{where}: [mapping]")
    _keys(head, {"name", "version", "target_change_tol"}, f"{where}: [mapping]")
    if head.get("version", 1) != 1:
        raise ConfigError(f"{where}: [mapping].version {head.get('version')!r} is not 1")
    name = str(head.get("name", "mapping"))
    tol = _number(head.get("target_change_tol", 0.001), f"{where}: [mapping].target_change_tol")

    frames_t = _table(data.get("frames", {}), f"{where}: [frames]")
    frames = {n: _frame(n, _table(s, f"{where}: [frames.{n}]"), f"{where}: [frames.{n}]")
              for n, s in frames_t.items()}

    qt = _table(data.get("quantities"), f"{where}: [quantities]") if "quantities" in data \
        else {}
    _keys(qt, set(QUANTITIES), f"{where}: [quantities]")
    quantities = {n: _quantity(n, _table(s, f"{where}: [quantities.{n}]"), frames,
                               f"{where}: [quantities.{n}]") for n, s in qt.items()}
    missing = [n for n, (_, req) in QUANTITIES.items() if req and n not in quantities]
    if missing:
        raise ConfigError(f"{where}: [quantities] lacks {', '.join(missing)} (success and "
                          "completion time need the tip and the true target)")

    ct = _table(data.get("clock"), f"{where}: [clock]") if "clock" in data else {}
    _keys(ct, {"topic", "rate_hz", "stamp", "max_age_s"}, f"{where}: [clock]")
    if ("topic" in ct) == ("rate_hz" in ct):
        raise ConfigError(f"{where}: [clock] needs exactly one of topic or rate_hz")
    if "stamp" in ct and "topic" not in ct:
        raise ConfigError(f"{where}: [clock].stamp only applies to a clock topic")
    clock = ClockSpec(
        topic=_string(ct["topic"], f"{where}: [clock].topic") if "topic" in ct else None,
        rate_hz=_number(ct["rate_hz"], f"{where}: [clock].rate_hz", positive=True)
        if "rate_hz" in ct else None,
        stamp=parse_path(ct["stamp"], f"{where}: [clock].stamp") if "stamp" in ct else None,
        max_age_s=_number(ct["max_age_s"], f"{where}: [clock].max_age_s", positive=True)
        if "max_age_s" in ct else None,
    )

    approach = None
    if "approach" in data:
        approach = _approach(_table(data["approach"], f"{where}: [approach]"),
                             f"{where}: [approach]")

    mt = _table(data.get("metadata", {}), f"{where}: [metadata]")
    _keys(mt, set(METADATA_KEYS), f"{where}: [metadata]")
    metadata = {k: _meta(k, v, f"{where}: [metadata].{k}") for k, v in mt.items()}

    dt = _table(data.get("derive", {}), f"{where}: [derive]")
    _keys(dt, {"command"}, f"{where}: [derive]")
    derive = dt.get("command", "blend")
    if derive not in ("blend", "tip"):
        raise ConfigError(f"{where}: [derive].command must be 'blend' or 'tip', got {derive!r}")
    tt = _table(data.get("types", {}), f"{where}: [types]")
    types = {}
    for type_name, text in tt.items():
        if not re.fullmatch(r"[A-Za-z_]\w*/(?:msg/)?[A-Za-z_]\w*", type_name):
            raise ConfigError(f"{where}: [types]: {type_name!r} is not a message type name "
                              "such as omni_msgs/msg/OmniState")
        types[type_name if "/msg/" in type_name else type_name.replace("/", "/msg/")] = \
            _string(text, f"{where}: [types].{type_name}")
    return Mapping(name, clock, quantities, approach, metadata, derive, tol, types=types)


def load_mapping(path: str | Path) -> Mapping:
    """Load a mapping TOML file; raises ConfigError naming the file."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such mapping file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{p}: not valid TOML: {e}") from None
    m = mapping_from_dict(data, where=str(p))
    return Mapping(m.name, m.clock, m.quantities, m.approach, m.metadata, m.derive_command,
                   m.target_change_tol, p, m.types)
