"""The one place sbc touches mcap's private writer state (docs/log-format.md, "mcap's writer").

sbc's logs carry up to a million step records a trial; mcap's public
`Writer.add_message` costs several microseconds each and mcap 1.x has no zstd
level option. Two fast paths reach into the writer's name-mangled state:

- `ChunkWriter` finishes each chunk as mcap's own private `__finalize_chunk`
  does, record for record, with zstd at `ZSTD_LEVEL` instead of mcap's
  default level;
- `append_records` appends message records laid out back to back straight
  into the open chunk, with the indexes and statistics `add_message` keeps.

Both were written against the mcap releases in `FAST_PATH_VERSIONS`: the
modules they read (`writer.py`, `_chunk_builder.py`, `data_stream.py`,
`records.py`, `opcode.py`) are the same source in each of them. With any other
mcap, or a writer whose private state is not what these releases have, both
take mcap's public API (`add_message`, mcap's own chunk code): the records,
indexes and statistics are the same and only the chunks' compressed bytes
differ (mcap's zstd level). Nothing else in `sbc_cli/` names a `_Writer__*`
attribute (a test checks).
"""

from __future__ import annotations

import struct
import zlib
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np
import zstandard
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.writer import CompressionType, IndexType, Writer

__all__ = ["FAST_PATH_VERSIONS", "MESSAGE_HEAD", "ZSTD_LEVEL", "ChunkWriter", "append_records",
           "fast_path_available"]

# The releases whose private writer state the fast paths were written for and
# checked against (the five modules above have the same source in both).
FAST_PATH_VERSIONS = ("1.5.0", "1.6.0")

# Our choice, measured (docs/engine.md): zstd level 1 compresses the step records'
# 1 MiB chunks to 4.6x in 1.3 us per record; mcap's default (level 3) to 4.0x in 2.7 us.
ZSTD_LEVEL = 1

_CHUNK_STATE = ("_Writer__chunk_builder", "_Writer__statistics", "_Writer__compression",
                "_Writer__enable_crcs", "_Writer__stream", "_Writer__record_builder",
                "_Writer__index_types", "_Writer__chunk_indices", "_Writer__chunk_size")
MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, times


def _installed() -> str:
    try:
        return version("mcap")
    except PackageNotFoundError:  # a source checkout of mcap: not a release we know
        return ""


def fast_path_available() -> bool:
    """Whether the installed mcap is one of `FAST_PATH_VERSIONS`."""
    return _installed() in FAST_PATH_VERSIONS


class ChunkWriter(Writer):
    """mcap's Writer, with sbc's chunk path where the installed mcap is one it knows.

    `fast` says which path this writer takes: True where mcap is one of
    `FAST_PATH_VERSIONS`, its private state is all there and the compression
    is zstd; False otherwise (mcap's own code, its default level). Pass
    `fast=False` to take the public path on any mcap.
    """

    def __init__(self, stream: Any, *, fast: bool | None = None, **kwargs: Any):
        super().__init__(stream, **kwargs)
        state = vars(self)
        self.fast = ((fast_path_available() if fast is None else fast)
                     and all(a in state for a in _CHUNK_STATE)
                     and "_Writer__flush" in vars(Writer)
                     and state["_Writer__compression"] == CompressionType.ZSTD)
        self._zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL)

    def _Writer__finalize_chunk(self) -> None:  # noqa: N802 (mcap's private name)
        if not self.fast:
            vars(Writer)["_Writer__finalize_chunk"](self)
            return
        state, flush = vars(self), vars(Writer)["_Writer__flush"]
        builder = state["_Writer__chunk_builder"]
        if not builder or builder.num_messages == 0:
            return
        state["_Writer__statistics"].chunk_count += 1
        data = builder.end()
        packed = self._zstd.compress(data)
        chunk = Chunk(compression="zstd", data=packed,
                      message_start_time=builder.message_start_time,
                      message_end_time=builder.message_end_time,
                      uncompressed_crc=zlib.crc32(data) if state["_Writer__enable_crcs"] else 0,
                      uncompressed_size=len(data))
        records, stream = state["_Writer__record_builder"], state["_Writer__stream"]
        flush(self)
        start = stream.tell()
        chunk.write(records)
        index = ChunkIndex(message_start_time=chunk.message_start_time,
                           message_end_time=chunk.message_end_time, chunk_start_offset=start,
                           chunk_length=records.count, message_index_offsets={},
                           message_index_length=0, compression="zstd",
                           compressed_size=len(packed), uncompressed_size=len(data))
        flush(self)
        index_start = stream.tell()
        if state["_Writer__index_types"] & IndexType.MESSAGE:
            for channel, message_index in builder.message_indices.items():
                index.message_index_offsets[channel] = index_start + records.count
                message_index.write(records)
        index.message_index_length = records.count
        flush(self)
        state["_Writer__chunk_indices"].append(index)
        builder.reset()


