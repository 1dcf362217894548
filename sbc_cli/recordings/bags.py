"""Opening any foreign recording: MCAP files, ROS 2 bag folders, `.db3` files, ROS 1 bags.

`recording_kind(path)` tells what a path holds (from the file itself, not only
its name) and `open_recording(path, limits, types)` opens it as one
`sbc_cli.recordings.foreign.Recording` for the mapping reader:

- an MCAP file, and a ROS 2 bag folder (`metadata.yaml`) of MCAP storage,
  split or not, compressed per file or per message or not, go through
  mcap's readers with sbc's bounded walk (`sbc_cli.logs.reader.open_mcap`),
  the parts one at a time in the order metadata.yaml lists them;
- a `.db3` file (rosbag2's SQLite3 storage, the default of ROS 2 Humble and
  earlier), a bag folder of SQLite3 storage, and a ROS 1 `.bag` are read by
  sbc's own bounded readers (`sbc_cli.recordings.rosbag2`,
  `sbc_cli.recordings.ros1`) and deserialized by `rosbags`' type system,
  without a ROS installation. Messages are deserialized with the
  definitions the bag stores (ROS 1 bags and newer rosbag2 bags carry them;
  each type's definition is parsed once, however many connections use it),
  else rosbags' standard types of the bag's ROS distribution (Humble when
  the bag does not say), and the mapping's `[types]` for custom messages
  that a bag does not define (a Humble `.db3` stores none).

A bag's connections are matched to the mapping's topics by topic name
(each with the type its storage file records), never by QoS text. A bag
folder's metadata.yaml is what the recorder claims: where the messages read
disagree with its types or counts, the recording says so in `warnings`.
Every failure is a `LogReadError` naming the bag (and the part of a split
bag). This module owns the recognition of recordings and the deserializing
of ROS bags; it knows nothing of mappings or metrics.
"""

from __future__ import annotations

import re
import sqlite3
from collections.abc import Callable, Collection, Iterator, Mapping
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sbc_cli.files.discover import recording_kind
from sbc_cli.files.inflate import InflateError, MessageInflater
from sbc_cli.logs.container import Limits
from sbc_cli.logs.reader import LogReadError, McapSource, open_mcap
from sbc_cli.openfile import InputFileError, open_regular
from sbc_cli.recordings.foreign import McapRecording, Recording
from sbc_cli.recordings.ros1 import Ros1Bag, Ros1Error
from sbc_cli.recordings.ros2 import idl_sections
from sbc_cli.recordings.rosbag2 import (
    BagMetadata,
    Part,
    SqliteStorage,
    StorageError,
    TempSpace,
    claims_warnings,
    read_metadata,
    storage_problem,
)

__all__ = ["BagRecording", "Connection", "open_recording"]


@contextmanager
def open_recording(path: str | Path, limits: Limits | None = None,
                   types: Mapping[str, str] | None = None) -> Iterator[Recording]:
    """Open any foreign recording (module docstring); every failure is a LogReadError.

    `types` maps message type names to `.msg` definitions for custom types a
    bag does not define itself (the mapping's `[types]`).
    """
    p = Path(path)
    lim = limits or Limits()
    kind = recording_kind(p)
    if kind == "mcap":
        with open_mcap(p, limits=lim) as src:
            yield McapRecording(p, [src])
        return
    if kind is None:
        raise LogReadError(p, "neither an MCAP file, a ROS 2 bag (folder with metadata.yaml, "
                              ".db3) nor a ROS 1 bag")
    temp = TempSpace(p, lim)
    try:
        rec: McapRecording | BagRecording
        if kind == "bag":
            meta = read_metadata(p, lim)
            if meta.storage == "mcap":
                rec = McapRecording(p, [_mcap_part(p, part, meta, lim, temp)
                                        for part in meta.parts],
                                    message_codec="zstd" if meta.compression_mode == "message"
                                    else None, limits=lim)
            else:
                rec = BagRecording(p, [_sqlite_part(p, part, meta, lim, temp)
                                       for part in meta.parts], False, dict(types or {}), lim,
                                   meta.ros_distro, meta.compression_mode == "message")
            yield ClaimedRecording(rec, meta)
        elif kind == "db3":
            yield BagRecording(p, [_sqlite_part(p, None, None, lim, temp)], False,
                               dict(types or {}), lim)
        else:
            yield BagRecording(p, [_ros1_part(p, lim)], True, dict(types or {}), lim)
    finally:
        temp.close()


def meta_records(meta: BagMetadata) -> dict[str, dict[str, str]]:
    """rosbag2's `custom_data` (ROS 2 Iron and later) as a metadata record of that name."""
    return {"custom_data": dict(meta.custom_data)} if meta.custom_data else {}


# -- the parts of a bag, each opened when it is read

