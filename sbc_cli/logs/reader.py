"""Reading sbc's own MCAP logs (docs/log-format.md) into per-step numpy arrays.

`read_session(path)` streams one file, decodes each JSON message once and
fills flat buffers; the arrays are built once at the end. `open_mcap` is the
shared entry point for every MCAP file, sbc's or foreign: after the bounded
walk of `sbc_cli.logs.container` it reads through mcap's indexed reader
where the summary is complete and through mcap's stream reader otherwise
(`StreamedReader`), chunk CRCs checked in both, and turns every way a file
can be broken (not MCAP, truncated, out of order, CRC failure, corrupt
chunk, bad JSON) into a `LogReadError` naming the file. This module owns the
`Session` type and the reading of the sbc format; it computes no metrics and
must not import pandas, the simulator or the CLI.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.decoder import DecoderFactory
from mcap.exceptions import McapError
from mcap.reader import McapReader, SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader
from numpy.typing import NDArray

from sbc_cli.errors import LogError
from sbc_cli.logs.container import MCAP_MAGIC, ContainerError, ContainerInfo, Limits, scan
from sbc_cli.logs.schema import (
    APPROACH_TOPIC,
    FORMAT_NAME,
    FORMAT_VERSION,
    SESSION_METADATA,
    STEP_TOPIC,
)
from sbc_cli.logs.validate import bad_step_bytes, event_problem, step_array_problem

__all__ = [
    "ApproachInfo",
    "LogReadError",
    "McapSource",
    "Session",
    "StreamedReader",
    "open_mcap",
    "read_session",
    "read_sbc_session",
    "segment_steps",
    "MCAP_MAGIC",
]

Array = NDArray[np.float64]


class LogReadError(LogError):
    """A log that cannot be used; `problem` is the message without the file name."""

    def __init__(self, path: Path | str, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)
        self.problem = problem

    def __reduce__(self) -> tuple[type, tuple[Path, str]]:  # crosses process boundaries
        return type(self), (self.path, self.problem)


@dataclass(frozen=True)
class ApproachInfo:
    """One approach as its start/end events describe it."""

    index: int
    bolt: int | None = None
    outcome: str | None = None
    duration: float | None = None
    summary: dict[str, Any] | None = None  # the measures of an approach logged without steps
    incomplete: str | None = None
    """Why the approach has no end that a rule matched (mapped recordings); it is then
    not measured."""


@dataclass
class Session:
    """One log as per-step arrays in the robot base frame (m, m/s).

    `segment[i]` is the position in `approaches` of the approach that step i
    belongs to according to the approach events, or -1 when the step lies
    outside every approach; it is all -1 and `approaches` is empty when the
    log has no approach events (the metrics then segment on changes of the
    true target). `t` is seconds on the log's clock; only differences within
    an approach are used.
    """

    path: Path
    metadata: dict[str, str]
    t: Array
    tip: Array
    x: Array
    y: Array
    m: Array
    alpha: Array
    true: Array
    nominal: Array
    true_id: Array
    segment: NDArray[np.int64]
    approaches: list[ApproachInfo] = field(default_factory=list)
    derived: tuple[str, ...] = ()
    target_change_tol: float = 0.0
    unsupported: dict[str, str] = field(default_factory=dict)
    """measure -> why this log cannot give it (its values are NaN); see docs/mapping.md."""
    warnings: list[str] = field(default_factory=list)
    """Problems that did not stop the reading (a missing optional topic, a typo), one line each."""
    event_outcome: bool = False
    """Success from the approach end events' outcome instead of the tip (mappings only)."""
    event_time: bool = False
    """Completion time from the approach events (`ApproachInfo.duration`) instead of the tip."""
    success_outcomes: tuple[str, ...] = ("success",)
    """Event outcomes that count as success when `event_outcome` (lower case)."""
    nominal_id: Array | None = None
    """Per step, the bolt the robot believes in (sbc logs; -1 where a step does not say);
    None when the format has no such field."""
    recording: str = ""
    """What the recording holds, independent of the mapping that read it (mapped logs): the
    tip's samples as recorded, counted, spanned and digested; two files with the same one
    are the same trial."""

    @property
    def n_steps(self) -> int:
        """Number of control steps."""
        return int(self.t.shape[0])

    @property
    def has_events(self) -> bool:
        """True when the log carried approach events."""
        return bool(self.approaches)


@dataclass
class McapSource:
    """An MCAP file opened for reading, with its metadata records and topics."""

    path: Path
    reader: McapReader | StreamedReader
    metadata: dict[str, dict[str, str]]
    topics: dict[str, str]
    """topic -> schema name. Complete before reading when `container.indexed`; a streamed
    read adds the channels it meets inside chunks as it goes."""
    container: ContainerInfo = field(default_factory=ContainerInfo)
    """What the bounded walk over the records found (metadata records, CRCs, the read)."""

    def fail(self, problem: str) -> LogReadError:
        """A LogReadError for this file."""
        return LogReadError(self.path, problem)


