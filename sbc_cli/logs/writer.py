"""Writing sbc's MCAP logs atomically (docs/log-format.md).

`SessionLogWriter` writes one trial (one policy, one condition, one set,
six approaches) through sbc's one atomic writer
(`sbc_cli.files.atomic.AtomicFile`): a temporary file beside the destination,
renamed into place only when the file is complete, so an interrupted sweep never
leaves a half-written log under a final name. This module knows the format
constants (`sbc_cli.logs.schema`) and mcap's writer, nothing about the
simulator; the optional Foxglove 3D channels are built by
`sbc_cli.logs.foxglove` and only placed in the file here.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType

from sbc_cli import __version__
from sbc_cli.files.atomic import AtomicFile
from sbc_cli.logs.foxglove import ARM_TOPIC, SCENE_TOPIC, TF_TOPIC, FoxgloveScene, McapChannels
from sbc_cli.logs.mcap_adapter import MESSAGE_HEAD, ChunkWriter, append_records
from sbc_cli.logs.schema import (
    APPROACH_SCHEMA,
    APPROACH_TOPIC,
    FORMAT_NAME,
    FORMAT_VERSION,
    SESSION_METADATA,
    STEP_SCHEMA,
    STEP_TOPIC,
    schema_bytes,
)

__all__ = ["SessionLogWriter", "StagedSteps", "session_metadata", "vec"]


def vec(v: Any) -> dict[str, float]:
    """A 3-vector as the format's {x, y, z} object."""
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def session_metadata(metadata: dict[str, Any]) -> dict[str, str]:
    """The `sbc.session` record as written: the format keys, then every value as a string."""
    meta = {"format": FORMAT_NAME, "format_version": FORMAT_VERSION, "tool_version": __version__,
            **metadata}
    return {k: _text(v) for k, v in meta.items()}