class _BulkMessageIndex(MessageIndex):
    """mcap's MessageIndex record with its (time, offset) pairs kept in blocks (same bytes).

    `records` holds (n, 2) arrays appended by `_append_fast` and, should
    mcap's own `add_message` add to the same channel, its (time, offset)
    tuples, in the order they were added.
    """

    def write(self, stream: Any) -> None:
        blocks: list[np.ndarray] = []
        loose: list[tuple[int, int]] = []
        for r in self.records:
            if isinstance(r, np.ndarray):
                if loose:
                    blocks.append(np.array(loose, dtype="<u8"))
                    loose = []
                blocks.append(r)
            else:
                loose.append(r)
        if loose:
            blocks.append(np.array(loose, dtype="<u8"))
        pairs = np.concatenate([b.reshape(-1, 2) for b in blocks]) if blocks else \
            np.zeros((0, 2))
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(pairs) * 16)
        stream.write(pairs.astype("<u8").tobytes())
        stream.finish_record()


def append_records(writer: ChunkWriter, channel: int | np.ndarray, stamps: np.ndarray,
                   buf: np.ndarray, ends: np.ndarray, sequence: int) -> None:
    """Append message records laid out back to back in `buf` (header and data; `ends` says
    where each ends), exactly as `Writer.add_message` would.

    `channel` is their channel, or each one's; `sequence` the first one's
    sequence number (the records already carry theirs; the public path passes
    them on). The fast path writes them into the open chunk; the public path
    calls `add_message` once per record.
    """
    if writer.fast and _append_fast(writer, channel, stamps, buf, ends):
        return
    n = len(ends)
    channels = np.broadcast_to(np.asarray(channel, dtype=np.int64), (n,))
    starts = np.concatenate([[0], ends[:-1]]) + MESSAGE_HEAD.size
    for i, (ch, ns, a, b) in enumerate(zip(channels.tolist(), stamps.tolist(), starts.tolist(),
                                           ends.tolist(), strict=True)):
        writer.add_message(ch, log_time=ns, data=buf[a:b].tobytes(), publish_time=ns,
                           sequence=sequence + i)


def _append_fast(writer: Writer, channel: int | np.ndarray, stamps: np.ndarray,
                 buf: np.ndarray, ends: np.ndarray) -> bool:
    """`append_records` through the writer's private state: into the open chunk, updating
    the chunk's message indexes and times and the file statistics (channels in the order
    they first appear, as `add_message` adds them), closing the chunk where `add_message`
    would (after the message that takes it past the chunk size). Returns False, having
    done nothing, when that state is not there."""
    state = vars(writer)
    builder = state.get("_Writer__chunk_builder")
    if builder is None or not hasattr(getattr(builder, "record_writer", None), "_buffer"):
        return False
    stats, limit = state["_Writer__statistics"], state["_Writer__chunk_size"]
    finalize = writer._Writer__finalize_chunk  # type: ignore[attr-defined]
    n = len(ends)
    if n == 0:
        return True
    channels = np.broadcast_to(np.asarray(channel, dtype=np.int64), (n,))
    starts = np.concatenate([[0], ends[:-1]])
    view = buf.data  # a memoryview: the chunk takes slices of it without copies
    first = 0
    while first < n:
        out = builder.record_writer._buffer
        base = int(starts[first])
        at = out.tell() - base  # a record's offset in the chunk is at + its start in buf
        over = np.flatnonzero(ends[first:] + at > limit)
        last = first + (int(over[0]) + 1 if len(over) else n - first)
        part = stamps[first:last]
        lo, hi, count = int(part.min()), int(part.max()), last - first
        stats.message_start_time = lo if stats.message_count == 0 else min(
            lo, stats.message_start_time)
        stats.message_end_time = max(hi, stats.message_end_time)
        stats.message_count += count
        builder.message_start_time = lo if builder.num_messages == 0 else min(
            builder.message_start_time, lo)
        builder.message_end_time = max(builder.message_end_time, hi)
        builder.num_messages += count
        chans = channels[first:last]
        offsets = starts[first:last] + at
        for ch in dict.fromkeys(chans.tolist()):  # in order of first appearance
            pick = chans == ch
            stats.channel_message_counts[ch] += int(pick.sum())
            index = builder.message_indices.get(ch)
            if not isinstance(index, _BulkMessageIndex):  # none yet, or mcap's own
                index = builder.message_indices[ch] = _BulkMessageIndex(
                    channel_id=ch, records=list(index.records) if index else [])
            pairs = np.stack([part, offsets], axis=1) if pick.all() else \
                np.stack([part[pick], offsets[pick]], axis=1)
            # (a block of (time, offset) pairs: _BulkMessageIndex.write takes both kinds)
            index.records.append(pairs.astype("<u8"))  # type: ignore[arg-type]
        out.write(view[base:int(ends[last - 1])])
        if len(over):
            finalize()
        first = last
    return True