@contextmanager
def open_mcap(path: str | Path, decoder_factories: Iterable[DecoderFactory] = (),
              limits: Limits | None = None) -> Iterator[McapSource]:
    """Open an MCAP file after a bounded walk over its records; any failure is a LogReadError.

    The walk (`sbc_cli.logs.container.scan`) checks record lengths, chunk
    sizes, the record order, the indexes, the data-section and summary CRCs
    and collects the metadata records. The messages are then read by mcap's
    indexed reader where the walk found the summary complete, else by mcap's
    stream reader front to back (`StreamedReader`), with chunk CRCs on in
    both. Errors raised inside the `with` block (reading messages, decoding)
    are translated as well, so callers iterate without their own try/except.
    """
    p = Path(path)
    lim = limits or Limits()
    try:
        with open(p, "rb") as f:
            info = scan(p, f, lim)
            topics = dict(info.topics)
            reader: McapReader | StreamedReader
            if info.indexed:
                # every chunk index points at a chunk the walk bounded (container.py)
                reader = SeekingReader(f, validate_crcs=True, decoder_factories=decoder_factories,
                                       record_size_limit=lim.max_record_bytes)
            else:
                reader = StreamedReader(f, topics, lim.max_record_bytes)
            if len(info.metadata.get(SESSION_METADATA, ())) > 1:
                raise LogReadError(p, f"two '{SESSION_METADATA}' metadata records (a file "
                                      "holds one session)")
            metadata = {name: recs[-1] for name, recs in info.metadata.items()}
            yield McapSource(p, reader, metadata, topics, info)
    except LogError:
        raise
    except ContainerError as e:
        raise LogReadError(p, str(e)) from None
    except RecursionError:
        raise LogReadError(p, "a message is nested too deeply") from None
    except MemoryError:
        raise LogReadError(p, "too large to read into memory") from None
    except FileNotFoundError:
        raise LogReadError(p, "no such file") from None
    except IsADirectoryError:
        raise LogReadError(p, "is a directory") from None
    except PermissionError:
        raise LogReadError(p, "permission denied") from None
    except CRCValidationError as e:
        raise LogReadError(p, f"CRC check failed ({e})") from None
    except json.JSONDecodeError as e:
        raise LogReadError(p, f"message is not valid JSON ({e})") from None
    except (McapError, struct.error, EOFError, OSError, ValueError, KeyError, OverflowError,
            IndexError, TypeError, AttributeError, UnicodeDecodeError) as e:
        # zstandard.ZstdError is a subclass of Exception only; caught below.
        raise LogReadError(p, f"corrupt MCAP data ({type(e).__name__}: {e})") from None
    except Exception as e:
        if type(e).__module__.startswith(("zstandard", "lz4")):
            raise LogReadError(p, f"corrupt chunk, decompression failed ({e})") from None
        raise


class StreamedReader:
    """mcap's stream reader over the whole file, front to back, once per query.

    Used where the summary cannot serve an indexed read (no summary, no chunk
    indexes, channels or schemas not repeated in it, messages outside chunks):
    schemas and channels are taken where they occur, in the data section or
    inside chunks. A channel naming a schema that no earlier record defines,
    or a message on a channel no earlier record defines, is refused with the
    topic or channel named. Messages come in file order.
    """

    def __init__(self, stream: IO[bytes], topics: dict[str, str], record_limit: int):
        self._file, self._topics, self._limit = stream, topics, record_limit

    def iter_messages(self, topics: Iterable[str] | None = None,
                      log_time_order: bool = False) -> Iterator[tuple[Any, Channel, Message]]:
        """(schema or None, channel, message) of every message on `topics` (None: all)."""
        del log_time_order  # file order; callers that need time order sort their samples
        wanted = set(topics) if topics is not None else None
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        self._file.seek(0)
        for record in StreamReader(self._file, validate_crcs=True,
                                   record_size_limit=self._limit).records:
            if isinstance(record, Message):
                ch = channels.get(record.channel_id)
                if ch is None:
                    raise ContainerError(f"a message on channel id {record.channel_id}, which "
                                         "no earlier channel record defines (corrupt file)")
                if wanted is None or ch.topic in wanted:
                    yield (schemas[ch.schema_id] if ch.schema_id else None), ch, record
            elif isinstance(record, Channel):
                if record.schema_id and record.schema_id not in schemas:
                    raise ContainerError(
                        f"topic {record.topic}: its channel refers to schema id "
                        f"{record.schema_id}, which the file does not define (corrupt or "
                        "hand-edited file)")
                channels[record.id] = record
                self._topics.setdefault(
                    record.topic, schemas[record.schema_id].name if record.schema_id else "")
            elif isinstance(record, Schema):
                schemas[record.id] = record


