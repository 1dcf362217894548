"""What a recording holds: storage, time span, and per topic its type, count, rate and fields.

`inspect_recording(path)` opens any recording sbc reads (MCAP, ROS 2 bag
folders of either storage, `.db3`, ROS 1 bags; `sbc_cli.recordings.bags`)
and goes through every message once without decoding it, counting messages
and times per topic; the first `SAMPLES` messages of each topic are decoded
and walked into a tree of field paths with their kinds (a 3-vector, a
quaternion, a pose, a time, a number, a string, a list of numbers, JSON
keys seen in a string). A topic whose messages cannot be decoded is listed
with the reason, never fatal. The result (`Inspection`) is data with one
JSON shape (`to_json`); `sbc inspect` renders it and
`sbc_cli.recordings.draft` turns it into a drafted mapping. This module
owns that survey; it computes no measure.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sbc_cli.files.discover import recording_kind
from sbc_cli.logs.container import Limits
from sbc_cli.logs.reader import LogReadError
from sbc_cli.recordings.bags import open_recording
from sbc_cli.recordings.mapping import fields_of, get_path

__all__ = ["SAMPLES", "FieldInfo", "Inspection", "TopicInfo", "inspect_recording"]

SAMPLES = 200
"""Messages decoded per topic to find its fields, their magnitudes and JSON keys."""
_TEXTS = 8
"""Distinct texts (and JSON values per key) kept per topic."""
_DEPTH = 8
_LEAVES = ("number", "integer", "bool", "string", "time", "3-vector", "quaternion",
           "empty list")
"""Kinds whose parts are not listed (a 3-vector's x, y, z are implied)."""


@dataclass
class FieldInfo:
    """One field path of a topic's messages: its kind and, for vectors, the largest norm."""

    path: str
    kind: str
    largest: float | None = None
    """Largest norm (3-vectors) or absolute value (numbers) in the decoded samples."""

    def to_json(self) -> dict[str, Any]:
        return {"path": self.path, "kind": self.kind, "largest": self.largest}


@dataclass
class TopicInfo:
    """One topic: its type, how many messages when, and what they hold."""

    topic: str
    type: str
    count: int = 0
    first_ns: int = 0
    last_ns: int = 0
    fields: list[FieldInfo] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)
    """Distinct string values of a one-string message (e.g. std_msgs/String), first seen."""
    json_keys: dict[str, list[str]] = field(default_factory=dict)
    """Keys of the JSON objects in those strings, with their distinct values."""
    frames: list[tuple[str, str]] = field(default_factory=list)
    """(parent, child) of a tf topic's transforms."""
    problem: str | None = None

    @property
    def rate_hz(self) -> float | None:
        span = (self.last_ns - self.first_ns) / 1e9
        return (self.count - 1) / span if self.count > 1 and span > 0 else None

    def to_json(self) -> dict[str, Any]:
        return {"topic": self.topic, "type": self.type, "count": self.count,
                "rate_hz": self.rate_hz, "first_ns": self.first_ns, "last_ns": self.last_ns,
                "fields": [f.to_json() for f in self.fields], "texts": self.texts,
                "json_keys": self.json_keys, "tf_links": [list(f) for f in self.frames],
                "problem": self.problem}


@dataclass
class Inspection:
    """What `inspect_recording` found in one recording."""

    path: Path
    storage: str
    topics: list[TopicInfo]
    metadata: dict[str, list[str]] = field(default_factory=dict)
    """Metadata records (MCAP, rosbag2 custom_data): name -> keys."""

    @property
    def first_ns(self) -> int | None:
        return min((t.first_ns for t in self.topics if t.count), default=None)

    @property
    def last_ns(self) -> int | None:
        return max((t.last_ns for t in self.topics if t.count), default=None)

    def topic(self, name: str) -> TopicInfo | None:
        return next((t for t in self.topics if t.topic == name), None)

    def to_json(self) -> dict[str, Any]:
        first, last = self.first_ns, self.last_ns
        return {"schema": "sbc.inspect/1", "path": str(self.path), "storage": self.storage,
                "first_ns": first, "last_ns": last,
                "duration_s": (last - first) / 1e9 if first is not None and last is not None
                else None,
                "messages": sum(t.count for t in self.topics),
                "metadata": self.metadata, "topics": [t.to_json() for t in self.topics]}


def _storage(path: Path) -> str:
    kind = recording_kind(path)
    if kind == "bag":
        files = {p.suffix.lower() for p in path.iterdir()}
        store = "MCAP" if ".mcap" in files else "SQLite3" if ".db3" in files else "compressed"
        return f"ROS 2 bag folder, {store} storage"
    return {"mcap": "MCAP file", "db3": "ROS 2 SQLite3 file (.db3)",
            "ros1": "ROS 1 bag"}.get(str(kind), "unknown")


