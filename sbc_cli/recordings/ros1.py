"""A bounded reader of ROS 1 bags (format 2.0), record by record.

A ROS 1 bag is a magic line, a bag header record, chunks of message records
(each chunk uncompressed, bz2 or lz4) with their index records, and at
`index_pos` the connection and chunk-info records. Every record is a header
(`name=value` fields) and a data block, each preceded by its length; sbc
reads the format itself, because rosbags' reader allocates whatever a
length claims, inflates chunks without a bound and asserts on a damaged
index. Here every length is checked before anything is read: against what
is left of the file (or chunk), a header against `max_metadata_bytes`, a
record against `max_record_bytes`, a message against `max_message_bytes`, a
chunk's uncompressed size against `max_chunk_bytes` and the chunks of the
whole bag against `max_file_bytes`; a chunk is inflated with
`sbc_cli.files.inflate`, which stops at its declared size; the connections
are bounded by `max_topics`. Messages are read by walking the chunks that
the chunk infos point at, in file order (the index records are not needed:
each message record names its connection and time). Every problem is a
`Ros1Error` with the byte offset. This module knows nothing of message
types or mappings.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from typing import BinaryIO

from sbc_cli.files.formats import ROS1_MAGIC
from sbc_cli.files.inflate import InflateError, inflate
from sbc_cli.logs.container import Limits

__all__ = ["Ros1Bag", "Ros1Connection", "Ros1Error"]

_MSGDATA, _BAGHEADER, _IDXDATA, _CHUNK, _CHUNK_INFO, _CONNECTION = 2, 3, 4, 5, 6, 7
_U32 = struct.Struct("<I")
_TIME = struct.Struct("<II")
_CODECS = {"none": None, "bz2": "bz2", "lz4": "lz4"}


class Ros1Error(ValueError):
    """The bag is not a sound ROS 1 bag; the message is the problem."""


@dataclass(frozen=True)
class Ros1Connection:
    """One connection (a topic and one publisher's type and definition)."""

    id: int
    topic: str
    msgtype: str
    """The type in ROS 2 spelling (`pkg/msg/Type`), as rosbags' types name it."""
    msgdef: str
    md5sum: str


def _fields(data: bytes | memoryview, where: str) -> dict[str, bytes]:
    """A record header's `name=value` fields."""
    out: dict[str, bytes] = {}
    pos, end = 0, len(data)
    while pos < end:
        if pos + 4 > end:
            raise Ros1Error(f"{where}: a header field's length is cut off")
        (n,) = _U32.unpack_from(data, pos)
        pos += 4
        if n > end - pos:
            raise Ros1Error(f"{where}: a header field claims {n} bytes, more than the header "
                            "holds")
        name, sep, value = bytes(data[pos:pos + n]).partition(b"=")
        if not sep:
            raise Ros1Error(f"{where}: a header field without '='")
        out[name.decode("latin-1")] = value
        pos += n
    return out


def _u(fields: dict[str, bytes], name: str, size: int, where: str) -> int:
    raw = fields.get(name)
    if raw is None or len(raw) != size:
        raise Ros1Error(f"{where}: no {size * 8}-bit field {name!r}")
    return int.from_bytes(raw, "little")


def _time(fields: dict[str, bytes], name: str, where: str) -> int:
    raw = fields.get(name)
    if raw is None or len(raw) != 8:
        raise Ros1Error(f"{where}: no time field {name!r}")
    sec, nsec = struct.unpack("<II", raw)
    return int(sec) * 1_000_000_000 + int(nsec)


def _text(fields: dict[str, bytes], name: str, where: str) -> str:
    raw = fields.get(name)
    if raw is None:
        raise Ros1Error(f"{where}: no field {name!r}")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise Ros1Error(f"{where}: field {name!r} is not UTF-8 text") from None


def _ros2_type(name: str) -> str:
    parts = name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


def _topic(name: str) -> str:
    """A topic name with repeated slashes collapsed (as rosbags normalizes it)."""
    return ("/" if name.startswith("/") else "") + "/".join(p for p in name.split("/") if p)


class Ros1Bag:
    """An open ROS 1 bag: its connections, and its messages read chunk by chunk."""

    def __init__(self, f: BinaryIO, limits: Limits):
        self.f, self.limits = f, limits
        self.size = os.fstat(f.fileno()).st_size
        self.connections: dict[int, Ros1Connection] = {}
        self.chunk_positions: list[int] = []
        self.span: tuple[int, int] | None = None
        """(first, last) message time in ns, from the chunk infos; None without messages."""
        self._open()

    # -- the file's records
    def _record(self, pos: int) -> tuple[dict[str, bytes], int, int]:
        """(header fields, data offset, data length) of the record at `pos`."""
        where = f"record at byte {pos}"
        self.f.seek(pos)
        head = self.f.read(4)
        if len(head) < 4:
            raise Ros1Error(f"{where}: the bag ends there (truncated)")
        (n,) = _U32.unpack(head)
        if n > self.size - pos - 4:
            raise Ros1Error(f"{where}: its header claims {n} bytes, more than the file holds "
                            "(truncated or damaged)")
        if n > self.limits.max_metadata_bytes:
            raise Ros1Error(f"{where}: a header of {n} bytes, more than the "
                            f"{self.limits.max_metadata_bytes} sbc reads "
                            "(inputs.max_metadata_bytes)")
        fields = _fields(self.f.read(n), where)
        raw = self.f.read(4)
        if len(raw) < 4:
            raise Ros1Error(f"{where}: the bag ends inside it (truncated)")
        (size,) = _U32.unpack(raw)
        data = pos + 8 + n
        if size > self.size - data:
            raise Ros1Error(f"{where}: its data claims {size} bytes, more than the file holds "
                            "(truncated or damaged)")
        if size > self.limits.max_record_bytes:
            raise Ros1Error(f"{where}: {size} bytes of data, more than the "
                            f"{self.limits.max_record_bytes} sbc reads "
                            "(inputs.max_record_bytes)")
        return fields, data, size

    def _op(self, fields: dict[str, bytes], where: str) -> int:
        return _u(fields, "op", 1, where)

    def _open(self) -> None:
        self.f.seek(0)
        if self.f.read(len(ROS1_MAGIC)) != ROS1_MAGIC:
            raise Ros1Error("its first line is not '#ROSBAG V2.0' (not a ROS 1 bag of "
                            "format 2.0)")
        pos = len(ROS1_MAGIC)
        fields, _, _ = self._record(pos)
        where = f"bag header at byte {pos}"
        if self._op(fields, where) != _BAGHEADER:
            raise Ros1Error(f"{where}: the first record is not a bag header")
        if fields.get("encryptor"):
            raise Ros1Error("the bag is encrypted (sbc reads unencrypted bags)")
        index_pos = _u(fields, "index_pos", 8, where)
        conn_count = _u(fields, "conn_count", 4, where)
        chunk_count = _u(fields, "chunk_count", 4, where)
        if index_pos == 0:
            raise Ros1Error("the bag is not indexed (the recorder did not close it); "
                            "reindex it with `rosbag reindex` before reading")
        if conn_count > self.limits.max_topics:
            raise Ros1Error(f"{conn_count} connections, more than the "
                            f"{self.limits.max_topics} sbc reads (inputs.max_topics)")
        if not len(ROS1_MAGIC) < index_pos <= self.size:
            raise Ros1Error(f"the bag header's index position {index_pos} lies outside the "
                            f"file of {self.size} bytes (damaged)")
        self._index(index_pos, conn_count, chunk_count)

    def _index(self, pos: int, conn_count: int, chunk_count: int) -> None:
        """The connection and chunk-info records at the end of the bag."""
        for _ in range(conn_count):
            fields, data, size = self._record(pos)
            self._connection(fields, data, size, f"index record at byte {pos}")
            pos = data + size
        chunks: set[int] = set()
        for _ in range(chunk_count):
            fields, data, size = self._record(pos)
            where = f"index record at byte {pos}"
            if self._op(fields, where) != _CHUNK_INFO:
                raise Ros1Error(f"{where}: expected a chunk info record (damaged index)")
            chunk = _u(fields, "chunk_pos", 8, where)
            if not len(ROS1_MAGIC) < chunk < self.size:
                raise Ros1Error(f"{where}: points at byte {chunk}, outside the file")
            chunks.add(chunk)
            if _u(fields, "count", 4, where):
                start, end = _time(fields, "start_time", where), _time(fields, "end_time", where)
                self.span = (start, end) if self.span is None else (
                    min(self.span[0], start), max(self.span[1], end))
            pos = data + size
        self.chunk_positions = sorted(chunks)

    def _connection(self, fields: dict[str, bytes], data: int, size: int, where: str) -> None:
        if self._op(fields, where) != _CONNECTION:
            raise Ros1Error(f"{where}: expected a connection record (damaged index)")
        conn = _u(fields, "conn", 4, where)
        self.f.seek(data)
        inner = _fields(self.f.read(size), where)
        topic = _topic(_text(fields, "topic", where))
        msgtype = _ros2_type(_text(inner, "type", where))
        known = self.connections.get(conn)
        if known is not None and (known.topic, known.msgtype) != (topic, msgtype):
            raise Ros1Error(f"{where}: connection {conn} is defined twice, as {known.topic} "
                            f"({known.msgtype}) and as {topic} ({msgtype})")
        self.connections[conn] = Ros1Connection(
            conn, topic, msgtype, _text(inner, "message_definition", where)
            if "message_definition" in inner else "", _text(inner, "md5sum", where)
            if "md5sum" in inner else "")

    # -- messages
    def messages(self, wanted: Collection[int]) -> Iterator[tuple[Ros1Connection, int, bytes]]:
        """(connection, time ns, raw message) of the wanted connections, chunk by chunk."""
        ids = set(wanted)
        inflated = 0
        for pos in self.chunk_positions:
            fields, data, size = self._record(pos)
            where = f"chunk at byte {pos}"
            if self._op(fields, where) != _CHUNK:
                raise Ros1Error(f"a chunk info points at byte {pos}, which is not a chunk "
                                "(damaged index)")
            body = self._chunk(fields, data, size, where)
            inflated += len(body)
            if inflated > self.limits.max_file_bytes:
                raise Ros1Error(f"its chunks hold more than {self.limits.max_file_bytes} bytes "
                                "uncompressed, the most sbc reads from one file "
                                "(inputs.max_file_bytes)")
            yield from self._chunk_messages(body, ids, where)

    def _chunk(self, fields: dict[str, bytes], data: int, size: int, where: str) -> bytes:
        compression = _text(fields, "compression", where)
        if compression not in _CODECS:
            raise Ros1Error(f"{where}: compression {compression[:40]!r} (sbc reads none, bz2 "
                            "and lz4)")
        claimed = _u(fields, "size", 4, where)
        if claimed > self.limits.max_chunk_bytes:
            raise Ros1Error(f"{where}: claims {claimed} bytes uncompressed, more than the "
                            f"{self.limits.max_chunk_bytes} sbc decompresses "
                            "(inputs.max_chunk_bytes): a damaged size or a decompression bomb")
        self.f.seek(data)
        raw = self.f.read(size)
        codec = _CODECS[compression]
        if codec is None:
            if claimed != size:
                raise Ros1Error(f"{where}: an uncompressed chunk of {size} bytes claims "
                                f"{claimed}")
            return raw
        try:
            return inflate(raw, codec, self.limits.max_chunk_bytes, "inputs.max_chunk_bytes",
                           expected=claimed)
        except InflateError as e:
            raise Ros1Error(f"{where} ({compression}): {e}") from None

    def _chunk_messages(self, body: bytes, ids: set[int], where: str
                        ) -> Iterator[tuple[Ros1Connection, int, bytes]]:
        pos, end = 0, len(body)
        limit = self.limits.max_message_bytes
        while pos < end:
            if end - pos < 4:
                raise Ros1Error(f"{where}, record at byte {pos} of the chunk: cut off")
            (n,) = _U32.unpack_from(body, pos)
            if n > end - pos - 8:
                raise Ros1Error(f"{where}, record at byte {pos} of the chunk: its header claims "
                                f"{n} bytes, more than the chunk holds")
            op, conn_id, stamp = _message_header(body, pos + 4, pos + 4 + n)
            (size,) = _U32.unpack_from(body, pos + 4 + n)
            data = pos + 8 + n
            if size > end - data:
                raise Ros1Error(f"{where}, record at byte {pos} of the chunk: its data claims "
                                f"{size} bytes, more than the chunk holds")
            if op == _MSGDATA:
                at = f"{where}, record at byte {pos} of the chunk"
                conn = self.connections.get(conn_id)
                if conn is None or stamp < 0:
                    raise Ros1Error(f"{at}: a message on connection {conn_id}, which the index "
                                    "does not define" if conn_id >= 0 and stamp >= 0 else
                                    f"{at}: a message without its conn or time field")
                if conn_id in ids:
                    if size > limit:
                        raise Ros1Error(f"{at}: a message of {size} bytes on {conn.topic}, more "
                                        f"than the {limit} sbc reads (inputs.max_message_bytes)")
                    yield conn, stamp, body[data:data + size]
            elif op < 0:
                raise Ros1Error(f"{where}, record at byte {pos} of the chunk: no 8-bit field 'op'")
            pos = data + size


def _message_header(body: bytes, pos: int, end: int) -> tuple[int, int, int]:
    """(op, conn, time ns) of a record header inside a chunk (-1 for a field it lacks): the
    fields a message record has, read without building the header (chunks hold millions)."""
    op = conn = stamp = -1
    while pos < end:
        if pos + 4 > end:
            raise Ros1Error(f"a header field's length at byte {pos} of the chunk is cut off")
        (n,) = _U32.unpack_from(body, pos)
        pos += 4
        if n > end - pos:
            raise Ros1Error(f"a header field at byte {pos} of the chunk claims {n} bytes, more "
                            "than the header holds")
        if n == 4 and body.startswith(b"op=", pos):
            op = body[pos + 3]
        elif n == 9 and body.startswith(b"conn=", pos):
            (conn,) = _U32.unpack_from(body, pos + 5)
        elif n == 13 and body.startswith(b"time=", pos):
            sec, nsec = _TIME.unpack_from(body, pos + 5)
            stamp = sec * 1_000_000_000 + nsec
        pos += n
    return op, conn, stamp