# Field order of the flat per-step row; vectors are (x, y, z).
_STEP_COLUMNS = (
    "t", "alpha", "true_id", "nominal_id",
    "tip.x", "tip.y", "tip.z", "x.x", "x.y", "x.z", "y.x", "y.y", "y.z",
    "m.x", "m.y", "m.z", "true.x", "true.y", "true.z",
    "nominal.x", "nominal.y", "nominal.z",
)


def _check_session_record(src: McapSource) -> dict[str, str]:
    meta = src.metadata.get(SESSION_METADATA)
    if meta is None:
        raise src.fail(f"not an sbc log (no '{SESSION_METADATA}' metadata record); "
                       "use a mapping file (--mapping) for other MCAP files")
    if meta.get("format") != FORMAT_NAME:
        raise src.fail(f"metadata format is {meta.get('format')!r}, expected {FORMAT_NAME!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise src.fail(f"unsupported sbc log format version {meta.get('format_version')!r} "
                       f"(this reader knows {FORMAT_VERSION!r})")
    if src.container.library.startswith("sbc ") and not src.container.data_crc:
        raise src.fail("written by sbc but without its data-section CRC (the file was "
                       "changed after it was written)")
    if src.container.indexed and STEP_TOPIC not in src.topics:
        raise src.fail(f"missing topic {STEP_TOPIC}")
    return meta


def read_sbc_session(src: McapSource, alpha_tol: float = 1e-6,
                     max_steps: int = 2_000_000) -> Session:
    """Read an opened sbc log (`sbc.session` metadata, `/sbc/step`, `/sbc/approach`).

    Every value is checked (`sbc_cli.logs.validate`); the first problem is raised.
    A log of more than `max_steps` steps is refused while it is read.
    """
    meta = _check_session_record(src)
    rows: list[tuple[Any, ...]] = []
    segment: list[int] = []
    approaches: list[ApproachInfo] = []
    seen: set[int] = set()
    current = -1
    loads = json.loads
    append_row = rows.append
    append_seg = segment.append
    d: Any = None
    topic = STEP_TOPIC
    try:
        # Write order is the format's order (start event, steps, end event) and is the
        # log-time order of sbc's writer; it spares mcap's log-time heap (~30 % of the time).
        for _schema, channel, message in src.reader.iter_messages(
                topics=[STEP_TOPIC, APPROACH_TOPIC], log_time_order=False):
            topic = channel.topic
            d = None
            if topic == STEP_TOPIC:
                why = bad_step_bytes(message.data)
                if why is not None:
                    raise src.fail(f"{STEP_TOPIC} record {len(rows)}: {why}")
                if len(rows) >= max_steps:
                    raise src.fail(f"more than {max_steps} steps (inputs.max_steps)")
                d = loads(message.data)
                tip, x, y, m, tr, nom = d["tip"], d["x"], d["y"], d["m"], d["true"], d["nominal"]
                if current >= 0 and d.get("approach", approaches[current].index) \
                        != approaches[current].index:
                    raise src.fail(f"{STEP_TOPIC} record {len(rows)} says approach "
                                   f"{str(d.get('approach'))[:20]} inside approach "
                                   f"{approaches[current].index}")
                append_row((
                    d["t"], d["alpha"], d["true_id"], d.get("nominal_id", -1),
                    tip["x"], tip["y"], tip["z"], x["x"], x["y"], x["z"],
                    y["x"], y["y"], y["z"], m["x"], m["y"], m["z"],
                    tr["x"], tr["y"], tr["z"], nom["x"], nom["y"], nom["z"],
                ))
                append_seg(current)
            else:
                d = loads(message.data)
                current = _approach_event(src, d, approaches, current, seen)
    except (KeyError, TypeError, AttributeError) as e:
        raise src.fail(_diagnose(topic, d, e)) from None
    if current >= 0:
        raise src.fail(f"approach {approaches[current].index} starts but never ends (a "
                       "truncated or damaged log)")
    counts = np.bincount(np.asarray([k for k in segment if k >= 0], dtype=np.int64),
                         minlength=len(approaches))
    for k, a in enumerate(approaches):
        if counts[k] == 0 and a.summary is None:
            raise src.fail(f"{APPROACH_TOPIC}: approach {a.index} has neither steps nor a "
                           "summary of its measures")
    if not rows and not (approaches and all(a.summary for a in approaches)):
        raise src.fail(f"no messages on {STEP_TOPIC}")
    arr = _step_array(src, rows, np.asarray(segment, dtype=np.int64), alpha_tol)
    del rows
    return Session(
        path=src.path, metadata=meta,
        t=arr[:, 0], alpha=arr[:, 1], true_id=arr[:, 2], nominal_id=arr[:, 3],
        tip=arr[:, 4:7], x=arr[:, 7:10], y=arr[:, 10:13], m=arr[:, 13:16],
        true=arr[:, 16:19], nominal=arr[:, 19:22],
        segment=np.asarray(segment, dtype=np.int64), approaches=approaches,
    )


