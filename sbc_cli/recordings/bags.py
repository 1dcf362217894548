"""Opening any foreign recording: MCAP files, ROS 2 bag folders, `.db3` files, ROS 1 bags.

`recording_kind(path)` tells what a path holds (from the file itself, not only
its name) and `open_recording(path, limits, types)` opens it as one
`sbc_cli.recordings.foreign.Recording` for the mapping reader:

- an MCAP file, and a ROS 2 bag folder (`metadata.yaml`) of MCAP storage,
  split or not, go through mcap's readers with sbc's bounded walk
  (`sbc_cli.logs.reader.open_mcap`), the parts in the order metadata.yaml
  lists them;
- a `.db3` file (rosbag2's SQLite3 storage, the default of ROS 2 Humble and
  earlier), a bag folder of SQLite3 storage or of per-file or per-message
  compression, and a ROS 1 `.bag` go through the `rosbags` library, which
  reads all of them without a ROS installation. Messages are deserialized
  with the definitions the bag stores (ROS 1 bags and newer rosbag2 bags
  carry them), else rosbags' standard types of the bag's ROS distribution
  (Humble when the bag does not say), and the mapping's `[types]` for custom
  messages that a bag does not define (a Humble `.db3` stores none).

Every failure is a `LogReadError` naming the bag. This module owns the
recognition of recordings and the rosbags side; it knows nothing of
mappings or metrics.
"""

from __future__ import annotations

import re
from collections.abc import Collection, Iterator, Mapping
from contextlib import ExitStack, contextmanager, suppress
from pathlib import Path, PurePath
from typing import Any

from sbc_cli.files.discover import recording_kind
from sbc_cli.files.formats import BAG_INFO_KEY, BAG_METADATA
from sbc_cli.logs.container import Limits
from sbc_cli.logs.reader import LogReadError, open_mcap
from sbc_cli.recordings.foreign import McapRecording, Recording

__all__ = ["RosbagsRecording", "open_recording"]

_MAX_METADATA_YAML = 1 << 24
"""A metadata.yaml lists topics and files: megabytes at the most."""


@contextmanager
def open_recording(path: str | Path, limits: Limits | None = None,
                   types: Mapping[str, str] | None = None) -> Iterator[Recording]:
    """Open any foreign recording (module docstring); every failure is a LogReadError.

    `types` maps message type names to `.msg` definitions for custom types a
    bag does not define itself (the mapping's `[types]`).
    """
    p = Path(path)
    kind = recording_kind(p)
    if kind == "mcap":
        with open_mcap(p, limits=limits) as src:
            yield McapRecording(p, [src])
        return
    if kind is None:
        raise LogReadError(p, "neither an MCAP file, a ROS 2 bag (folder with metadata.yaml, "
                              ".db3) nor a ROS 1 bag")
    if kind == "bag":
        meta = _bag_metadata(p)
        files = _bag_files(p, meta)
        if meta.get("storage_identifier") == "mcap" and not _compressed(meta):
            with ExitStack() as stack:
                parts = []
                for f in files:
                    try:
                        parts.append(stack.enter_context(open_mcap(f, limits=limits)))
                    except LogReadError as e:
                        raise LogReadError(p, f"{f.name}: {e.problem}") from None
                yield McapRecording(p, parts, _custom_data(meta.get("custom_data")))
            return
    with _rosbags_reader(p, kind) as reader:
        yield RosbagsRecording(p, reader, kind == "ros1", dict(types or {}))