@dataclass(frozen=True)
class Connection:
    """A topic of one storage file as sbc reads it (a ROS 1 bag: one per publisher too)."""

    id: int
    topic: str
    msgtype: str
    definition: tuple[str, str] | None
    """(format "msg" or "idl", text) the file stores for the type, or None."""
    digest: str = ""
    encoding: str = "cdr"


@dataclass
class OpenPart:
    """An opened storage file: its connections and a reader of their messages."""

    label: str
    connections: list[Connection]
    read: Callable[[Collection[int]], Iterator[tuple[int, int, bytes]]]
    ros_distro: str = ""
    warnings: list[str] | None = None


PartOpener = Callable[[], AbstractContextManager[OpenPart]]


def _part_error(bag: Path, label: str | None, what: str, e: BaseException) -> LogReadError:
    if isinstance(e, LogReadError):
        return e if e.path == bag else LogReadError(bag, f"{label or e.path.name}: {e.problem}")
    problem = e.problem if isinstance(e, InputFileError) else storage_problem(e)
    if label is None:
        return LogReadError(bag, f"not a readable {what} ({problem})")
    return LogReadError(bag, f"{label}: not a readable {what} ({problem})")


def _sqlite_part(bag: Path, part: Part | None, meta: BagMetadata | None, limits: Limits,
                 temp: TempSpace) -> PartOpener:
    label = part.listed if part is not None else None

    @contextmanager
    def opened() -> Iterator[OpenPart]:
        path, inflated = (part.path if part is not None else bag), None
        try:
            if part is not None and meta is not None and meta.compression_mode == "file":
                path = inflated = temp.inflate(part, "sqlite3")
            storage = SqliteStorage(path, limits, temp, label=label or path.name)
        except (StorageError, sqlite3.Error, OSError, InputFileError, LogReadError) as e:
            if inflated is not None:
                temp.release(inflated)
            raise _part_error(bag, label, "ROS 2 SQLite3 bag", e) from None
        try:
            conns = [Connection(t.id, t.name, t.type, _sqlite_definition(storage, t.type),
                                encoding=t.serialization_format) for t in storage.topics]
            yield OpenPart(label or bag.name, conns, storage.messages, storage.ros_distro,
                           storage.warnings)
        finally:
            storage.close()
            if inflated is not None:
                temp.release(inflated)
    return opened


def _sqlite_definition(storage: SqliteStorage, msgtype: str) -> tuple[str, str] | None:
    got = storage.definitions.get(msgtype)
    if got is None:
        return None
    return ("msg" if got[0] == "ros2msg" else "idl", got[1])


def _ros1_part(bag: Path, limits: Limits) -> PartOpener:
    @contextmanager
    def opened() -> Iterator[OpenPart]:
        try:
            f = open_regular(bag)
        except InputFileError as e:
            raise LogReadError(bag, e.problem) from None
        with f:
            try:
                reader = Ros1Bag(f, limits)
            except (Ros1Error, OSError) as e:
                raise _part_error(bag, None, "ROS 1 bag", e) from None
            conns = [Connection(c.id, c.topic, c.msgtype, ("msg", c.msgdef) if c.msgdef
                                else None, c.md5sum, "ros1")
                     for c in reader.connections.values()]

            def read(ids: Collection[int]) -> Iterator[tuple[int, int, bytes]]:
                for conn, t, raw in reader.messages(ids):
                    yield conn.id, t, raw
            yield OpenPart(bag.name, conns, read)
    return opened


def _mcap_part(bag: Path, part: Part, meta: BagMetadata, limits: Limits, temp: TempSpace
               ) -> Callable[[], AbstractContextManager[McapSource]]:
    @contextmanager
    def opened() -> Iterator[McapSource]:
        path = temp.inflate(part, "mcap") if meta.compression_mode == "file" else part.path
        try:
            with open_mcap(path, limits=limits) as src:
                src.path = part.path
                yield src
        except LogReadError as e:
            if e.path == bag:
                raise
            raise LogReadError(bag, f"{part.listed[:80]}: {e.problem}") from None
        finally:
            if path != part.path:
                temp.release(path)
    return opened


# -- deserializing with rosbags' type system

