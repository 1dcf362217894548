"""A bounded walk over an MCAP file's records before any library reads its messages.

`scan(path, f, limits)` reads the file once, record by record, parsing each
record's fields with mcap's own record parsers (`mcap.records`), and refuses
what a reader must not be handed. These checks are sbc's own because mcap's
Python readers do not make them:

- **Bounds.** A record longer than what is left of the file or than
  `limits.max_record_bytes` (mcap's readers would allocate it first); a
  chunk that claims more than `limits.max_chunk_bytes` uncompressed, or
  whose compressed frame declares another size, or an lz4 frame without a
  size that decompresses past its claim (mcap decompresses lz4 without a
  bound); more than `limits.max_file_bytes` uncompressed in all; metadata
  over `limits.max_metadata_bytes`, or with a key twice (mcap's dict would
  keep the last silently).
- **CRCs.** The data-section and summary CRCs (mcap's seeking reader checks
  only the chunk CRCs, so without these a byte edited in a metadata record
  would pass).
- **Record order**, as the MCAP specification lays it out: one header,
  first; a data section of schemas, channels, messages, chunks, message
  indexes (right after their chunk), attachments and metadata, closed by
  one data-end record; then a summary section of schemas, channels,
  statistics (at most one) and indexes only, each kind in one group; then
  summary offsets only, each pointing at exactly one such group; then the
  footer, whose offsets must point where those sections start, and the end
  magic with nothing after it.
- **Indexes.** Every chunk index must point at a chunk of the data section
  that this walk bounded (same offset, length, sizes and compression), each
  of its message-index offsets at a message index of that channel after
  that chunk, and every attachment and metadata index at a record of that
  kind. mcap's seeking reader follows a chunk index blindly, so an index
  into anything else would bypass the bounds above.

It also decides how the messages are read (`ContainerInfo.indexed`): through
mcap's seeking (indexed) reader only when the summary is complete, i.e.
every chunk is indexed with its message indexes, no message lies outside a
chunk, and the summary repeats every channel the indexes name and every
schema those channels use; otherwise through mcap's stream reader, front to
back. Both are valid MCAP: repeated schemas and channels are optional.

This module owns the container checks; it decodes no message and must not
import numpy, pandas or the CLI.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field, fields
from io import BytesIO
from pathlib import Path
from typing import IO, Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.records import (
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    Footer,
    Header,
    MetadataIndex,
    Schema,
    SummaryOffset,
)

from sbc_cli.config import InputsConfig
from sbc_cli.files.formats import MCAP_MAGIC
from sbc_cli.files.inflate import InflateError, inflate

__all__ = ["ContainerError", "ContainerInfo", "Limits", "MCAP_MAGIC", "scan"]


(_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _MESSAGE_INDEX, _CHUNK_INDEX,
 _ATTACHMENT, _ATTACHMENT_INDEX, _STATISTICS, _METADATA, _METADATA_INDEX, _SUMMARY_OFFSET,
 _DATA_END) = range(1, 16)
_FOOTER_BODY = 8 + 8 + 4

_NAMES = {
    _HEADER: "header", _FOOTER: "footer", _SCHEMA: "schema", _CHANNEL: "channel",
    _MESSAGE: "message", _CHUNK: "chunk", _MESSAGE_INDEX: "message index",
    _CHUNK_INDEX: "chunk index", _ATTACHMENT: "attachment",
    _ATTACHMENT_INDEX: "attachment index", _STATISTICS: "statistics", _METADATA: "metadata",
    _METADATA_INDEX: "metadata index", _SUMMARY_OFFSET: "summary offset",
    _DATA_END: "data end",
}
_DATA_RECORDS = frozenset({_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _MESSAGE_INDEX, _ATTACHMENT,
                           _METADATA})
_SUMMARY_RECORDS = frozenset({_SCHEMA, _CHANNEL, _CHUNK_INDEX, _ATTACHMENT_INDEX,
                              _METADATA_INDEX, _STATISTICS})


_INPUTS = InputsConfig()


class ContainerError(ValueError):
    """The file is not a sound MCAP container; the message is the problem."""


@dataclass(frozen=True)
class Limits:
    """Bounds on what a reader will allocate for one file or bag: the config's `[inputs]`
    bounds (their meaning and defaults are `sbc_cli.config.InputsConfig`'s)."""

    max_record_bytes: int = _INPUTS.max_record_bytes
    max_chunk_bytes: int = _INPUTS.max_chunk_bytes
    max_file_bytes: int = _INPUTS.max_file_bytes
    max_metadata_bytes: int = _INPUTS.max_metadata_bytes
    max_message_bytes: int = _INPUTS.max_message_bytes
    max_topics: int = _INPUTS.max_topics
    max_parts: int = _INPUTS.max_parts
    max_yaml_aliases: int = _INPUTS.max_yaml_aliases
    max_yaml_depth: int = _INPUTS.max_yaml_depth
    max_temp_bytes: int = _INPUTS.max_temp_bytes

    @classmethod
    def from_inputs(cls, inputs: InputsConfig) -> Limits:
        """The bounds of a config's `[inputs]` section."""
        return cls(**{f.name: getattr(inputs, f.name) for f in fields(cls)})


@dataclass
class ContainerInfo:
    """What the walk found."""

    metadata: dict[str, list[dict[str, str]]] = field(default_factory=dict)
    library: str = ""
    """The header's library field (sbc writes "sbc VERSION")."""
    profile: str = ""
    data_crc: int | None = None
    """The DataEnd record's CRC (0 means the writer did not compute one)."""
    summary_crc: int = 0
    chunks: int = 0
    uncompressed: int = 0
    compressions: set[str] = field(default_factory=set)
    indexed: bool = False
    """True when the summary is complete enough for mcap's indexed reader (module docstring)."""
    topics: dict[str, str] = field(default_factory=dict)
    """topic -> schema name of the channels the walk saw outside chunks (the summary's
    channels and the data section's top-level ones); channels inside chunks are seen only
    when the messages are read."""


class _Body:
    """Bounds-checked reads inside one record's body."""

    def __init__(self, data: bytes, what: str):
        self.data, self.pos, self.what = data, 0, what

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise ContainerError(f"{self.what} record is shorter than its fields say")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def u32(self) -> int:
        return int(struct.unpack("<I", self.take(4))[0])

    def text(self) -> str:
        raw = self.take(self.u32())
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ContainerError(f"{self.what} record holds text that is not UTF-8") from None


def _parse(cls: Any, body: bytes, what: str) -> Any:
    """One record's fields through mcap's own parser; a short or garbled body is an error.

    Trailing bytes are left alone: the format lets a writer pad a record, and a
    newer version may append fields.
    """
    stream = ReadDataStream(BytesIO(body))
    try:
        return cls.read(stream)
    except (EndOfFile, struct.error, EOFError, ValueError, IndexError) as e:
        kind = "not UTF-8" if isinstance(e, UnicodeDecodeError) else "shorter than its fields say"
        raise ContainerError(f"{what} record is {kind}") from None


def _metadata(body: bytes, info: ContainerInfo, limits: Limits) -> None:
    # sbc's own parser: mcap's would keep the last of two equal keys silently
    if len(body) > limits.max_metadata_bytes:
        raise ContainerError(f"metadata record of {len(body)} bytes, more than the "
                             f"{limits.max_metadata_bytes} sbc reads")
    b = _Body(body, "metadata")
    name = b.text()
    end = b.u32()
    end += b.pos
    if end > len(body):
        raise ContainerError("metadata record is shorter than its fields say")
    values: dict[str, str] = {}
    while b.pos < end:
        key = b.text()
        if key in values:
            raise ContainerError(f"metadata record {name!r} has the key {key!r} twice")
        values[key] = b.text()
    info.metadata.setdefault(name, []).append(values)


def _declared_size(compression: str, data: bytes) -> int | None:
    """The uncompressed size a compressed frame declares, or None when it declares none."""
    try:
        if compression == "zstd":
            import zstandard

            size = zstandard.frame_content_size(data)
            return None if size < 0 else int(size)
        if compression == "lz4":
            import lz4.frame

            size = int(lz4.frame.get_frame_info(data).get("content_size", 0))
            return size or None
    except Exception as e:  # zstandard/lz4 raise their own types for a bad frame header
        raise ContainerError(f"chunk with a corrupt {compression} frame ({e})") from None
    return None


def _bounded_lz4(data: bytes, size: int) -> None:
    """Decompress an lz4 frame that declares no size, stopping just past `size` bytes."""
    try:
        inflate(data, "lz4", size, "inputs.max_chunk_bytes", expected=size)
    except InflateError as e:
        text = str(e)
        if "claims" in text or "not the" in text:
            raise ContainerError(f"chunk decompresses to more or less than the {size} bytes "
                                 "it claims") from None
        raise ContainerError(f"chunk with {text}") from None


def _chunk(body: bytes, info: ContainerInfo, limits: Limits) -> Chunk:
    chunk: Chunk = _parse(Chunk, body, "chunk")
    size, compression, n = chunk.uncompressed_size, chunk.compression, len(chunk.data)
    if compression not in ("", "zstd", "lz4"):
        raise ContainerError(f"chunk with an unknown compression {compression[:40]!r}")
    if size > limits.max_chunk_bytes:
        raise ContainerError(f"chunk claims {size} bytes uncompressed, more than the "
                             f"{limits.max_chunk_bytes} sbc decompresses (a damaged size or a "
                             "decompression bomb)")
    if compression == "" and size != n:
        raise ContainerError(f"uncompressed chunk of {n} bytes claims {size}")
    declared = _declared_size(compression, chunk.data)
    if declared is not None and declared != size:
        raise ContainerError(f"chunk claims {size} bytes uncompressed but its {compression} "
                             f"frame says {declared}")
    if compression == "lz4" and declared is None:
        _bounded_lz4(chunk.data, size)
    info.chunks += 1
    info.uncompressed += size
    info.compressions.add(compression)
    if info.uncompressed > limits.max_file_bytes:
        raise ContainerError(f"chunks hold more than {limits.max_file_bytes} bytes "
                             "uncompressed, the most sbc reads from one file")
    return chunk


@dataclass
class _Walk:
    """What the walk remembers to check the summary and the footer against."""

    chunks: dict[int, tuple[int, Chunk]] = field(default_factory=dict)
    """offset -> (record length, chunk) of the data section's chunks."""
    message_indexes: dict[int, tuple[int, int, int]] = field(default_factory=dict)
    """offset -> (record length, channel id, offset of the chunk it follows)."""
    records: dict[int, dict[int, int]] = field(default_factory=dict)
    """opcode -> {offset: record length} of attachments and metadata records."""
    loose_messages: int = 0
    data_channels: set[int] = field(default_factory=set)
    data_schemas: set[int] = field(default_factory=set)
    summary_schemas: set[int] = field(default_factory=set)
    summary_channels: dict[int, int] = field(default_factory=dict)
    """channel id -> schema id of the channels repeated in the summary."""
    schema_names: dict[int, str] = field(default_factory=dict)
    chunk_indexes: list[tuple[int, ChunkIndex]] = field(default_factory=list)
    groups: list[tuple[int, int, int]] = field(default_factory=list)
    """(opcode, start, length) of each group of records in the summary section."""
    offsets: list[tuple[int, SummaryOffset]] = field(default_factory=list)
    data_end: int = 0
    """Offset just past the data-end record: where the summary section starts."""
    offsets_start: int = 0
    """Offset of the first summary offset record (0: none)."""
    last: int = 0
    """Opcode of the previous record."""
    last_chunk: int = -1
    """Offset of the chunk the current run of message indexes follows (-1: none)."""


def _data_record(opcode: int, pos: int, length: int, body: bytes, info: ContainerInfo,
                 limits: Limits, w: _Walk) -> None:
    if opcode not in _DATA_RECORDS:
        where = "before the data-end record"
        if opcode == _HEADER:
            raise ContainerError(f"a second header record at byte {pos} (a file has one)")
        raise ContainerError(f"{_NAMES[opcode]} record at byte {pos} {where} (the format "
                             "allows it only in the summary section)")
    if opcode == _CHUNK:
        w.chunks[pos] = (9 + length, _chunk(body, info, limits))
        w.last_chunk = pos
    elif opcode == _MESSAGE_INDEX:
        if w.last not in (_CHUNK, _MESSAGE_INDEX):
            raise ContainerError(f"message index at byte {pos} does not follow a chunk (the "
                                 "format puts a chunk's message indexes right after it)")
        (channel,) = struct.unpack("<H", _Body(body, "message index").take(2))
        w.message_indexes[pos] = (9 + length, int(channel), w.last_chunk)
    elif opcode == _METADATA:
        _metadata(body, info, limits)
        w.records.setdefault(opcode, {})[pos] = 9 + length
    elif opcode == _ATTACHMENT:
        w.records.setdefault(opcode, {})[pos] = 9 + length
    elif opcode == _MESSAGE:
        w.loose_messages += 1
    elif opcode == _SCHEMA:
        schema: Schema = _parse(Schema, body, "schema")
        w.data_schemas.add(schema.id)
        w.schema_names[schema.id] = schema.name
    elif opcode == _CHANNEL:
        ch: Channel = _parse(Channel, body, "channel")
        w.data_channels.add(ch.id)
        info.topics.setdefault(ch.topic, w.schema_names.get(ch.schema_id, ""))


def _summary_record(opcode: int, pos: int, length: int, body: bytes, info: ContainerInfo,
                    w: _Walk) -> None:
    if opcode == _SUMMARY_OFFSET or w.offsets_start:
        if opcode != _SUMMARY_OFFSET:
            raise ContainerError(f"{_NAMES.get(opcode, 'unknown')} record at byte {pos} after "
                                 "the summary offsets (only the footer may follow them)")
        w.offsets_start = w.offsets_start or pos
        w.offsets.append((pos, _parse(SummaryOffset, body, "summary offset")))
        return
    if opcode not in _SUMMARY_RECORDS:
        if opcode == _HEADER:
            raise ContainerError(f"a second header record at byte {pos} (a file has one)")
        raise ContainerError(f"{_NAMES[opcode]} record at byte {pos} in the summary section "
                             "(the format allows only schemas, channels, statistics and "
                             "indexes there)")
    if w.groups and w.groups[-1][0] == opcode:
        op, start, size = w.groups[-1]
        w.groups[-1] = (op, start, size + 9 + length)
    else:
        if any(op == opcode for op, _, _ in w.groups):
            raise ContainerError(f"{_NAMES[opcode]} records in two places of the summary "
                                 "section (the format groups them by kind)")
        w.groups.append((opcode, pos, 9 + length))
    if opcode == _STATISTICS and w.groups[-1][2] != 9 + length:
        raise ContainerError("two statistics records")
    if opcode == _SCHEMA:
        schema: Schema = _parse(Schema, body, "schema")
        w.summary_schemas.add(schema.id)
        w.schema_names.setdefault(schema.id, schema.name)
    elif opcode == _CHANNEL:
        ch: Channel = _parse(Channel, body, "channel")
        w.summary_channels[ch.id] = ch.schema_id
        info.topics[ch.topic] = w.schema_names.get(ch.schema_id, "")
    elif opcode == _CHUNK_INDEX:
        w.chunk_indexes.append((pos, _parse(ChunkIndex, body, "chunk index")))
    elif opcode == _ATTACHMENT_INDEX:
        ai: AttachmentIndex = _parse(AttachmentIndex, body, "attachment index")
        _points_at(w, _ATTACHMENT, ai.offset, ai.length, f"attachment index at byte {pos}")
    elif opcode == _METADATA_INDEX:
        mi: MetadataIndex = _parse(MetadataIndex, body, "metadata index")
        _points_at(w, _METADATA, mi.offset, mi.length, f"metadata index at byte {pos}")


def _points_at(w: _Walk, opcode: int, offset: int, length: int, what: str) -> None:
    if w.records.get(opcode, {}).get(offset) != length:
        kind = _NAMES[opcode]
        article = "an" if kind[0] in "aeiou" else "a"
        raise ContainerError(f"{what} points at byte {offset}, which is not {article} {kind} "
                             f"record of {length} bytes in the data section")


def _check_chunk_index(w: _Walk, pos: int, ci: ChunkIndex) -> None:
    what = f"chunk index at byte {pos}"
    got = w.chunks.get(ci.chunk_start_offset)
    if got is None:
        raise ContainerError(f"{what} points at byte {ci.chunk_start_offset}, which is not a "
                             "chunk of the data section (the walk's bounds would not apply)")
    length, chunk = got
    if (ci.chunk_length != length or ci.uncompressed_size != chunk.uncompressed_size
            or ci.compressed_size != len(chunk.data) or ci.compression != chunk.compression):
        raise ContainerError(f"{what} describes another chunk than the one at byte "
                             f"{ci.chunk_start_offset} (length, sizes or compression differ)")
    for channel, offset in ci.message_index_offsets.items():
        mi = w.message_indexes.get(offset)
        if mi is None or mi[1] != channel or mi[2] != ci.chunk_start_offset:
            raise ContainerError(f"{what} points at byte {offset} for the message index of "
                                 f"channel {channel}, which is not there")


def _check_summary(w: _Walk, footer: Footer, info: ContainerInfo) -> None:
    """The footer's offsets, the summary offsets and the indexes against what the walk saw."""
    has_summary = bool(w.groups)
    if footer.summary_start and footer.summary_start != w.data_end:
        raise ContainerError(f"the footer says the summary starts at byte "
                             f"{footer.summary_start}, but it starts at byte {w.data_end}, "
                             "after the data-end record")
    if footer.summary_offset_start and footer.summary_offset_start != w.offsets_start:
        raise ContainerError(f"the footer says the summary offsets start at byte "
                             f"{footer.summary_offset_start}, where there is no summary offset "
                             "record")
    groups = {start: (op, size) for op, start, size in w.groups}
    for pos, so in w.offsets:
        empty = so.group_length == 0 and w.data_end <= so.group_start <= w.offsets_start
        if not empty and groups.get(so.group_start) != (so.group_opcode, so.group_length):
            raise ContainerError(f"summary offset at byte {pos} points at byte "
                                 f"{so.group_start}, which does not begin a group of "
                                 f"{so.group_length} bytes of {so.group_opcode:#x} records")
    for pos, ci in w.chunk_indexes:
        _check_chunk_index(w, pos, ci)
    if not (footer.summary_start and has_summary):
        return
    indexed = {ci.chunk_start_offset for _, ci in w.chunk_indexes}
    named = {c for _, ci in w.chunk_indexes for c in ci.message_index_offsets}
    info.indexed = (
        bool(indexed) and indexed == set(w.chunks) and not w.loose_messages
        and all(ci.message_index_offsets for _, ci in w.chunk_indexes)
        and named <= set(w.summary_channels) and w.data_channels <= set(w.summary_channels)
        and all(s == 0 or s in w.summary_schemas for s in w.summary_channels.values()))


def _footer(f: IO[bytes], pos: int, size: int, body: bytes, info: ContainerInfo,
            w: _Walk) -> None:
    footer: Footer = _parse(Footer, body, "footer")
    info.summary_crc = crc = footer.summary_crc
    if pos + 9 + _FOOTER_BODY + len(MCAP_MAGIC) != size:
        raise ContainerError("bytes after the footer record (damaged or appended data)")
    if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise ContainerError("no end magic after the footer (truncated or damaged)")
    if footer.summary_start and not (len(MCAP_MAGIC) <= footer.summary_start <= pos):
        raise ContainerError("footer points to a summary outside the file")
    if footer.summary_offset_start and not (
            footer.summary_start <= footer.summary_offset_start <= pos):
        raise ContainerError("footer points to summary offsets outside the summary")
    if crc:
        prefix = struct.pack("<BQQQ", _FOOTER, _FOOTER_BODY, footer.summary_start,
                             footer.summary_offset_start)
        value = 0
        if footer.summary_start:
            f.seek(footer.summary_start)
            value = zlib.crc32(f.read(pos - footer.summary_start))
        if zlib.crc32(prefix, value) != crc:
            raise ContainerError("summary CRC does not match (the summary or footer was "
                                 "changed or damaged)")
    _check_summary(w, footer, info)


def scan(path: Path, f: IO[bytes], limits: Limits) -> ContainerInfo:
    """Walk every record of an open MCAP file (see the module docstring); rewinds `f`.

    Raises:
        ContainerError: the first problem found.
    """
    f.seek(0, 2)
    size = f.tell()
    f.seek(0)
    if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise ContainerError("not an MCAP file (bad magic bytes)")
    info = ContainerInfo()
    w = _Walk()
    crc = zlib.crc32(MCAP_MAGIC)
    pos = len(MCAP_MAGIC)
    while True:
        head = f.read(9)
        if len(head) < 9:
            raise ContainerError("truncated MCAP file (ends inside a record; the writer did "
                                 "not finish)")
        opcode, length = struct.unpack("<BQ", head)
        if pos == len(MCAP_MAGIC) and opcode != _HEADER:
            raise ContainerError("the first record is not a header")
        if length > size - pos - 9:
            raise ContainerError(f"record at byte {pos} claims {length} bytes, more than the "
                                 "file holds (truncated or damaged)")
        if length > limits.max_record_bytes:
            raise ContainerError(f"record at byte {pos} of {length} bytes, more than the "
                                 f"{limits.max_record_bytes} sbc reads")
        if opcode == 0:
            raise ContainerError(f"record at byte {pos} has the reserved opcode 0 (damaged)")
        if opcode == _FOOTER:
            if info.data_crc is None:
                raise ContainerError("no data-end record (not a complete MCAP file)")
            if length != _FOOTER_BODY:
                raise ContainerError("footer record of the wrong length")
            _footer(f, pos, size, f.read(length), info, w)
            break
        body = f.read(length)
        known = opcode in _NAMES
        if pos == len(MCAP_MAGIC):
            header: Header = _parse(Header, body, "header")
            info.library, info.profile = header.library, header.profile
            crc = zlib.crc32(body, zlib.crc32(head, crc))
        elif info.data_crc is None:
            if opcode == _DATA_END:
                (value,) = struct.unpack("<I", _Body(body, "data end").take(4))
                info.data_crc = int(value)
                w.data_end = pos + 9 + length
                if value and value != crc:
                    raise ContainerError("data-section CRC does not match (a byte of the "
                                         "data, e.g. a metadata record, was changed)")
            else:
                crc = zlib.crc32(body, zlib.crc32(head, crc))
                if known:  # records of an unknown opcode are skipped, as the format says
                    _data_record(opcode, pos, length, body, info, limits, w)
        elif opcode == _DATA_END:
            raise ContainerError(f"a second data-end record at byte {pos}")
        elif known:
            _summary_record(opcode, pos, length, body, info, w)
        w.last = opcode
        pos += 9 + length
    f.seek(0)
    return info