def _bag_metadata(folder: Path) -> dict[str, Any]:
    """The `rosbag2_bagfile_information` table of a bag folder's metadata.yaml."""
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError

    where = BAG_METADATA
    try:
        if (folder / BAG_METADATA).stat().st_size > _MAX_METADATA_YAML:
            raise LogReadError(folder, f"its {where} is larger than the "
                                       f"{_MAX_METADATA_YAML} bytes sbc reads")
        data = YAML(typ="safe").load((folder / BAG_METADATA).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise LogReadError(folder, f"cannot read its {where} ({e})") from None
    except YAMLError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise LogReadError(folder, f"its {where} is not valid YAML ({first})") from None
    info = data.get(BAG_INFO_KEY) if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise LogReadError(folder, f"its {where} has no '{BAG_INFO_KEY}' table")
    return info


def _custom_data(custom: Any) -> dict[str, dict[str, str]]:
    """rosbag2's `custom_data` (ROS 2 Iron and later) as a metadata record of that name."""
    if not isinstance(custom, dict):
        return {}
    # rosbag2 writes strings; anything nested (YAML aliases can nest without bound) is skipped
    plain = {str(k): str(v) for k, v in custom.items()
             if isinstance(k, (str, int, float)) and isinstance(v, (str, int, float))}
    return {"custom_data": plain} if plain else {}


def _compressed(meta: dict[str, Any]) -> bool:
    return str(meta.get("compression_mode") or "none").lower() not in ("", "none")


def _bag_files(folder: Path, meta: dict[str, Any]) -> list[Path]:
    """The storage files metadata.yaml lists, in order; one that is missing is an error."""
    names = meta.get("relative_file_paths")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise LogReadError(folder, f"its {BAG_METADATA} lists no storage files "
                                   "(relative_file_paths)")
    files = [folder / PurePath(n).name for n in names]
    for f in files:
        if not f.is_file():
            raise LogReadError(folder, f"its {BAG_METADATA} lists {f.name}, which is not in "
                                       "the bag folder (a split bag with a part missing?)")
    return files


@contextmanager
def _rosbags_reader(path: Path, kind: str) -> Iterator[Any]:
    """An opened rosbags reader; its failures (any type it raises) as one LogReadError."""
    from rosbags.rosbag1 import Reader as Ros1Reader
    from rosbags.rosbag2 import Reader as Ros2Reader

    what = {"bag": "ROS 2 bag", "db3": "ROS 2 SQLite3 bag", "ros1": "ROS 1 bag"}[kind]
    try:
        reader = Ros1Reader(path) if kind == "ros1" else Ros2Reader(_as_db3(path, kind))
        reader.open()
    except LogReadError:
        raise
    except Exception as e:  # rosbags, apsw and the OS each raise their own types
        raise LogReadError(path, f"not a readable {what} ({_why(e)})") from None
    try:
        yield reader
    finally:
        with suppress(Exception):  # closing after a failure must not hide the failure
            reader.close()


def _as_db3(path: Path, kind: str) -> Path:
    """rosbags picks its storage from the suffix: a SQLite3 bag file named otherwise is
    refused with that advice rather than guessed at."""
    if kind == "db3" and path.suffix.lower() != ".db3":
        raise LogReadError(path, "an SQLite3 file without the .db3 suffix; rename it to .db3 "
                                 "to read it as a ROS 2 bag")
    return path


def _why(e: BaseException) -> str:
    text = " ".join(str(e).split()) or type(e).__name__
    return text[:300]


class RosbagsRecording:
    """A ROS bag opened with rosbags, its messages deserialized on the way out."""

    def __init__(self, path: Path, reader: Any, ros1: bool, types: dict[str, str]):
        self.path, self.reader, self.ros1, self.extra_types = path, reader, ros1, types
        self._store: Any = None

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        """rosbag2's `custom_data` as a record of that name; ROS 1 bags have none."""
        storage = getattr(self.reader, "storage", None)
        return _custom_data(getattr(getattr(storage, "metadata", None), "custom", None))

    @property
    def topics(self) -> dict[str, str]:
        return {c.topic: c.msgtype for c in self.reader.connections}

    def fail(self, problem: str) -> LogReadError:
        return LogReadError(self.path, problem)

    def _typestore(self, connections: list[Any]) -> Any:
        """rosbags' standard types of the bag's distribution, plus the mapping's `[types]`,
        plus the definitions the bag stores, which win where they differ."""
        from rosbags.interfaces import MessageDefinitionFormat
        from rosbags.typesys import (
            Stores,
            TypesysError,
            get_types_from_idl,
            get_types_from_msg,
            get_typestore,
        )

        own: dict[str, Any] = {}
        for name, text in self.extra_types.items():
            try:
                own.update(get_types_from_msg(text, name))
            except Exception as e:
                raise self.fail(f"the mapping's [types] definition of {name} cannot be parsed "
                                f"({_why(e)})") from None
        for c in connections:
            fmt, text = c.msgdef.format, c.msgdef.data
            if fmt == MessageDefinitionFormat.NONE or not text:
                continue
            try:
                if fmt == MessageDefinitionFormat.MSG:
                    own.update(get_types_from_msg(text, c.msgtype))
                else:
                    own.update(get_types_from_idl(text))
            except Exception as e:
                raise self.fail(f"topic {c.topic}: the bag's definition of {c.msgtype} cannot "
                                f"be parsed ({_why(e)})") from None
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
        distro = str(getattr(self.reader, "ros_distro", None) or "humble").lower()
        return getattr(Stores, f"ROS2_{re.sub(r'[^a-z]', '', distro).upper()}",
                       Stores.ROS2_HUMBLE)

    def survey(self, decode_first: int) -> Iterator[tuple[str, int, Any]]:
        """(topic, log time, message) of every message; only the first `decode_first` of
        each topic decoded (others None, an undecodable one its LogReadError): `sbc inspect`."""
        try:
            store: Any = self._typestore(list(self.reader.connections))
        except LogReadError as e:
            store = e
        seen: dict[str, int] = {}
        deserialize = None if isinstance(store, LogReadError) else \
            store.deserialize_ros1 if self.ros1 else store.deserialize_cdr
        for conn, t, raw in self.reader.messages():
            n = seen[conn.topic] = seen.get(conn.topic, 0) + 1
            obj: Any = None
            if n <= decode_first:
                if deserialize is None:
                    obj = store
                elif conn.msgtype not in store.fielddefs:
                    obj = self.fail(f"message type {conn.msgtype} is neither defined in the bag "
                                    "nor a standard type (give its .msg in [types])")
                else:
                    try:
                        obj = deserialize(raw, conn.msgtype)
                    except Exception as e:
                        obj = self.fail(f"cannot decode as {conn.msgtype} ({_why(e)})")
            yield conn.topic, int(t), obj

    def messages(self, topics: Collection[str]) -> Iterator[tuple[str, int, Any]]:
        wanted = set(topics)
        conns = [c for c in self.reader.connections if c.topic in wanted]
        if not conns:
            return
        store = self._typestore(conns)
        for c in conns:
            if c.msgtype not in store.fielddefs:
                raise self.fail(
                    f"topic {c.topic}: message type {c.msgtype} is neither defined in the bag "
                    f"nor one of rosbags' standard {'ROS 1' if self.ros1 else 'ROS 2'} types; "
                    "give its .msg definition in the mapping's [types] table")
        deserialize = store.deserialize_ros1 if self.ros1 else store.deserialize_cdr
        try:
            it = self.reader.messages(connections=conns)
            for conn, t, raw in it:
                try:
                    obj = deserialize(raw, conn.msgtype)
                except Exception as e:
                    raise self.fail(f"cannot decode a message on topic {conn.topic} as "
                                    f"{conn.msgtype} ({_why(e)})") from None
                yield conn.topic, int(t), obj
        except LogReadError:
            raise
        except Exception as e:  # rosbags, apsw, zstd: a damaged bag found while reading
            raise self.fail(f"damaged bag: reading its messages failed ({_why(e)})") from None
