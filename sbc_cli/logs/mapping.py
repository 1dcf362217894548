"""Reading foreign recordings (MCAP, ROS 2 and ROS 1 bags) through a TOML mapping file.

A mapping (docs/mapping.md) names, for each quantity the metrics need, the
topic, the field path, the units and the frame, plus the control clock on
which all quantities are resampled by zero-order hold, the approach
boundaries and the session metadata. `Mapping.read` turns one opened
recording (`sbc_cli.logs.foreign.Recording`: an MCAP file or a ROS bag of
any kind, opened by `sbc_cli.logs.bags.open_recording`, which also decodes
the messages) into the same `Session` the sbc reader returns, so the
metrics code is one. It reads the messages in the recording's own order and
sorts each quantity by time. This module owns the mapping format and the
resampling; it computes no metrics and must not import pandas or the CLI.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import sys
from collections.abc import Callable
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
from sbc_cli.logs.bags import open_recording
from sbc_cli.logs.container import Limits
from sbc_cli.logs.foreign import McapRecording, Recording
from sbc_cli.logs.reader import (
    ApproachInfo,
    McapSource,
    Session,
    segment_steps,
)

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
    "read_mapped",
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


def _path_text(path: FieldPath) -> str:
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

    def read(self, src: McapSource | Recording) -> Session:
        """Resample one opened foreign recording onto the control clock; see docs/mapping.md."""
        rec = McapRecording(src.path, [src]) if isinstance(src, McapSource) else src
        return _MappedReader(self, rec).run()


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


def _quantity(name: str, spec: dict[str, Any], frames: dict[str, Frame], where: str
              ) -> QuantitySpec:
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
               "outcome", "time", "success_outcomes"}, where)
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
        success_outcomes=tuple(w.lower() for w in words),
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


def read_mapped(path: str | Path, mapping: Mapping, limits: Limits | None = None) -> Session:
    """Read one foreign recording (MCAP, ROS 2 bag folder, .db3, ROS 1 .bag) through a mapping.

    Raises:
        LogReadError: (a LogError) naming the file and the problem.
    """
    with open_recording(path, limits, mapping.types) as src:
        return mapping.read(src)


# ---------------------------------------------------------------- reading


def _stamp_ns(v: Any) -> int:
    """A ROS Time ({sec, nanosec} or {sec, nsec}), a protobuf Timestamp ({seconds, nanos},
    as Foxglove's schemas have it) or float seconds, as nanoseconds."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return int(round(float(v) * 1e9))
    for sec_name, nsec_names in (("sec", ("nanosec", "nsec")), ("seconds", ("nanos",))):
        try:
            sec = get_path(v, (sec_name,))
        except (KeyError, AttributeError):
            continue
        for name in nsec_names:
            try:
                return int(sec) * 1_000_000_000 + int(get_path(v, (name,)))
            except (KeyError, AttributeError):
                pass
    raise KeyError("a time needs sec and nanosec (or nsec), or seconds and nanos")


def _components(v: Any) -> tuple[float, float, float]:
    if isinstance(v, dict):
        return (v["x"], v["y"], v["z"])
    if isinstance(v, (list, tuple)):
        if len(v) != 3:
            raise ValueError(f"expected 3 components, got {len(v)}")
        return (v[0], v[1], v[2])
    return (v.x, v.y, v.z)


def _quat(v: Any) -> tuple[float, float, float, float]:
    if isinstance(v, dict):
        return (v["x"], v["y"], v["z"], v["w"])
    if isinstance(v, (list, tuple)):
        return (v[0], v[1], v[2], v[3])
    return (v.x, v.y, v.z, v.w)


def rotate(q: Array, v: NDArray[np.float64]) -> Array:
    """Rotate vector v (3,) by unit quaternions q (N, 4) [x, y, z, w]."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    u, w = q[:, :3], q[:, 3:4]
    t = 2.0 * np.cross(u, v)
    result: Array = v + w * t + np.cross(u, t)
    return result


class _Samples:
    """Time-stamped samples of one quantity, collected while streaming."""

    def __init__(self) -> None:
        self.times: list[int] = []
        self.values: list[Any] = []


class _MappedReader:
    def __init__(self, mapping: Mapping, src: Recording):
        self.mp = mapping
        self.src = src
        self.samples = {n: _Samples() for n in mapping.quantities}
        self.clock: list[int] = []
        self.events: list[tuple[int, str, dict[str, str]]] = []
        self.n_event_messages = 0
        self.unmatched: list[str] = []
        self.meta_topic: dict[str, str] = {}
        self.meta_time: dict[str, int] = {}
        self.meta_problem: dict[str, str] = {}
        self.warnings: list[str] = []

    # -- streaming
    def _handlers(self) -> dict[str, list[Callable[[Any, int], None]]]:
        h: dict[str, list[Callable[[Any, int], None]]] = {}
        for spec in self.mp.quantities.values():
            h.setdefault(spec.topic, []).append(self._quantity_handler(spec))
        ck = self.mp.clock
        if ck.topic is not None:
            stamp = ck.stamp

            def on_clock(obj: Any, log_ns: int) -> None:
                self.clock.append(_stamp_ns(get_path(obj, stamp)) if stamp else log_ns)
            h.setdefault(ck.topic, []).append(on_clock)
        if self.mp.approach is not None:
            h.setdefault(self.mp.approach.topic, []).append(self._event_handler(self.mp.approach))
        for key, ms in self.mp.metadata.items():
            if ms.topic is not None:
                h.setdefault(ms.topic, []).append(self._meta_handler(key, ms))
        return h

    def _quantity_handler(self, spec: QuantitySpec) -> Callable[[Any, int], None]:
        s = self.samples[spec.name]
        fields, stamp, orient = spec.fields, spec.stamp, spec.orientation
        scalar = spec.kind == "scalar"

        def on_message(obj: Any, log_ns: int) -> None:
            try:
                if scalar:
                    val: Any = get_path(obj, fields[0])
                elif len(fields) == 3:
                    val = tuple(get_path(obj, f) for f in fields)
                else:
                    val = _components(get_path(obj, fields[0]))
                if orient is not None:
                    val = (*val, *_quat(get_path(obj, orient)))
                t = _stamp_ns(get_path(obj, stamp)) if stamp is not None else log_ns
            except (KeyError, AttributeError, IndexError, TypeError, ValueError) as e:
                raise self.src.fail(
                    f"topic {spec.topic} ({spec.name}): field "
                    f"{' / '.join(_path_text(f) for f in fields)} not found or not a "
                    f"{'number' if scalar else '3-vector'} in {self._type(spec.topic)} ({e})"
                ) from None
            s.times.append(t)
            s.values.append(val)
        return on_message

    def _event_handler(self, spec: ApproachSpec) -> Callable[[Any, int], None]:
        def on_event(obj: Any, log_ns: int) -> None:
            try:
                v = get_path(obj, spec.field)
                t = _stamp_ns(get_path(obj, spec.stamp)) if spec.stamp is not None else log_ns
            except (KeyError, AttributeError, IndexError, TypeError) as e:
                raise self.src.fail(f"topic {spec.topic} (approach): field "
                                    f"{_path_text(spec.field)} not found ({e})") from None
            self.n_event_messages += 1
            extra: dict[str, str] = {}
            if isinstance(v, dict):
                extra = {str(k): str(x) for k, x in v.items() if x is not None}
                text = extra.pop("event", "")
            else:
                text = str(v)
            got = spec.classify(text)
            if got is None:
                if len(self.unmatched) < 3 and text not in self.unmatched:
                    self.unmatched.append(text)
                return
            kind, captured = got
            self.events.append((t, kind, {**extra, **captured}))
        return on_event

    def _meta_handler(self, key: str, ms: MetaSource) -> Callable[[Any, int], None]:
        assert ms.field is not None
        where = f"topic {ms.topic} (metadata {key})"

        def on_meta(obj: Any, log_ns: int) -> None:
            # the earliest message that has the value, whatever order the recording yields
            if key in self.meta_topic and self.meta_time[key] <= log_ns:
                return
            try:
                raw = get_path(obj, ms.field)  # type: ignore[arg-type]
            except (KeyError, AttributeError, IndexError, TypeError):
                raise self.src.fail(f"{where}: field {_path_text(ms.field or ())} not "
                                    "found") from None
            if ms.json is None:
                self.meta_topic[key], self.meta_time[key] = str(raw), log_ns
                return
            try:
                doc = json.loads(str(raw))
            except ValueError:
                self.meta_problem[key] = f"{where}: field {_path_text(ms.field or ())} is not " \
                                         f"JSON (e.g. {str(raw)[:40]!r})"
                return
            try:
                val = get_path(doc, ms.json)
            except (KeyError, AttributeError, IndexError, TypeError):
                keys = sorted(doc) if isinstance(doc, dict) else []
                self.meta_problem[key] = (f"{where}: the JSON has no key {_path_text(ms.json)}"
                                          f"{_suggest(_path_text(ms.json), keys)} (keys: "
                                          f"{', '.join(keys) or 'none'})")
                return
            if val is not None:
                self.meta_topic[key], self.meta_time[key] = str(val), log_ns
                self.meta_problem.pop(key, None)
        return on_meta

    def _type(self, topic: str) -> str:
        return self.src.topics.get(topic) or "its messages"

    def _stream(self) -> None:
        handlers = self._handlers()
        for topic, log_ns, obj in self.src.messages(list(handlers)):
            for handle in handlers[topic]:
                handle(obj, log_ns)

    # -- assembling
    def _array(self, name: str) -> tuple[NDArray[np.int64], Array] | None:
        s = self.samples.get(name)
        if s is None or not s.times:
            return None
        spec = self.mp.quantities[name]
        times = np.asarray(s.times, dtype=np.int64)
        try:
            vals = np.asarray(s.values, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise self.src.fail(f"topic {spec.topic} ({name}): non-numeric value ({e})") from None
        if vals.ndim == 1:
            vals = vals[:, None]
        bad = ~np.isfinite(vals)
        if bad.any():
            i = int(np.nonzero(bad.any(axis=1))[0][0])
            raise self.src.fail(f"NaN or infinite value on topic {spec.topic} ({name}), "
                                f"message {i}; {int(bad.any(axis=1).sum())} such message(s)")
        if np.any(np.diff(times) < 0):
            order = np.argsort(times, kind="stable")
            times, vals = times[order], vals[order]
        vals = self._to_base(spec, vals)
        return times, vals

    @staticmethod
    def _to_base(spec: QuantitySpec, vals: Array) -> Array:
        if spec.kind == "scalar":
            return vals[:, 0] * spec.factor
        xyz = vals[:, :3] * spec.factor
        if spec.kind == "velocity":
            return spec.frame.vectors(xyz)
        if spec.tool_offset is not None:
            xyz = xyz + rotate(vals[:, 3:7], np.asarray(spec.tool_offset))
        return spec.frame.positions(xyz)

    def _absent(self, topic: str, what: str) -> str:
        """Why a topic gave nothing: not in the file (with a close match) or no messages."""
        if self.src.topics and topic not in self.src.topics:
            return f"missing topic {topic} ({what}){_suggest(topic, list(self.src.topics))}"
        return f"no messages on topic {topic} ({what})"

    def _missing(self, name: str) -> str:
        spec = self.mp.quantities.get(name)
        if spec is None:
            return f"{name} is not in the mapping"
        return self._absent(spec.topic, name)

    def _ticks(self, arrays: dict[str, tuple[NDArray[np.int64], Array]]) -> NDArray[np.int64]:
        ck = self.mp.clock
        if ck.topic is not None:
            if not self.clock:
                raise self.src.fail(self._absent(ck.topic, "the control clock"))
            ticks = np.unique(np.asarray(self.clock, dtype=np.int64))
        else:
            assert ck.rate_hz is not None
            start = max(int(t[0]) for t, _ in arrays.values())
            # on-change topics (targets) stop early and are held; the session
            # runs until the last sample of any quantity
            end = max(int(t[-1]) for t, _ in arrays.values())
            if end < start:
                raise self.src.fail("the mapped topics do not overlap in time")
            period = 1e9 / ck.rate_hz
            n = int(math.floor((end - start) / period + 1e-9)) + 1
            ticks = start + np.round(np.arange(n) * period).astype(np.int64)
        return ticks

    def _gather(self) -> dict[str, tuple[NDArray[np.int64], Array]]:
        """The mapped quantities with samples; a needed one absent fails the file."""
        arrays: dict[str, tuple[NDArray[np.int64], Array]] = {}
        for name, (_, required) in QUANTITIES.items():
            if name == "nominal_target":
                continue
            got = self._array(name)
            if got is not None:
                arrays[name] = got
            elif required:
                raise self.src.fail(self._missing(name) + "; it cannot be derived")
            elif name in self.mp.quantities:
                self.warnings.append(self._missing(name) + ": " + _affects(name))
        return arrays

    def _hold(self, arrays: dict[str, tuple[NDArray[np.int64], Array]]
              ) -> tuple[NDArray[np.int64], dict[str, Array]]:
        ticks = self._ticks(arrays)
        keep = np.ones(ticks.shape[0], dtype=bool)
        held: dict[str, Array] = {}
        for name, (times, vals) in arrays.items():
            idx = np.searchsorted(times, ticks, side="right") - 1
            keep &= idx >= 0
            if self.mp.clock.max_age_s is not None:
                age = ticks - times[np.maximum(idx, 0)]
                keep &= age <= self.mp.clock.max_age_s * 1e9
            held[name] = vals[np.maximum(idx, 0)]
        if not keep.any():
            raise self.src.fail("no control tick has a sample of every quantity "
                                + ("within clock.max_age_s" if self.mp.clock.max_age_s
                                   else "at or before it"))
        return ticks[keep], {n: v[keep] for n, v in held.items()}

    def _command(self, ticks: NDArray[np.int64], held: dict[str, Array],
                 segment: NDArray[np.int64], has_events: bool
                 ) -> tuple[Array | None, tuple[str, ...], str]:
        """m_t: mapped, blended (FSA2) or from the tip's motion; else why not."""
        if "command" in held:
            return held["command"], (), ""
        if self.mp.derive_command == "blend":
            lack = [n for n in ("alpha", "human_input", "robot_input") if n not in held]
            if lack:
                return None, (), (f"the command is not mapped and cannot be blended without "
                                  f"{', '.join(lack)} ({'; '.join(self._missing(n) for n in lack)}"
                                  "); [derive] command = \"tip\" takes the tip's motion")
            a = held["alpha"][:, None]
            return (1.0 - a) * held["human_input"] + a * held["robot_input"], \
                ("command:blend",), ""
        seg = segment_steps(segment, held["true_target"], has_events, self.mp.target_change_tol)
        tip_m = _tip_velocity(ticks, held["tip"], seg)
        if tip_m is None:
            raise self.src.fail("cannot derive the command from tool-tip positions: "
                                "fewer than two control ticks")
        return tip_m, ("command:tip",), ""

    def _unsupported(self, held: dict[str, Array], m: Array | None, why_m: str
                     ) -> dict[str, str]:
        out: dict[str, str] = {}
        lack = [n for n in MEASURE_NEEDS["helpfulness"] if n not in held]
        if lack:
            out["helpfulness"] = "; ".join(self._missing(n) for n in lack)
        if "human_input" not in held:
            out["friendliness"] = self._missing("human_input")
        elif m is None:
            out["friendliness"] = why_m
        return out

    def run(self) -> Session:
        self._stream()
        arrays = self._gather()
        nominal = self._array("nominal_target")
        ticks, held = self._hold(arrays)
        n = ticks.shape[0]
        if nominal is not None:
            idx = np.searchsorted(nominal[0], ticks, side="right") - 1
            nom = np.where((idx >= 0)[:, None], nominal[1][np.maximum(idx, 0)], np.nan)
        else:
            nom = np.full((n, 3), np.nan)
        segment, approaches = self._segments(ticks)
        m, derived, why_m = self._command(ticks, held, segment, bool(approaches))
        nan3 = np.full((n, 3), np.nan)
        ap = self.mp.approach
        self._check_events()
        return Session(
            path=self.src.path, metadata=self._metadata(), t=(ticks - ticks[0]) / 1e9,
            tip=held["tip"], x=held.get("human_input", nan3), y=held.get("robot_input", nan3),
            m=m if m is not None else nan3, alpha=held.get("alpha", np.full(n, np.nan)),
            true=held["true_target"], nominal=nom,
            true_id=np.full(n, np.nan), segment=segment,
            approaches=approaches, derived=derived,
            target_change_tol=self.mp.target_change_tol,
            unsupported=self._unsupported(held, m, why_m), warnings=self.warnings,
            event_outcome=ap is not None and ap.outcome == "event",
            event_time=ap is not None and ap.time == "event",
            success_outcomes=ap.success_outcomes if ap is not None else ("success",),
        )

    def _check_events(self) -> None:
        """Warn when the approach topic gave no usable boundary (a typo must not be silent)."""
        ap = self.mp.approach
        if ap is None:
            return
        fallback = "; approaches are segmented on changes of the true target"
        if not self.n_event_messages:
            self.warnings.append(self._absent(ap.topic, "approach events") + fallback)
            return
        kinds = {kind for _, kind, _ in self.events}
        if "start" in kinds:
            return
        k, w, p = ("start", ap.start, ap.start_pattern)
        how = f"{k}_pattern {p.pattern!r}" if p is not None else f"{k} word {w!r}"
        seen = ", ".join(repr(u) for u in self.unmatched) or "none unmatched"
        only = " (only end events did)" if kinds else ""
        self.warnings.append(f"none of the {self.n_event_messages} message(s) on {ap.topic} "
                             f"matched the {how}{only}; e.g. {seen}{fallback}")

    def _segments(self, ticks: NDArray[np.int64]) -> tuple[NDArray[np.int64], list[ApproachInfo]]:
        segment = np.full(ticks.shape[0], -1, dtype=np.int64)
        if self.mp.approach is None:
            return segment, []
        never = np.iinfo(np.int64).max
        starts: list[int] = []
        ends: list[int] = []
        infos: list[ApproachInfo] = []
        for t, kind, kv in sorted(self.events, key=lambda e: e[0]):
            if kind == "start":
                starts.append(t)
                ends.append(never)
                infos.append(ApproachInfo(index=len(infos), bolt=_int_or_none(kv.get("bolt"))))
            elif infos and ends[-1] == never:  # an end without an open start is ignored
                ends[-1] = t
                old = infos[-1]
                bolt = old.bolt if old.bolt is not None else _int_or_none(kv.get("bolt"))
                infos[-1] = ApproachInfo(old.index, bolt, kv.get("outcome"),
                                         self._duration(kv, (t - starts[-1]) / 1e9))
        if not infos:  # no boundaries in this file: the metrics segment on the true target
            return segment, []
        s = np.searchsorted(np.asarray(starts, dtype=np.int64), ticks, side="right") - 1
        e = np.asarray(ends, dtype=np.int64)
        inside = (s >= 0) & (ticks <= e[np.maximum(s, 0)])
        segment[inside] = s[inside]
        return segment, infos

    def _duration(self, kv: dict[str, str], between: float) -> float:
        """The end event's own duration (s) when it states one, else end minus start."""
        raw = kv.get("duration")
        if raw is None:
            return between
        try:
            v = float(raw)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and v >= 0):
            self.warnings.append(f"approach end event duration {raw!r} is not a time in "
                                 "seconds; end minus start used")
            return between
        return v

    def _metadata(self) -> dict[str, str]:
        out: dict[str, str] = {"mapping": self.mp.name}
        for key, ms in self.mp.metadata.items():
            if ms.constant is not None:
                out[key] = ms.constant
            elif ms.record is not None:
                rec = self.src.metadata.get(ms.record)
                if rec is None:
                    self.warnings.append(
                        f"metadata {key}: no metadata record {ms.record!r} in the file"
                        f"{_suggest(ms.record, list(self.src.metadata))} (records: "
                        f"{', '.join(sorted(self.src.metadata)) or 'none'})")
                elif ms.key in rec:
                    out[key] = rec[ms.key]
                else:
                    self.warnings.append(
                        f"metadata {key}: record {ms.record!r} has no key {ms.key!r}"
                        f"{_suggest(str(ms.key), list(rec))} (keys: {', '.join(sorted(rec))})")
            elif key in self.meta_topic:
                out[key] = self.meta_topic[key]
            elif key in self.meta_problem:
                self.warnings.append(self.meta_problem[key])
            else:
                self.warnings.append(f"metadata {key}: "
                                     + self._absent(str(ms.topic), f"metadata {key}"))
        return out


