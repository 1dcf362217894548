"""Reading a foreign recording through a mapping: the control clock, zero-order hold, approaches.

`read_mapped` opens one recording (an MCAP file or a ROS bag of any kind,
`sbc_cli.recordings.bags.open_recording`, which also decodes the messages)
and `read_session` turns an opened one (`sbc_cli.recordings.foreign.Recording`)
into the same `Session` the sbc reader returns, so the metrics code is one. It
reads the messages in the recording's own order, sorts each quantity by time
and resamples every quantity onto the mapping's control clock by zero-order
hold (docs/mapping.md). The mapping format itself is
`sbc_cli.recordings.mapping`; this module computes no metrics and must not
import pandas or the CLI.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sbc_cli.logs.container import Limits
from sbc_cli.logs.reader import ApproachInfo, McapSource, Session, segment_steps
from sbc_cli.recordings.bags import open_recording
from sbc_cli.recordings.foreign import McapRecording, Recording
from sbc_cli.recordings.mapping import (
    MEASURE_NEEDS,
    QUANTITIES,
    ApproachSpec,
    Mapping,
    MetaSource,
    QuantitySpec,
    get_path,
    missing_field,
    path_text,
)
from sbc_cli.recordings.tf import TfCollector, TfError

__all__ = ["read_mapped", "read_session", "rotate"]

Array = NDArray[np.float64]

_MAX_UNMATCHED = 10_000
"""Approach-topic texts no rule matched, kept (with their times) to quote in warnings."""
_TEXT_CHARS = 80


def read_mapped(path: str | Path, mapping: Mapping, limits: Limits | None = None) -> Session:
    """Read one foreign recording (MCAP, ROS 2 bag folder, .db3, ROS 1 .bag) through a mapping.

    Raises:
        LogReadError: (a LogError) naming the file and the problem.
    """
    with open_recording(path, limits, mapping.types) as src:
        return read_session(mapping, src)


def read_session(mapping: Mapping, src: McapSource | Recording) -> Session:
    """Resample one opened foreign recording onto the control clock; see docs/mapping.md."""
    rec = McapRecording(src.path, [src]) if isinstance(src, McapSource) else src
    return _MappedReader(mapping, rec).run()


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
        self.unmatched: list[tuple[int, str]] = []
        """(time, text) of approach-topic messages no rule matched (the first ones)."""
        self.meta_topic: dict[str, str] = {}
        self.meta_time: dict[str, int] = {}
        self.meta_problem: dict[str, str] = {}
        self.warnings: list[str] = []
        self.listed: set[str] = set()
        self.tf: dict[tuple[str, ...], TfCollector] = {}

    # -- streaming
    def _handlers(self) -> dict[str, list[Callable[[Any, int], None]]]:
        h: dict[str, list[Callable[[Any, int], None]]] = {}
        for spec in self.mp.quantities.values():
            if spec.tf is not None:
                self._tf_handlers(spec, h)
            else:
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

    def _tf_handlers(self, spec: QuantitySpec,
                     h: dict[str, list[Callable[[Any, int], None]]]) -> None:
        """One collector per set of tf topics, fed once whatever quantities read it."""
        if spec.tf_topics in self.tf:
            return
        tf = self.tf[spec.tf_topics] = TfCollector()
        for topic in spec.tf_topics:
            static = len(spec.tf_topics) == 2 and topic == spec.tf_topics[-1]

            def on_tf(obj: Any, log_ns: int, topic: str = topic, static: bool = static) -> None:
                try:
                    tf.add(obj, log_ns, static)
                except (KeyError, AttributeError, IndexError, TypeError, ValueError) as e:
                    raise self.src.fail(f"topic {topic} ({spec.name}, tf): not a tf message "
                                        f"(transforms with header, child_frame_id and "
                                        f"transform) in {self._type(topic)} ({e})") from None
            h.setdefault(topic, []).append(on_tf)

    def _tf_samples(self, spec: QuantitySpec) -> tuple[list[int], list[Any]] | None:
        """A tf quantity's samples: the chain's pose (position, and the orientation when a
        tool offset needs it) per time; None when the tf topics gave nothing."""
        assert spec.tf is not None
        tf = self.tf[spec.tf_topics]
        if not tf.links:
            return None
        try:
            poses = tf.compose(spec.tf)
        except TfError as e:
            raise self.src.fail(f"{spec.name}: tf chain {' -> '.join(spec.tf)} on "
                                f"{', '.join(spec.tf_topics)}: {e}") from None
        vals = np.hstack([poses.position, poses.quaternion]) \
            if spec.tool_offset is not None else poses.position
        return poses.times.tolist(), list(vals)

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
                raise self.src.fail(self._field_problem(spec, obj, e)) from None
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
                                    f"{path_text(spec.field)} not found ({e})") from None
            self.n_event_messages += 1
            extra: dict[str, str] = {}
            if spec.json and isinstance(v, str):
                v = _json_object(v)
            if isinstance(v, dict):
                extra = {str(k): str(x) for k, x in v.items() if x is not None}
                text = extra.pop("event", "")
            else:
                text = str(v)
            got = spec.classify(text)
            if got is None:
                if len(self.unmatched) < _MAX_UNMATCHED:
                    self.unmatched.append((t, text[:_TEXT_CHARS]))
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
                raise self.src.fail(f"{where}: field {path_text(ms.field or ())} not "
                                    "found") from None
            if ms.json is None:
                self.meta_topic[key], self.meta_time[key] = str(raw), log_ns
                return
            try:
                doc = json.loads(str(raw))
            except ValueError:
                self.meta_problem[key] = f"{where}: field {path_text(ms.field or ())} is not " \
                                         f"JSON (e.g. {str(raw)[:40]!r})"
                return
            try:
                val = get_path(doc, ms.json)
            except (KeyError, AttributeError, IndexError, TypeError):
                keys = sorted(doc) if isinstance(doc, dict) else []
                self.meta_problem[key] = (f"{where}: the JSON has no key {path_text(ms.json)}"
                                          f"{_suggest(path_text(ms.json), keys)} (keys: "
                                          f"{', '.join(keys) or 'none'})")
                return
            if val is not None:
                self.meta_topic[key], self.meta_time[key] = str(val), log_ns
                self.meta_problem.pop(key, None)
        return on_meta

    def _field_problem(self, spec: QuantitySpec, obj: Any, e: Exception) -> str:
        """Why a quantity's fields cannot be read from a message, with the fields it has."""
        paths = [*spec.fields, *(p for p in (spec.orientation, spec.stamp) if p is not None)]
        where = next((w for w in (missing_field(obj, p) for p in paths) if w), "")
        what = "number" if spec.kind == "scalar" else "3-vector"
        head = (f"topic {spec.topic} ({spec.name}): field "
                f"{' / '.join(path_text(f) for f in spec.fields)} of {self._type(spec.topic)}")
        if where:
            return f"{head} not found: {where}"
        return f"{head} is not a {what} ({type(e).__name__}: {e})"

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
        spec = self.mp.quantities.get(name)
        if s is not None and spec is not None and spec.tf is not None:
            got = self._tf_samples(spec)
            if got is not None:
                s.times, s.values = got
        if s is None or spec is None or not s.times:
            return None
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
        if topic not in self.src.topics:
            return f"missing topic {topic} ({what}){_suggest(topic, list(self.src.topics))}"
        return f"no messages on topic {topic} ({what})"

    def _listing(self, topic: str) -> str:
        """For a topic not in the recording: "; the recording's topics, closest first: ..."."""
        topics = self.src.topics
        if topic in topics or topic in self.listed:
            return ""
        self.listed.add(topic)  # once per topic and file
        return f"; the recording's topics, closest first: " \
               f"{_closest_topics(topic, topics) if topics else 'none'}"

    def _missing(self, name: str) -> str:
        spec = self.mp.quantities.get(name)
        if spec is None:
            return f"{name} is not in the mapping"
        if spec.tf is not None:
            return "; ".join(self._absent(t, f"{name}: tf {' -> '.join(spec.tf)}")
                             for t in spec.tf_topics)
        return self._absent(spec.topic, name)

    def _ticks(self, arrays: dict[str, tuple[NDArray[np.int64], Array]]) -> NDArray[np.int64]:
        ck = self.mp.clock
        if ck.topic is not None:
            if not self.clock:
                raise self.src.fail(self._absent(ck.topic, "the control clock")
                                    + self._listing(ck.topic))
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
                topic = self.mp.quantities[name].topic
                raise self.src.fail(self._missing(name) + "; it cannot be derived"
                                    + self._listing(topic))
            elif name in self.mp.quantities:
                self.warnings.append(self._missing(name) + ": " + _affects(name)
                                     + self._listing(self.mp.quantities[name].topic))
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

    def _recording(self) -> str:
        """The tip's samples as recorded (before units, frames and tool offset): their count,
        time span and a digest, the same under any mapping that reads the tip alike."""
        s = self.samples["tip"]
        times = np.asarray(s.times, dtype=np.int64)
        xyz = np.asarray([v[:3] for v in s.values], dtype=np.float64)
        digest = hashlib.sha256(times.tobytes() + xyz.tobytes()).hexdigest()[:16]
        return (f"tip {times.size} samples, {times.min() / 1e9:.3f}-{times.max() / 1e9:.3f} s, "
                f"sha256 {digest}")

    def run(self) -> Session:
        self._stream()
        arrays = self._gather()
        recording = self._recording()
        nominal = self._array("nominal_target")
        ticks, held = self._hold(arrays)
        n = ticks.shape[0]
        if nominal is not None:
            idx = np.searchsorted(nominal[0], ticks, side="right") - 1
            nom = np.where((idx >= 0)[:, None], nominal[1][np.maximum(idx, 0)], np.nan)
        else:
            nom = np.full((n, 3), np.nan)
        segment, approaches = self._segments(ticks)
        if not approaches:
            self._fallback(held["true_target"])
        m, derived, why_m = self._command(ticks, held, segment, bool(approaches))
        nan3 = np.full((n, 3), np.nan)
        ap = self.mp.approach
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
            recording=recording,
        )

    def _examples(self, lo: int = -1, hi: int = np.iinfo(np.int64).max) -> str:
        """Up to three distinct unmatched texts seen in [lo, hi), quoted."""
        seen: list[str] = []
        for t, text in self.unmatched:
            if lo <= t < hi and text not in seen:
                seen.append(text)
                if len(seen) == 3:
                    break
        return ", ".join(repr(u) for u in seen)

    def _no_events(self) -> str | None:
        """Why the approach events gave no approach (None when they did, or there is no
        [approach] table)."""
        ap = self.mp.approach
        if ap is None:
            return None
        if not self.n_event_messages:
            return self._absent(ap.topic, "approach events") + self._listing(ap.topic)
        if any(kind == "start" for _, kind, _ in self.events):
            return None
        only = " (only end events did)" if self.events else ""
        seen = self._examples() or "none unmatched"
        return (f"none of the {self.n_event_messages} message(s) on {ap.topic} matched the "
                f"{ap.rule('start')}{only}; e.g. {seen}")

    def _fallback(self, true: Array) -> None:
        """Say that approaches come from the true target, and when that gives one approach
        for the whole recording (a typo must not pass as "success 1/1")."""
        why = self._no_events()
        n = int(segment_steps(np.zeros(0, dtype=np.int64), true, False,
                              self.mp.target_change_tol).max(initial=-1)) + 1
        one = (f"the true target never moves by more than {self.mp.target_change_tol:g} m, so "
               "the whole recording is measured as one approach")
        if why is not None:
            self.warnings.append(f"{why}; approaches are segmented on changes of the true "
                                 f"target: " + (one if n == 1 else f"{n} approaches"))
        elif n == 1:
            self.warnings.append("no [approach] events in the mapping and " + one)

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
                if infos and ends[-1] == never:
                    ends[-1] = t  # ticks up to the next start are its, but it is not measured
                    infos[-1] = self._unended(infos[-1], starts[-1], t)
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
        if ends[-1] == never:
            infos[-1] = self._unended(infos[-1], starts[-1], None)
        self._warn_unended(infos, starts, int(ticks[0]))
        s = np.searchsorted(np.asarray(starts, dtype=np.int64), ticks, side="right") - 1
        e = np.asarray(ends, dtype=np.int64)
        inside = (s >= 0) & (ticks <= e[np.maximum(s, 0)])
        segment[inside] = s[inside]
        return segment, infos

    def _unended(self, info: ApproachInfo, start: int, next_start: int | None
                 ) -> ApproachInfo:
        """An approach no end event closed: marked incomplete (never measured as if it ended)."""
        ap = self.mp.approach
        assert ap is not None
        until = "before the next start" if next_start is not None else \
            "before the recording ends"
        texts = self._examples(start, next_start if next_start is not None
                               else np.iinfo(np.int64).max)
        why = (f"no end event matched the {ap.rule('end')} {until}"
               + (f" (unmatched: {texts})" if texts else ""))
        return dataclasses.replace(info, incomplete=why)

    def _warn_unended(self, infos: list[ApproachInfo], starts: list[int], t0: int) -> None:
        """One warning per approach without an end, or one for all when no end matched."""
        ap = self.mp.approach
        assert ap is not None
        open_ = [a for a in infos if a.incomplete is not None]
        if not open_:
            return
        if not any(kind == "end" for _, kind, _ in self.events):
            self.warnings.append(
                f"none of the {self.n_event_messages} message(s) on {ap.topic} matched the "
                f"{ap.rule('end')} (e.g. {self._examples() or 'none unmatched'}): approach(es) "
                f"{', '.join(str(a.index) for a in open_)} have no end; they are marked "
                "incomplete and not measured")
            return
        for a in open_:
            bolt = f" (bolt {a.bolt})" if a.bolt is not None else ""
            at = (starts[a.index] - t0) / 1e9
            self.warnings.append(f"approach {a.index}{bolt}, started at {at:.2f} s: "
                                 f"{a.incomplete}; it is marked incomplete and not measured")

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
                                     + self._absent(str(ms.topic), f"metadata {key}")
                                     + self._listing(str(ms.topic)))
        return out


_LISTED = 12
"""Most topics a hint lists; the rest are counted."""


def _closest_topics(topic: str, topics: dict[str, str]) -> str:
    """The recording's topics with their types, the closest to `topic` first."""
    order = sorted(topics, key=lambda t: (-difflib.SequenceMatcher(None, topic, t).ratio(), t))
    shown = [f"{t} ({topics[t]})" for t in order[:_LISTED]]
    more = f", ... ({len(order) - _LISTED} more)" if len(order) > _LISTED else ""
    return ", ".join(shown) + more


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


def _json_object(text: str) -> Any:
    """JSON text of an event object as a dict; any other text stays as it is."""
    try:
        doc = json.loads(text)
    except ValueError:
        return text
    return doc if isinstance(doc, dict) else text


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
