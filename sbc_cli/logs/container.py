"""A bounded walk over an MCAP file's records before any library parses it.

`scan(path, f, limits)` reads the file once, record by record, and refuses
anything that could make a parser allocate without bound or pass damage
silently: a record longer than what is left of the file or than
`limits.max_record_bytes`; a chunk that claims more than
`limits.max_chunk_bytes` uncompressed (or whose compressed frame declares
another size: a decompression bomb); more than `limits.max_file_bytes`
uncompressed in all; a data-section CRC or summary CRC that does not match
(the chunk CRCs cover only the chunks, so without these a byte edited in a
metadata record would pass); bytes after the end magic. It also collects
the metadata records, so a second `sbc.session` record is an error instead
of silently replacing the first. This module owns the container checks; it
decodes no message and must not import numpy, pandas or the CLI.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

__all__ = ["ContainerError", "ContainerInfo", "Limits", "MCAP_MAGIC", "scan"]

MCAP_MAGIC = b"\x89MCAP0\r\n"

_HEADER, _FOOTER, _CHUNK, _METADATA, _DATA_END = 0x01, 0x02, 0x06, 0x0C, 0x0F
_FOOTER_BODY = 8 + 8 + 4


class ContainerError(ValueError):
    """The file is not a sound MCAP container; the message is the problem."""


@dataclass(frozen=True)
class Limits:
    """Bounds on what a reader will allocate for one file (bytes)."""

    max_record_bytes: int = 1 << 30
    max_chunk_bytes: int = 1 << 28
    max_file_bytes: int = 1 << 34
    max_metadata_bytes: int = 1 << 24


@dataclass
class ContainerInfo:
    """What the walk found."""

    metadata: dict[str, list[dict[str, str]]] = field(default_factory=dict)
    library: str = ""
    """The header's library field (sbc writes "sbc VERSION")."""
    data_crc: int | None = None
    """The DataEnd record's CRC (0 means the writer did not compute one)."""
    summary_crc: int = 0
    chunks: int = 0
    uncompressed: int = 0
    compressions: set[str] = field(default_factory=set)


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

    def u64(self) -> int:
        return int(struct.unpack("<Q", self.take(8))[0])

    def text(self) -> str:
        raw = self.take(self.u32())
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ContainerError(f"{self.what} record holds text that is not UTF-8") from None


def _metadata(body: bytes, info: ContainerInfo, limits: Limits) -> None:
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
    import lz4.frame

    try:
        got = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
    except Exception as e:
        raise ContainerError(f"chunk with corrupt lz4 data ({e})") from None
    if len(got) != size:
        raise ContainerError(f"chunk decompresses to more or less than the {size} bytes "
                             "it claims")


def _chunk(body: bytes, info: ContainerInfo, limits: Limits) -> None:
    b = _Body(body, "chunk")
    b.take(16)  # message start and end times
    size = b.u64()
    b.u32()  # uncompressed CRC: checked by the reader after decompressing
    compression = b.text()
    n = b.u64()
    data = b.take(n)
    if compression not in ("", "zstd", "lz4"):
        raise ContainerError(f"chunk with an unknown compression {compression[:40]!r}")
    if size > limits.max_chunk_bytes:
        raise ContainerError(f"chunk claims {size} bytes uncompressed, more than the "
                             f"{limits.max_chunk_bytes} sbc decompresses (a damaged size or a "
                             "decompression bomb)")
    if compression == "" and size != n:
        raise ContainerError(f"uncompressed chunk of {n} bytes claims {size}")
    declared = _declared_size(compression, data)
    if declared is not None and declared != size:
        raise ContainerError(f"chunk claims {size} bytes uncompressed but its {compression} "
                             f"frame says {declared}")
    if compression == "lz4" and declared is None:
        _bounded_lz4(data, size)
    info.chunks += 1
    info.uncompressed += size
    info.compressions.add(compression)
    if info.uncompressed > limits.max_file_bytes:
        raise ContainerError(f"chunks hold more than {limits.max_file_bytes} bytes "
                             "uncompressed, the most sbc reads from one file")


def _footer(f: IO[bytes], pos: int, size: int, body: bytes, info: ContainerInfo) -> None:
    summary_start, offset_start, crc = struct.unpack("<QQI", body)
    info.summary_crc = crc
    if pos + 9 + _FOOTER_BODY + len(MCAP_MAGIC) != size:
        raise ContainerError("bytes after the footer record (damaged or appended data)")
    if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise ContainerError("no end magic after the footer (truncated or damaged)")
    if summary_start and not (len(MCAP_MAGIC) <= summary_start <= pos):
        raise ContainerError("footer points to a summary outside the file")
    if offset_start and not (summary_start <= offset_start <= pos):
        raise ContainerError("footer points to summary offsets outside the summary")
    if crc:
        prefix = struct.pack("<BQQQ", _FOOTER, _FOOTER_BODY, summary_start, offset_start)
        value = 0
        if summary_start:
            f.seek(summary_start)
            value = zlib.crc32(f.read(pos - summary_start))
        if zlib.crc32(prefix, value) != crc:
            raise ContainerError("summary CRC does not match (the summary or footer was "
                                 "changed or damaged)")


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
    crc = zlib.crc32(MCAP_MAGIC)
    pos = len(MCAP_MAGIC)
    first = True
    while True:
        head = f.read(9)
        if len(head) < 9:
            raise ContainerError("truncated MCAP file (ends inside a record; the writer did "
                                 "not finish)")
        opcode, length = struct.unpack("<BQ", head)
        if first and opcode != _HEADER:
            raise ContainerError("the first record is not a header")
        first = False
        if length > size - pos - 9:
            raise ContainerError(f"record at byte {pos} claims {length} bytes, more than the "
                                 "file holds (truncated or damaged)")
        if length > limits.max_record_bytes:
            raise ContainerError(f"record at byte {pos} of {length} bytes, more than the "
                                 f"{limits.max_record_bytes} sbc reads")
        if opcode == _HEADER and pos == len(MCAP_MAGIC):
            body = f.read(length)
            b = _Body(body, "header")
            b.text()
            info.library = b.text()
            crc = zlib.crc32(body, zlib.crc32(head, crc))
            pos += 9 + length
            continue
        if opcode == _FOOTER:
            if length != _FOOTER_BODY:
                raise ContainerError("footer record of the wrong length")
            _footer(f, pos, size, f.read(length), info)
            break
        body = f.read(length)
        if info.data_crc is None:
            if opcode == _DATA_END:
                (value,) = struct.unpack("<I", _Body(body, "data end").take(4))
                info.data_crc = int(value)
                if value and value != crc:
                    raise ContainerError("data-section CRC does not match (a byte of the "
                                         "data, e.g. a metadata record, was changed)")
            else:
                crc = zlib.crc32(body, zlib.crc32(head, crc))
                _data_record(opcode, body, info, limits)
        pos += 9 + length
    f.seek(0)
    if info.data_crc is None:
        raise ContainerError("no data-end record (not a complete MCAP file)")
    return info


def _data_record(opcode: int, body: bytes, info: ContainerInfo, limits: Limits) -> Any:
    if opcode == _CHUNK:
        _chunk(body, info, limits)
    elif opcode == _METADATA:
        _metadata(body, info, limits)