class SessionLogWriter:
    """One MCAP file of one trial, written atomically.

    Args:
        path: final file name; written as a hidden temporary file first.
        metadata: the `sbc.session` record (values are converted to strings).
        foxglove: the scene's Foxglove messages; when given, the file also carries
            `/tf`, `/sbc/arm` (written once, at log time 0) and `/sbc/scene`.
    """

    def __init__(self, path: str | Path, metadata: dict[str, Any],
                 foxglove: FoxgloveScene | None = None):
        self.path = Path(path)
        self._file = AtomicFile(self.path, "wb")
        self._stream = _Hashed(self._file.stream)
        self._writer = ChunkWriter(self._stream, compression=CompressionType.ZSTD,
                                   enable_data_crcs=True)
        self._writer.start(profile="", library=f"sbc {__version__}")
        self._writer.add_metadata(SESSION_METADATA, session_metadata(metadata))
        self._step = self._channel(STEP_TOPIC, STEP_SCHEMA)
        self._approach = self._channel(APPROACH_TOPIC, APPROACH_SCHEMA)
        self.foxglove = foxglove
        self._seq = 0
        self._closed = False
        self._fox: McapChannels | None = None
        if foxglove is not None:
            self._fox = McapChannels(self._writer, (TF_TOPIC, ARM_TOPIC, SCENE_TOPIC))
            self._fox_write(ARM_TOPIC, 0, foxglove.arm(0))

    def _channel(self, topic: str, schema: dict[str, Any]) -> int:
        data = _SCHEMAS.get(schema["title"])
        if data is None:  # the schemas are constants: encoded once per process
            data = _SCHEMAS[schema["title"]] = schema_bytes(schema)
        sid = self._writer.register_schema(name=schema["title"], encoding="jsonschema", data=data)
        return self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)

    def _add(self, channel: int, log_ns: int, message: dict[str, Any]) -> None:
        data = json.dumps(message, separators=(",", ":")).encode()
        self._writer.add_message(channel, log_time=log_ns, data=data, publish_time=log_ns,
                                 sequence=self._seq)
        self._seq += 1

    def step(self, log_ns: int, record: dict[str, Any]) -> None:
        """Add one `/sbc/step` message (see STEP_SCHEMA for the fields)."""
        self._add(self._step, log_ns, record)

    def write_step(self, log_ns: int, approach: int, t: float, tip: Any, x: Any, y: Any, m: Any,
                   alpha: float, conf_in: float, conf_au: float, nominal_id: int, nominal: Any,
                   true_id: int, true: Any) -> None:
        """Add one `/sbc/step` message from raw values (the simulator's hot path).

        Produces exactly the bytes `step()` would for the same record, with
        a format string instead of json.dumps on nested dicts (5x faster).
        """
        data = _STEP_FORMAT % (approach, float(t), *_f3(tip), *_f3(x), *_f3(y), *_f3(m),
                               float(alpha), float(conf_in), float(conf_au), nominal_id,
                               *_f3(nominal), true_id, *_f3(true))
        self._writer.add_message(self._step, log_time=log_ns, data=data.encode(),
                                 publish_time=log_ns, sequence=self._seq)
        self._seq += 1

    def write_steps(self, log_ns: Sequence[int] | np.ndarray, approach: int,
                    columns: Sequence[Any]) -> None:
        """Add one `/sbc/step` message per row of the step columns of one approach.

        `columns` are, in the record's field order: t (n,), tip, x, y, m (n, 3),
        alpha, conf_in, conf_au (n,), nominal_id (n,) ints, nominal (n, 3),
        true_id (n,) ints, true (n, 3). The file's bytes equal those of
        `write_step` called row by row (a test).
        """
        t, tip, x, y, m, alpha, ci, ca, nid, nominal, tid, true = (np.asarray(c) for c in columns)
        n = len(t)
        moving = np.empty((n, _MOVING))
        moving[:, 0], moving[:, 13], moving[:, 14], moving[:, 15] = t, alpha, ci, ca
        for k, v in enumerate((tip, x, y, m)):
            moving[:, 1 + 3 * k:4 + 3 * k] = v
        ids = np.empty((n, 2), dtype=np.int64)
        ids[:, 0], ids[:, 1] = nid, tid
        self.write_step_rows(log_ns, approach, moving, np.concatenate([nominal, true], axis=1),
                             ids)

    def write_step_rows(self, log_ns: Sequence[int] | np.ndarray, approach: int,
                        moving: np.ndarray, targets: np.ndarray, ids: np.ndarray) -> None:
        """`write_steps` of an approach's rows as three blocks (the simulator's hot path).

        `moving` (n, 16): t, tip, x, y, m, alpha, conf_in, conf_au; `targets`
        (n, 6): nominal, true; `ids` (n, 2): nominal_id, true_id. The message
        records are laid out in one compiled call (`_step_messages`) and go
        straight into the open chunk (`_append_messages`).
        """
        stamps = np.asarray(log_ns, dtype=np.int64).reshape(-1)
        if len(stamps) != len(moving):
            raise ValueError(f"{len(stamps)} log times for {len(moving)} step rows")
        rows = np.full(len(moving), approach, dtype=np.int64)
        buf, ends = _step_messages(rows, moving, targets, ids, stamps, self._step, self._seq)
        self._add_records(stamps, buf, ends)

    def stage_steps(self, approach: np.ndarray, log_ns: np.ndarray, moving: np.ndarray,
                    targets: np.ndarray, ids: np.ndarray) -> StagedSteps:
        """The step records of several approaches laid out at once, to add with `write_staged`.

        `approach` (n,) is each row's approach index (each approach's rows
        contiguous, in step order); the blocks are those of `write_step_rows`.
        One orjson and one compiled call for a whole trial instead of one per
        approach; the records' sequence numbers are set when they are added.
        """
        approach = np.asarray(approach, dtype=np.int64)
        stamps = np.asarray(log_ns, dtype=np.int64).reshape(-1)
        if not len(stamps) == len(moving) == len(approach):
            raise ValueError(f"{len(stamps)} log times for {len(moving)} step rows")
        buf, ends = _step_messages(approach, moving, targets, ids, stamps, self._step, 0,
                                   own=True)
        firsts = np.flatnonzero(np.diff(approach, prepend=-1) != 0)
        lasts = [*firsts[1:].tolist(), len(approach)]
        spans = {int(approach[a]): (int(a), b) for a, b in zip(firsts.tolist(), lasts,
                                                                strict=True)}
        return StagedSteps(buf, ends, stamps, spans)

    def write_staged(self, staged: StagedSteps, approach: int) -> None:
        """Add the staged step records of one approach, as `write_step_rows` would."""
        buf, ends = staged.records(approach, self._seq)
        self._add_records(staged.stamps[slice(*staged.spans[approach])], buf, ends)

    def write_approaches(self, approaches: Sequence[tuple[int, dict[str, Any], int,
                                                          dict[str, Any]]],
                         staged: StagedSteps | None = None) -> None:
        """Add each approach's start event, its staged steps (if any) and its end event.

        `approaches` are (start log time, start event, end log time, end
        event), their index the approach's. The same messages as
        `approach_event`, `write_staged`, `approach_event` per approach, in
        that order, added to the chunk as one block.
        """
        parts: list[Any] = []
        stamps: list[Any] = []
        channels: list[Any] = []
        sizes: list[Any] = []
        seq = self._seq
        for k, (start_ns, start, end_ns, end) in enumerate(approaches):
            parts.append(self._event_record(start_ns, start, seq))
            stamps.append([start_ns])
            channels.append([self._approach])
            sizes.append([len(parts[-1])])
            seq += 1
            if staged is not None and k in staged.spans:
                buf, ends = staged.records(k, seq)
                parts.append(buf)
                stamps.append(staged.stamps[slice(*staged.spans[k])])
                channels.append(np.full(len(ends), self._step))
                sizes.append(np.diff(ends, prepend=0))
                seq += len(ends)
            parts.append(self._event_record(end_ns, end, seq))
            stamps.append([end_ns])
            channels.append([self._approach])
            sizes.append([len(parts[-1])])
            seq += 1
        block = np.frombuffer(b"".join(p if isinstance(p, bytes) else p.data for p in parts),
                              dtype=np.uint8)
        all_stamps = np.concatenate([np.asarray(x, dtype=np.int64) for x in stamps])
        all_channels = np.concatenate([np.asarray(x, dtype=np.int64) for x in channels])
        ends = np.cumsum(np.concatenate([np.asarray(x, dtype=np.int64) for x in sizes]))
        append_records(self._writer, all_channels, all_stamps, block, ends, self._seq)
        self._seq = seq

    def _event_record(self, log_ns: int, record: dict[str, Any], seq: int) -> bytes:
        """The message record (header and JSON) of one `/sbc/approach` event."""
        data = json.dumps(record, separators=(",", ":")).encode()
        return MESSAGE_HEAD.pack(0x05, 22 + len(data), self._approach, seq, log_ns,
                                  log_ns) + data

    def _add_records(self, stamps: np.ndarray, buf: np.ndarray, ends: np.ndarray) -> None:
        """Add step message records laid out back to back in buf (`_step_messages`)."""
        append_records(self._writer, self._step, stamps, buf, ends, self._seq)
        self._seq += len(ends)

    def approach_event(self, log_ns: int, record: dict[str, Any]) -> None:
        """Add one `/sbc/approach` start or end event."""
        self._add(self._approach, log_ns, record)

    def _fox_write(self, topic: str, log_ns: int, message: Any) -> None:
        assert self._fox is not None, "the writer was opened without a FoxgloveScene"
        self._fox.write(topic, log_ns, message, self._seq)
        self._seq += 1

    def transforms(self, log_ns: int, q: np.ndarray) -> None:
        """Add the tf tree of one step from the arm's joint positions (rad)."""
        assert self.foxglove is not None
        self._fox_write(TF_TOPIC, log_ns, self.foxglove.transforms(log_ns, q))

    def scene_update(self, log_ns: int, nominal: np.ndarray, true: np.ndarray) -> None:
        """Add the nominal (orange) and true (green) targets."""
        assert self.foxglove is not None
        self._fox_write(SCENE_TOPIC, log_ns, self.foxglove.targets(log_ns, nominal, true))

    @property
    def size(self) -> int:
        """Bytes written so far (the file's size once closed)."""
        return self._stream.size

    def sha256(self) -> str:
        """SHA-256 (hex) of the bytes written so far: the file's, once closed."""
        return self._stream.hash.hexdigest()

    def close(self) -> None:
        """Finish the MCAP file and rename it into place."""
        if self._closed:
            return
        self._writer.finish()
        self._file.commit()
        self._closed = True

    def abort(self) -> None:
        """Drop the temporary file; the destination is left untouched."""
        if self._closed:
            return
        self._file.discard()
        self._closed = True

    def __enter__(self) -> SessionLogWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