class BagRecording:
    """A ROS bag (SQLite3 storage files or a ROS 1 bag), its messages deserialized by rosbags.

    The parts are opened one at a time, in order, when the messages are read;
    `topics` then holds every part's topics (`messages([])` opens every part and
    reads no message).
    """

    def __init__(self, path: Path, parts: list[PartOpener], ros1: bool, types: dict[str, str],
                 limits: Limits, ros_distro: str = "", message_compressed: bool = False):
        self.path, self.parts, self.ros1, self.extra_types = path, parts, ros1, types
        self.limits, self.ros_distro = limits, ros_distro
        self.inflater = MessageInflater(
            "zstd", limits.max_message_bytes, "inputs.max_message_bytes", limits.max_file_bytes,
            "inputs.max_file_bytes") if message_compressed else None
        self.warnings: list[str] = []
        self.counts: dict[str, dict[str, int]] = {}
        """topic -> type -> messages read."""
        self._topics: dict[str, str] = {}
        self._own: dict[str, Any] = {}
        self._digests: dict[str, str] = {}
        self._store: Any = None

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        return {}

    @property
    def topics(self) -> dict[str, str]:
        return dict(self._topics)

    def fail(self, problem: str) -> LogReadError:
        return LogReadError(self.path, problem)

    def messages(self, topics: Collection[str]) -> Iterator[tuple[str, int, Any]]:
        wanted = set(topics)
        for opener in self.parts:
            with opener() as part:
                self.warnings.extend(part.warnings or ())
                for c in part.connections:
                    self._topics.setdefault(c.topic, c.msgtype)
                conns = {c.id: c for c in part.connections if c.topic in wanted}
                if not conns:
                    continue
                self.ros_distro = self.ros_distro or part.ros_distro
                yield from self._read(part, conns)

    def _read(self, part: OpenPart, conns: dict[int, Connection]
              ) -> Iterator[tuple[str, int, Any]]:
        store = self._typestore(list(conns.values()))
        deserialize = store.deserialize_ros1 if self.ros1 else store.deserialize_cdr
        where = self._where(part)
        for cid, t, raw in self._raw(part, conns):
            c = conns[cid]
            if self.inflater is not None:
                try:
                    raw = self.inflater(raw)
                except InflateError as e:
                    raise self.fail(f"{where}a message compressed per message (zstd) {e}") \
                        from None
            try:
                obj = deserialize(raw, c.msgtype)
            except Exception as e:
                raise self.fail(f"{where}cannot decode a message on topic {c.topic} as "
                                f"{c.msgtype} ({_why(e)})") from None
            counts = self.counts.setdefault(c.topic, {})
            counts[c.msgtype] = counts.get(c.msgtype, 0) + 1
            yield c.topic, t, obj

    def _where(self, part: OpenPart) -> str:
        return "" if part.label == self.path.name else f"{part.label}: "

    def _raw(self, part: OpenPart, conns: dict[int, Connection]
             ) -> Iterator[tuple[int, int, bytes]]:
        """The part's raw messages on `conns`; what breaks while reading, in words."""
        where = self._where(part)
        try:
            yield from part.read(conns)
        except LogReadError:
            raise
        except (Ros1Error, StorageError) as e:
            raise self.fail(f"{where}damaged bag: {e}") from None
        except Exception as e:  # SQLite and the OS: a damaged bag found while reading
            raise self.fail(f"{where}damaged bag: reading its messages failed "
                            f"({storage_problem(e)})") from None

    def _typestore(self, conns: list[Connection]) -> Any:
        """The type store of `_registered`, refusing a connection whose type it lacks."""
        store = self._registered(conns)
        for c in conns:
            if c.msgtype not in store.fielddefs:
                raise self.fail(
                    f"topic {c.topic}: message type {c.msgtype} is neither defined in the bag "
                    f"nor one of rosbags' standard {'ROS 1' if self.ros1 else 'ROS 2'} types; "
                    "give its .msg definition in the mapping's [types] table")
        return store

    def _registered(self, conns: list[Connection]) -> Any:
        """rosbags' standard types of the bag's distribution, plus the mapping's `[types]`,
        plus the definitions the bag stores, which win where they differ; each type's
        definition is parsed once, whatever number of connections use it."""
        new = False
        for c in conns:
            if c.encoding not in ("cdr", "ros1"):
                raise self.fail(f"topic {c.topic}: serialization format {c.encoding[:40]!r} "
                                "(sbc reads cdr)")
            if c.msgtype in self._digests:
                if c.digest and self._digests[c.msgtype] not in ("", c.digest):
                    self._note_digests(c)
                continue
            self._digests[c.msgtype] = c.digest
            if c.definition is not None and c.definition[1].strip():
                self._own.update(self._parse(c))
                new = True
        if self._store is None or new:
            self._store = self._build()
        return self._store

    def _note_digests(self, c: Connection) -> None:
        note = (f"topic {c.topic}: connections of type {c.msgtype} with different definitions "
                f"(md5 {self._digests[c.msgtype][:12]} and {c.digest[:12]}); all are read "
                "with the first")
        if note not in self.warnings:
            self.warnings.append(note)

    def _parse(self, c: Connection) -> dict[str, Any]:
        from rosbags.typesys import get_types_from_idl, get_types_from_msg

        assert c.definition is not None
        fmt, text = c.definition
        try:
            if fmt == "msg":
                return dict(get_types_from_msg(text, c.msgtype))
            types: dict[str, Any] = {}
            for body in idl_sections(text):
                types.update(get_types_from_idl(body))
            return types
        except Exception as e:
            raise self.fail(f"topic {c.topic}: the bag's definition of {c.msgtype} cannot be "
                            f"parsed ({_why(e)})") from None

    def _build(self) -> Any:
        from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore

        own: dict[str, Any] = {}
        for name, text in self.extra_types.items():
            try:
                own.update(get_types_from_msg(text, name))
            except Exception as e:
                raise self.fail(f"the mapping's [types] definition of {name} cannot be parsed "
                                f"({_why(e)})") from None
        own.update(self._own)
        store = get_typestore(self._standard())
        try:
            # adds only what is missing: registering all ~400 standard types anew costs more
            # than reading a small bag
            store.register(own)
            return store
        except TypesysError:
            pass  # the bag defines a standard type otherwise: its own definitions are the truth
        except Exception as e:
            raise self.fail(f"the message definitions do not fit together ({_why(e)})") from None
        merged = get_typestore(Stores.EMPTY)
        try:
            merged.register({**get_typestore(self._standard()).fielddefs, **own})
        except Exception as e:
            raise self.fail(f"the message definitions do not fit together ({_why(e)})") from None
        return merged

    def _standard(self) -> Any:
        from rosbags.typesys import Stores

        if self.ros1:
            return Stores.ROS1_NOETIC
        distro = (self.ros_distro or "humble").lower()
        return getattr(Stores, f"ROS2_{re.sub(r'[^a-z]', '', distro).upper()}",
                       Stores.ROS2_HUMBLE)

    def survey(self, decode_first: int) -> Iterator[tuple[str, int, Any]]:
        """(topic, log time, message) of every message, part by part; only the first
        `decode_first` of each topic decoded (the others None, an undecodable one its
        LogReadError): what `sbc inspect` reads."""
        seen: dict[str, int] = {}
        for opener in self.parts:
            with opener() as part:
                self.warnings.extend(part.warnings or ())
                for c in part.connections:
                    self._topics.setdefault(c.topic, c.msgtype)
                self.ros_distro = self.ros_distro or part.ros_distro
                yield from self._survey_part(part, decode_first, seen)

    def _survey_part(self, part: OpenPart, decode_first: int, seen: dict[str, int]
                     ) -> Iterator[tuple[str, int, Any]]:
        conns = {c.id: c for c in part.connections}
        try:
            store: Any = self._registered(list(conns.values()))
        except LogReadError as e:
            store = e
        for cid, t, raw in self._raw(part, conns):
            c = conns[cid]
            n = seen[c.topic] = seen.get(c.topic, 0) + 1
            yield c.topic, t, self._decode_one(store, c, raw) if n <= decode_first else None

    def _decode_one(self, store: Any, c: Connection, raw: bytes) -> Any:
        if isinstance(store, LogReadError):
            return store
        if c.msgtype not in store.fielddefs:
            return self.fail(f"topic {c.topic}: message type {c.msgtype} is neither defined in "
                             "the bag nor a standard type (give its .msg in [types])")
        try:
            if self.inflater is not None:
                raw = self.inflater(raw)
            return (store.deserialize_ros1 if self.ros1 else store.deserialize_cdr)(
                raw, c.msgtype)
        except InflateError as e:
            return self.fail(f"topic {c.topic}: a message compressed per message (zstd) {e}")
        except Exception as e:
            return self.fail(f"topic {c.topic}: cannot decode as {c.msgtype} ({_why(e)})")


class ClaimedRecording:
    """A bag folder's recording, what it reads checked against its metadata.yaml's claims."""

    def __init__(self, inner: McapRecording | BagRecording, meta: BagMetadata):
        self.inner, self.meta = inner, meta
        self.path = inner.path
        self.warnings = inner.warnings
        self.warnings.extend(meta.warnings)

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        out = self.inner.metadata
        for name, rec in meta_records(self.meta).items():  # metadata.yaml's keys win
            out[name] = {**out.get(name, {}), **rec}
        return out

    @property
    def topics(self) -> dict[str, str]:
        return self.inner.topics

    def fail(self, problem: str) -> LogReadError:
        return self.inner.fail(problem)

    def survey(self, decode_first: int) -> Iterator[tuple[str, int, Any]]:
        yield from self.inner.survey(decode_first)

    def messages(self, topics: Collection[str]) -> Iterator[tuple[str, int, Any]]:
        wanted = list(topics)
        yield from self.inner.messages(wanted)
        self.warnings.extend(claims_warnings(self.meta, self.inner.counts, wanted))


def _why(e: BaseException) -> str:
    text = " ".join(str(e).split()) or type(e).__name__
    return text[:300]
