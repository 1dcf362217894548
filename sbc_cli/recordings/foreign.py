"""Any foreign recording as one stream of decoded messages, for the mapping reader.

A `Recording` is what `sbc_cli.recordings.mapping` reads: a path, its metadata
records, its topics (topic -> type or schema name) and `messages(topics)`,
which yields `(topic, log time in ns, decoded message)` in the recording's
own order. `McapRecording` is one MCAP file, or the files of a split bag in
order, read with mcap's readers (`sbc_cli.logs.reader.open_mcap`) and
decoded by encoding: CDR with `ros2msg` schemas (`mcap_ros2`, from the
definitions stored in the file), JSON, protobuf (`mcap_protobuf`, from the
file descriptor set stored in the file, as the Foxglove SDK writes it), and
ROS 1 messages or CDR with `ros2idl` schemas (`rosbags`, from the
definition stored in the schema).
ROS bags that are not MCAP (SQLite3, ROS 1) are read by `sbc_cli.recordings.bags`.
This module owns the decoding of MCAP messages; it knows nothing of
mappings, metrics or the CLI.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from typing import Any, Protocol

from mcap.records import Channel, Schema
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

from sbc_cli.errors import LogError
from sbc_cli.logs.reader import LogReadError, McapSource
from sbc_cli.recordings.ros2 import missing_dependencies

__all__ = ["McapRecording", "Recording"]


class Recording(Protocol):
    """A foreign recording as the mapping reader sees it."""

    path: Path

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        """Metadata records: name -> key -> value (MCAP metadata records)."""
        ...

    @property
    def topics(self) -> dict[str, str]:
        """topic -> message type or schema name (complete once `messages` has run)."""
        ...

    def fail(self, problem: str) -> LogReadError:
        """A LogReadError naming this recording."""
        ...

    def messages(self, topics: Collection[str]) -> Iterator[tuple[str, int, Any]]:
        """(topic, log time ns, decoded message) of every message on `topics`."""
        ...

    def survey(self, decode_first: int) -> Iterator[tuple[str, int, Any]]:
        """(topic, log time ns, message) of every message; the first `decode_first` of each
        topic decoded, the rest None, an undecodable one its LogReadError."""
        ...


class McapRecording:
    """One or more opened MCAP files (the parts of a split bag, in order) as one recording."""

    def __init__(self, path: Path, parts: list[McapSource],
                 extra: dict[str, dict[str, str]] | None = None):
        self.path = path
        self.parts = parts
        self.extra = extra or {}
        """Records from outside the files (a bag folder's metadata.yaml `custom_data`)."""
        self._ros2 = Ros2DecoderFactory()
        self._protobuf = ProtobufDecoderFactory()

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        out: dict[str, dict[str, str]] = dict(self.extra)
        for part in self.parts:  # a record repeated in a later part keeps the first's keys
            for name, rec in part.metadata.items():
                out[name] = {**rec, **out.get(name, {})}
        return out

    @property
    def topics(self) -> dict[str, str]:
        out: dict[str, str] = {}
        for part in self.parts:
            for topic, name in part.topics.items():
                out[topic] = out.get(topic) or name
        return out

    def fail(self, problem: str) -> LogReadError:
        return LogReadError(self.path, problem)

    def _fail(self, part: McapSource, problem: str) -> LogReadError:
        if part.path == self.path:
            return LogReadError(self.path, problem)
        return LogReadError(self.path, f"{part.path.name}: {problem}")

    def messages(self, topics: Collection[str]) -> Iterator[tuple[str, int, Any]]:
        wanted = list(topics)
        for part in self.parts:
            decoders: dict[int, Callable[[bytes], Any]] = {}
            try:
                for schema, channel, message in part.reader.iter_messages(
                        topics=wanted, log_time_order=False):
                    dec = decoders.get(channel.id)
                    if dec is None:
                        dec = decoders[channel.id] = self._decoder(part, channel, schema)
                    try:
                        obj = dec(message.data)
                    except Exception as e:
                        raise self._fail(part, _schema_problem(channel.topic, schema, e)) \
                            from None
                    yield channel.topic, message.log_time, obj
            except LogReadError as e:
                if e.path == self.path:
                    raise
                raise self._fail(part, e.problem) from None

    def survey(self, decode_first: int) -> Iterator[tuple[str, int, Any]]:
        """(topic, log time, message) of every message, in file order; only the first
        `decode_first` of each topic are decoded (the others are None, a message that cannot
        be decoded its LogReadError): what `sbc inspect` reads."""
        for part in self.parts:
            decoders: dict[int, Callable[[bytes], Any] | LogReadError] = {}
            seen: dict[str, int] = {}
            for schema, channel, message in part.reader.iter_messages(log_time_order=False):
                n = seen[channel.topic] = seen.get(channel.topic, 0) + 1
                obj: Any = None
                if n <= decode_first:
                    if channel.id not in decoders:
                        try:
                            decoders[channel.id] = self._decoder(part, channel, schema)
                        except LogReadError as e:
                            decoders[channel.id] = e
                    dec = decoders[channel.id]
                    try:
                        obj = dec if isinstance(dec, LogReadError) else dec(message.data)
                    except Exception as e:
                        obj = self._fail(part, _schema_problem(channel.topic, schema, e))
                yield channel.topic, message.log_time, obj

    def _decoder(self, part: McapSource, channel: Channel, schema: Schema | None
                 ) -> Callable[[bytes], Any]:
        enc = channel.message_encoding
        if enc == "json":
            return json.loads
        if schema is not None and schema.encoding == "ros2msg" and not schema.data.strip():
            raise self._fail(part, f"cannot decode topic {channel.topic}: its schema "
                                   f"{schema.name!r} (id {schema.id}) is empty; the file holds "
                                   "no message definition for it")
        try:
            dec = (self._ros2.decoder_for(enc, schema) or self._protobuf.decoder_for(enc, schema)
                   or _rosbags_decoder(enc, schema))
        except LogError:
            raise
        except Exception as e:
            raise self._fail(part, _schema_problem(channel.topic, schema, e)) from None
        if dec is None:
            sch = f"{schema.encoding!r}" if schema is not None else "none"
            raise self._fail(part, (
                f"cannot decode topic {channel.topic}: message encoding {enc!r} with schema "
                f"encoding {sch} (supported: cdr with ros2msg or ros2idl schemas, ros1 with "
                "ros1msg schemas, json, protobuf)"))
        return dec


def _rosbags_decoder(enc: str, schema: Schema | None) -> Callable[[bytes], Any] | None:
    """ROS 1 messages (`ros1` with `ros1msg` schemas, as `mcap convert` of a ROS 1 bag writes
    them) and CDR with `ros2idl` schemas, which mcap_ros2 does not read, deserialized by
    rosbags from the definition stored in the schema; None for any other encoding."""
    if schema is None or (enc, schema.encoding) not in (("ros1", "ros1msg"),
                                                         ("cdr", "ros2idl")):
        return None
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    parts = schema.name.split("/")
    name = f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else schema.name
    text = schema.data.decode("utf-8")
    if enc == "ros1":
        types = get_types_from_msg(text, name)
    else:  # rosbag2 joins a type's IDL and its dependencies' with "IDL: name" separators
        types = {}
        for section in re.split(r"^=+\s*$", text, flags=re.M):
            body = re.sub(r"^\s*IDL: \S+\s*$", "", section, count=1, flags=re.M)
            if body.strip():
                types.update(get_types_from_idl(body))
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    if name not in store.fielddefs:
        raise ValueError(f"the schema does not define {name}")
    if enc == "ros1":
        return lambda data: store.deserialize_ros1(data, name)
    return lambda data: store.deserialize_cdr(data, name)


def _schema_problem(topic: str, schema: Schema | None, e: Exception) -> str:
    """Why a topic's messages cannot be decoded, naming the schema and what it lacks."""
    if schema is not None and schema.encoding == "ros2msg":
        try:
            lack = missing_dependencies(schema.name, schema.data.decode("utf-8"))
        except UnicodeDecodeError:
            return f"cannot decode topic {topic}: schema {schema.name!r} is not UTF-8 text"
        if lack:
            return (f"cannot decode topic {topic}: the message definition of schema "
                    f"{schema.name!r} lacks the type(s) {', '.join(lack)} it uses (the "
                    "recorder stored an incomplete definition)")
    name = repr(schema.name) if schema is not None else "(none)"
    return f"cannot decode a message on topic {topic} with schema {name} " \
           f"({type(e).__name__}: {e})"