def _suggest(name: str, candidates: list[str]) -> str:
    """' (did you mean 'x'?)' for a close match among candidates, else ''."""
    close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.85)
    return f" (did you mean {close[0]!r}?)" if close else ""


_AFFECTS = {
    "alpha": "helpfulness not computed, and the command cannot be blended",
    "robot_input": "helpfulness not computed, and the command cannot be blended",
    "human_input": "friendliness not computed",
    "command": "the command is derived instead ([derive])",
}


def _affects(name: str) -> str:
    """What a mapped quantity without samples costs."""
    return _AFFECTS.get(name, "not used")


def _int_or_none(v: str | None) -> int | None:
    try:
        return int(v) if v is not None else None
    except ValueError:
        return None


def _tip_velocity(ticks: NDArray[np.int64], tip: Array, seg: NDArray[np.int64]) -> Array | None:
    """m_t = (tip_{t+1} - tip_t) / dt, the motion the command produced; backward at breaks."""
    n = ticks.shape[0]
    if n < 2:
        return None
    dt = np.diff(ticks) / 1e9
    fwd = np.diff(tip, axis=0) / dt[:, None]
    m = np.empty_like(tip)
    m[:-1] = fwd
    m[-1] = fwd[-1]
    brk = np.flatnonzero(seg[1:] != seg[:-1])  # last tick of each approach
    ok = brk >= 1
    m[brk[ok]] = fwd[brk[ok] - 1]
    return m