_SEQ_AT = 11  # where a message record's sequence number starts (after opcode, length, channel)


@dataclass(frozen=True)
class StagedSteps:
    """Step records laid out ahead by `SessionLogWriter.stage_steps`."""

    buf: np.ndarray  # the records, back to back
    ends: np.ndarray  # where each row's record ends in buf
    stamps: np.ndarray  # each row's log time, ns
    spans: dict[int, tuple[int, int]]  # approach -> its rows [first, last)

    def records(self, approach: int, seq: int) -> tuple[np.ndarray, np.ndarray]:
        """One approach's records (sequence numbers from `seq` on) and where each ends."""
        a, b = self.spans[approach]
        base = int(self.ends[a - 1]) if a else 0
        buf, ends = self.buf[base:int(self.ends[b - 1])], self.ends[a:b] - base
        starts = np.concatenate([[0], ends[:-1]])
        numbers = (seq + np.arange(b - a, dtype=np.int64)).astype("<u4")
        buf[(starts + _SEQ_AT)[:, None] + np.arange(4)] = numbers.view(np.uint8).reshape(-1, 4)
        return buf, ends
_SCHEMAS: dict[str, bytes] = {}


class _Hashed:
    """A binary stream that hashes (SHA-256) and counts what is written through it.

    mcap's writer only appends (write, tell, flush), so the hash is the file's.
    """

    def __init__(self, raw: IO[bytes]):
        self.raw, self.hash, self.size = raw, hashlib.sha256(), 0

    def write(self, data: Any) -> int:
        self.hash.update(data)
        self.size += len(data)
        return self.raw.write(data)

    def tell(self) -> int:
        return self.raw.tell()

    def flush(self) -> None:
        self.raw.flush()

    def close(self) -> None:
        self.raw.close()