def inspect_recording(path: str | Path, limits: Limits | None = None,
                      types: dict[str, str] | None = None) -> Inspection:
    """Survey one recording (module docstring).

    Raises:
        LogReadError: the recording cannot be opened (naming it and why).
    """
    p = Path(path)
    topics: dict[str, TopicInfo] = {}
    walkers: dict[str, _Walker] = {}
    with open_recording(p, limits, types) as rec:
        try:
            _survey(rec.survey(SAMPLES), topics, walkers)
        except LogReadError:
            raise
        except Exception as e:  # rosbags, apsw, zstd: a damaged recording found while reading
            raise LogReadError(p, f"damaged: reading its messages failed "
                                  f"({type(e).__name__}: {str(e)[:200]})") from None
        for name, typ in rec.topics.items():
            topics.setdefault(name, TopicInfo(name, typ)).type = typ
        metadata = {k: sorted(v) for k, v in rec.metadata.items()}
    for name, info in topics.items():
        if name in walkers:
            walkers[name].fill(info)
    return Inspection(p, _storage(p), sorted(topics.values(), key=lambda i: i.topic),
                      metadata)


def _survey(messages: Any, topics: dict[str, TopicInfo], walkers: dict[str, _Walker]) -> None:
    """Count every message per topic and walk the decoded ones."""
    for topic, t, obj in messages:
        info = topics.get(topic)
        if info is None:
            info = topics[topic] = TopicInfo(topic, "", first_ns=t, last_ns=t)
            walkers[topic] = _Walker()
        info.count += 1
        info.first_ns, info.last_ns = min(info.first_ns, t), max(info.last_ns, t)
        if isinstance(obj, LogReadError):
            info.problem = info.problem or obj.problem
        elif obj is not None:
            walkers[topic].add(obj)


class _Walker:
    """Field paths, kinds and magnitudes of a topic's decoded samples."""

    def __init__(self) -> None:
        self.kinds: dict[str, str] = {}
        self.largest: dict[str, float] = {}
        self.texts: list[str] = []
        self.json: dict[str, list[str]] = {}
        self.frames: list[tuple[str, str]] = []

    def add(self, obj: Any) -> None:
        self._walk(obj, "", 0)
        names = fields_of(obj) or []
        if names == ["data"] and isinstance(get_path(obj, ("data",)), str):
            self._text(str(get_path(obj, ("data",))))
        if "transforms" in names:
            for tr in get_path(obj, ("transforms",)):
                try:
                    link = (str(get_path(tr, ("header", "frame_id"))),
                            str(get_path(tr, ("child_frame_id",))))
                except (KeyError, AttributeError, TypeError):
                    continue
                if link not in self.frames:
                    self.frames.append(link)

    def _text(self, text: str) -> None:
        if len(self.texts) < _TEXTS and text not in self.texts:
            self.texts.append(text)
        try:
            doc = json.loads(text)
        except ValueError:
            return
        if isinstance(doc, dict):
            for k, v in doc.items():
                seen = self.json.setdefault(str(k), [])
                if len(seen) < _TEXTS and str(v) not in seen:
                    seen.append(str(v))

    def _walk(self, obj: Any, path: str, depth: int) -> None:
        kind = _kind(obj)
        if path:
            self.kinds.setdefault(path, kind)
        size = _size(obj, kind)
        if path and size is not None:
            self.largest[path] = max(self.largest.get(path, 0.0), size)
        if depth >= _DEPTH or kind in _LEAVES or kind.startswith("list of "):
            if kind == "list of messages" and len(obj):
                self._walk(obj[0], f"{path}[0]", depth + 1)
            return
        for name in fields_of(obj) or []:
            try:
                child = get_path(obj, (name,))
            except (KeyError, AttributeError, TypeError):
                continue
            self._walk(child, f"{path}.{name}" if path else name, depth + 1)

    def fill(self, info: TopicInfo) -> None:
        info.fields = [FieldInfo(p, k, self.largest.get(p)) for p, k in self.kinds.items()]
        info.texts, info.json_keys, info.frames = self.texts, self.json, self.frames


def _numbers(obj: Any, names: str) -> bool:
    try:
        return all(isinstance(get_path(obj, (n,)), (int, float))
                   and not isinstance(get_path(obj, (n,)), bool) for n in names)
    except (KeyError, AttributeError, TypeError):
        return False


def _kind(obj: Any) -> str:
    """What a value is, in the words of docs/mapping.md's field paths."""
    if isinstance(obj, bool):
        return "bool"
    if isinstance(obj, int):
        return "integer"
    if isinstance(obj, float):
        return "number"
    if isinstance(obj, str):
        return "string"
    if hasattr(obj, "dtype") or isinstance(obj, (list, tuple)):
        seq = list(obj)
        if all(isinstance(v, (int, float)) or hasattr(v, "dtype") for v in seq):
            return "list of numbers" if seq else "empty list"
        return "list of messages"
    names = set(fields_of(obj) or [])
    if names in ({"sec", "nanosec"}, {"sec", "nsec"}, {"seconds", "nanos"}):
        return "time"
    if names == {"x", "y", "z", "w"} and _numbers(obj, "xyzw"):
        return "quaternion"
    if names == {"x", "y", "z"} and _numbers(obj, "xyz"):
        return "3-vector"
    if {"position", "orientation"} <= names:
        return "pose"
    if {"translation", "rotation"} <= names:
        return "transform"
    if {"linear", "angular"} <= names:
        return "twist"
    return "message"


def _size(obj: Any, kind: str) -> float | None:
    if kind == "3-vector":
        return math.sqrt(sum(float(get_path(obj, (n,))) ** 2 for n in "xyz"))
    if kind in ("number", "integer"):
        return abs(float(obj))
    if kind == "list of numbers" and len(obj):
        return max(abs(float(v)) for v in obj)
    return None