def _step_array(src: McapSource, rows: list[tuple[Any, ...]], segment: NDArray[np.int64],
                alpha_tol: float) -> Array:
    """The rows as one float array, every value finite and in range."""
    try:
        # a log whose approaches all carry summaries (--keep-steps) may have no steps
        arr = np.array(rows, dtype=np.float64).reshape(len(rows), len(_STEP_COLUMNS))
    except (TypeError, ValueError, OverflowError) as e:
        raise src.fail(f"non-numeric value in a {STEP_TOPIC} message ({e})") from None
    bad = ~np.isfinite(arr)
    if bad.any():
        i, j = (int(v[0]) for v in np.nonzero(bad))
        raise src.fail(f"{STEP_TOPIC} record {i}: field '{_STEP_COLUMNS[j]}' is "
                       f"{arr[i, j]!r}, not a finite number; {int(bad.sum())} such value(s)")
    why = step_array_problem(arr[:, 0], arr[:, 1], segment, alpha_tol,
                             {"true_id": arr[:, 2], "nominal_id": arr[:, 3]})
    if why is not None:
        raise src.fail(f"{STEP_TOPIC} {why}")
    return arr


def _approach_event(src: McapSource, d: Any, approaches: list[ApproachInfo],
                    current: int, seen: set[int]) -> int:
    why = event_problem(d)
    if why is not None:
        raise src.fail(f"{APPROACH_TOPIC} record {len(approaches)}: {why}")
    index = d["approach"]
    if d["event"] == "start":
        if current >= 0:
            raise src.fail(f"{APPROACH_TOPIC}: approach {index} starts before approach "
                           f"{approaches[current].index} ended")
        if index in seen:
            raise src.fail(f"{APPROACH_TOPIC}: approach {index} starts twice")
        seen.add(index)
        approaches.append(ApproachInfo(index=index, bolt=d.get("bolt")))
        return len(approaches) - 1
    if current < 0 or approaches[current].index != index:
        raise src.fail(f"{APPROACH_TOPIC}: end of approach {index} without its start")
    duration = d.get("duration")
    approaches[current] = ApproachInfo(
        index=index, bolt=approaches[current].bolt, outcome=d.get("outcome"),
        duration=float(duration) if duration is not None else None,
        summary=d.get("summary"))
    return -1


def _diagnose(topic: str, d: Any, e: Exception) -> str:
    """Name the first missing or malformed field of a message that failed to unpack."""
    if not isinstance(d, dict):
        return f"{topic} message is not a JSON object"
    wanted = (("tip", "x", "y", "m", "true", "nominal", "t", "alpha", "true_id")
              if topic == STEP_TOPIC else ("approach", "event"))
    for name in wanted:
        if name not in d:
            return f"missing field '{name}' in {topic} message"
        v = d[name]
        if name in ("tip", "x", "y", "m", "true", "nominal"):
            if not isinstance(v, dict):
                return f"field '{name}' of {topic} is not an {{x, y, z}} object"
            for c in "xyz":
                if c not in v:
                    return f"missing field '{name}.{c}' in {topic} message"
    return f"malformed {topic} message ({type(e).__name__}: {e})"


def read_session(path: str | Path, alpha_tol: float = 1e-6,
                 limits: Limits | None = None, max_steps: int = 2_000_000) -> Session:
    """Read one sbc log file, every value checked.

    Raises:
        LogReadError: (a LogError) naming the file and the problem.
    """
    with open_mcap(path, limits=limits) as src:
        return read_sbc_session(src, alpha_tol, max_steps)


def segment_steps(segment: NDArray[np.int64], true: Array, has_events: bool,
                  tol: float) -> NDArray[np.int64]:
    """Per-step approach number (0, 1, ...; -1 outside every approach).

    With approach events this is `segment` itself. Without them a new
    approach starts wherever the true target moves by more than `tol` (m)
    from one step to the next, so two consecutive approaches to the same
    target cannot be told apart.
    """
    if has_events:
        return segment
    n = true.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    jump = np.sqrt(np.sum(np.diff(true, axis=0) ** 2, axis=1)) > tol
    return np.concatenate(([0], np.cumsum(jump))).astype(np.int64)