def _vec_format(name: str) -> str:
    return f'"{name}":{{"x":%r,"y":%r,"z":%r}}'


# Field order and spelling as json.dumps(record, separators=(",", ":")) of
# the dict the simulator used to build; repr(float) is what json uses too.
_STEP_FORMAT = (
    '{"approach":%d,"t":%r,' + _vec_format("tip") + "," + _vec_format("x") + ","
    + _vec_format("y") + "," + _vec_format("m") + ',"alpha":%r,"conf_in":%r,"conf_au":%r,'
    + '"nominal_id":%d,' + _vec_format("nominal") + ',"true_id":%d,' + _vec_format("true") + "}"
)


_MOVING = 16  # the step record's numbers that change at every step: t .. conf_au


def _step_layout() -> tuple[str, np.ndarray, np.ndarray, str]:
    """`_STEP_FORMAT` in the parts `step_kernel.step_messages` takes.

    The head's format (up to t, the first moving number), the 15 literals
    between the moving numbers and where each ends, and the tail's format
    (after conf_au, the last: the bolt ids and targets, which repeat).
    """
    specs = re.findall(r"%[dr]", _STEP_FORMAT)
    pieces = re.split(r"%[dr]", _STEP_FORMAT)
    assert specs[0] == "%d" and all(s == "%r" for s in specs[1:1 + _MOVING])
    head = pieces[0] + specs[0] + pieces[1]
    lits = [p.encode() for p in pieces[2:1 + _MOVING]]
    tail = pieces[1 + _MOVING] + "".join(s + p for s, p in zip(specs[1 + _MOVING:],
                                                                  pieces[2 + _MOVING:],
                                                                  strict=True))
    return (head, np.frombuffer(b"".join(lits), dtype=np.uint8).copy(),
            np.cumsum([len(p) for p in lits]).astype(np.int64), tail)


_LAYOUT: list[tuple[str, np.ndarray, np.ndarray, str]] = []
_SCRATCH: list[np.ndarray] = []  # the records' buffer, reused (no fresh pages per call)


def _step_messages(approach: np.ndarray, moving: np.ndarray, targets: np.ndarray,
                   ids: np.ndarray, stamps: np.ndarray, channel: int, seq: int,
                   own: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The message records of step rows (`approach`: each row's), as `write_step` formats them.

    One buffer with every record (header and JSON) and where each record
    ends; the buffer is reused by the next call unless `own`. The 16 moving
    numbers of all rows become decimal text in one call (`_decimal_text`); the
    ids and targets, which change at a few steps only, are formatted once per
    run of equal rows (repr), each approach's head once; the compiled
    `step_messages` lays out the records.
    """
    from sbc_cli.logs.step_kernel import record_bound, step_messages

    n = len(moving)
    if n == 0:
        return np.zeros(0, dtype=np.uint8), np.zeros(0, dtype=np.int64)
    if not _LAYOUT:
        _LAYOUT.append(_step_layout())
    head_format, lits, lit_ends, tail_format = _LAYOUT[0]
    moving = np.ascontiguousarray(moving, dtype=np.float64)
    ids = np.asarray(ids, dtype=np.int64)
    # a new run where an id, a target value or its sign bit changes (0.0 and -0.0 print apart)
    bits = np.ascontiguousarray(targets, dtype=np.float64).view(np.uint64)
    change = (bits[1:] != bits[:-1]).any(axis=1) | (ids[1:] != ids[:-1]).any(axis=1)
    run = np.zeros(n, dtype=np.int64)
    np.cumsum(change, out=run[1:])
    firsts = [0, *(np.flatnonzero(change) + 1).tolist()]
    tails = [(tail_format % (i[0], *g[:3], i[1], *g[3:])).encode() for i, g in
             zip(ids[firsts].tolist(), targets[firsts].astype(float).tolist(), strict=True)]
    names, head_of_row = np.unique(approach, return_inverse=True)
    heads = [(head_format % k).encode() for k in names.tolist()]
    tail_ends = np.cumsum([len(t) for t in tails])
    head_ends = np.cumsum([len(h) for h in heads])
    need = n * record_bound(max(map(len, heads)) + len(lits) + int(tail_ends[-1]), _MOVING)
    if own:
        out = np.empty(need, dtype=np.uint8)
    else:
        if not _SCRATCH or len(_SCRATCH[0]) < need:
            _SCRATCH[:] = [np.empty(max(need, 1 << 20), dtype=np.uint8)]
        out = _SCRATCH[0]
    ends = np.empty(n, dtype=np.int64)
    used = step_messages(np.frombuffer(b"".join(heads), dtype=np.uint8), head_ends,
                         head_of_row.astype(np.int64).reshape(-1), _decimal_text(moving.ravel()),
                         moving, lits, lit_ends, np.frombuffer(b"".join(tails), dtype=np.uint8),
                         tail_ends, run, stamps, channel, seq, out, ends)
    return out[:used], ends


def _decimal_text(values: np.ndarray) -> np.ndarray:
    """"[a,b,...]": the values' shortest round-trip digits, as bytes (for `step_kernel`).

    orjson writes them in C, with the same digits as repr (its notation
    differs for small and large magnitudes and non-finite values, which the
    kernel rewrites). Without orjson, or if a check at first use finds its
    text differs from repr's, repr writes them.
    """
    if _orjson_agrees():
        import orjson

        text = orjson.dumps(values, option=orjson.OPT_SERIALIZE_NUMPY)
    else:
        text = b"[" + b",".join(repr(v).encode() for v in values.tolist()) + b"]"
    return np.frombuffer(text, dtype=np.uint8)


def _float_texts(values: np.ndarray) -> list[bytes]:
    """`repr(float(v))` of every value, as bytes, the way the step records write them."""
    from sbc_cli.logs.step_kernel import number_texts

    values = np.ascontiguousarray(values, dtype=np.float64)
    out, ends = number_texts(_decimal_text(values), values)
    raw = out.tobytes()
    return [raw[a:b] for a, b in zip([0, *ends[:-1].tolist()], ends.tolist(), strict=True)]


_ORJSON: list[bool] = []
# values whose repr is easy to get wrong: round-trip ties, 16- and 17-digit cases, the
# fixed-to-scientific switches at 1e-4 and 1e16, integers, the largest and smallest doubles
_CHECK_VALUES = (0.0, 0.1, 0.2 + 0.1, 1.0, 123.0, 1e-4, 0.00012345678901234567, 1 / 3, 2 / 3,
                 9007199254740993.0, 1e15, 999999999999999.9, 1e16, 1.2345678901234567e16,
                 5e22, 1.7976931348623157e308, 2.0 ** -13, 0.30000000000000004, 100.0 / 7,
                 9.999999999999999e-05, 1e-05, 1.2345e-07, 5e-324, 2.2250738585072014e-308)


def _orjson_agrees() -> bool:
    """Whether the installed orjson writes repr's digits for doubles (checked once)."""
    if not _ORJSON:
        try:
            import orjson
        except ImportError:
            _ORJSON.append(False)
        else:
            from sbc_cli.logs.step_kernel import number_texts

            values = np.array([v * s for v in _CHECK_VALUES for s in (1.0, -1.0)])
            text = np.frombuffer(orjson.dumps(values, option=orjson.OPT_SERIALIZE_NUMPY),
                                 dtype=np.uint8)
            out, _ = number_texts(text, values)
            want = b"".join(repr(v).encode() for v in values.tolist())
            _ORJSON.append(out.tobytes() == want)
    return _ORJSON[0]


def _f3(v: Any) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def _text(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return repr(value) if isinstance(value, float) else str(value)
