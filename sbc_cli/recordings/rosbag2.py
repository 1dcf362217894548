"""rosbag2 bag folders as their recorder wrote them: metadata.yaml, SQLite3 storage, compression.

sbc reads rosbag2's public structure itself rather than through rosbags'
reader, which reads metadata.yaml without bounds, inflates per-file
compression into a temporary folder without a limit and per-message
compression in memory without one, opens SQLite3 files `immutable` (so a
write-ahead log the recorder left is ignored) and matches the database's
topics to metadata.yaml's by their QoS text (so a bag whose two files spell
an infinite duration differently reads as empty). Here:

- `read_metadata(folder, limits)` reads metadata.yaml (a regular file of at
  most `max_metadata_bytes`, YAML with at most `max_yaml_aliases` aliases
  and `max_yaml_depth` levels), checks each field's type, and lists the
  storage files as written (a name listed twice is read once, with a
  warning; at most `max_parts`). Its topics and counts are what the
  recorder claims; the storage files are the truth.
- `SqliteStorage` opens one `.db3` read-only. It refuses what rosbag2 never
  writes and a reader would pay for (a view or virtual table instead of a
  table, generated columns, more than `max_topics` topics); a database with
  a write-ahead log (`-wal`) or a rollback journal beside it is copied with
  it into a private temporary folder and read there, so what the recorder
  committed is read and the bag folder is left untouched. A message longer
  than `max_message_bytes` is refused before it is read.
- `TempSpace` is that private temporary folder: every file sbc writes there
  (a copied database, a part inflated from per-file compression) counts
  against `max_temp_bytes` and the folder's free space, and is removed as
  soon as the part is read.
- `claims_warnings` compares what was read with metadata.yaml's types and
  counts.

Every failure is a `LogReadError` naming the bag (and the part). This module
knows nothing of message types, mappings or metrics.
"""

from __future__ import annotations

import shutil
import sqlite3
import tempfile
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any
from urllib.parse import quote

from sbc_cli.files.formats import BAG_INFO_KEY, BAG_METADATA, MCAP_MAGIC, SQLITE_MAGIC
from sbc_cli.files.inflate import InflateError, inflate_file
from sbc_cli.logs.container import Limits
from sbc_cli.logs.reader import LogReadError
from sbc_cli.openfile import InputFileError, check_regular, open_regular, os_problem, read_text
from sbc_cli.recordings.yamltree import YamlError, as_int, as_text, yaml_tree

__all__ = ["BagMetadata", "Part", "SqliteStorage", "StorageError", "TempSpace", "Topic",
           "claims_warnings", "read_metadata", "storage_problem"]

STORAGES = ("sqlite3", "mcap")
COMPRESSION_MODES = ("", "none", "file", "message")
KNOWN_VERSION = 9
"""The newest metadata.yaml version sbc was written for (rosbag2 of ROS 2 Jazzy and later)."""


@dataclass(frozen=True)
class Part:
    """One storage file of a bag: its name as metadata.yaml writes it, and where it is."""

    listed: str
    path: Path


@dataclass
class BagMetadata:
    """What a bag folder's metadata.yaml says."""

    version: int
    """0 when metadata.yaml does not say (sbc reads every version the same way)."""
    storage: str
    parts: list[Part]
    compression_mode: str = ""
    """"", "file" or "message"."""
    compression_format: str = ""
    ros_distro: str = ""
    custom_data: dict[str, str] = field(default_factory=dict)
    topics: dict[str, dict[str, int]] = field(default_factory=dict)
    """topic -> type -> message count, as metadata.yaml claims them."""
    warnings: list[str] = field(default_factory=list)


def _field(info: dict[str, Any], key: str, where: str) -> str:
    raw = info.get(key)
    if raw is None:
        return ""
    text = as_text(raw)
    if text is None:
        raise LogReadError(where, f"its {BAG_METADATA}: {key} is a "
                                  f"{'list' if isinstance(raw, list) else 'mapping'}, not text")
    return text


def _load(folder: Path, limits: Limits) -> dict[str, Any]:
    path = folder / BAG_METADATA
    try:
        text = read_text(path, limits.max_metadata_bytes, "inputs.max_metadata_bytes",
                         what="a metadata.yaml")
        data = yaml_tree(text, limits.max_yaml_aliases, limits.max_yaml_depth)
    except InputFileError as e:
        raise LogReadError(folder, f"its {BAG_METADATA}: {e.problem}") from None
    except YamlError as e:
        raise LogReadError(folder, f"its {BAG_METADATA} is {e}" if str(e).startswith("not ")
                           else f"its {BAG_METADATA}: {e}") from None
    info = data.get(BAG_INFO_KEY) if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise LogReadError(folder, f"its {BAG_METADATA} has no '{BAG_INFO_KEY}' table")
    return info


def read_metadata(folder: Path, limits: Limits) -> BagMetadata:
    """A bag folder's metadata.yaml, every field type-checked (module docstring)."""
    info = _load(folder, limits)
    version = as_int(info.get("version")) if "version" in info else 0
    if version is None or version < 0:
        raise LogReadError(folder, f"its {BAG_METADATA}: version is not a whole number")
    storage = _field(info, "storage_identifier", str(folder)) or "sqlite3"
    if storage not in STORAGES:
        raise LogReadError(folder, f"its {BAG_METADATA} names the storage {storage[:40]!r} "
                                   f"(sbc reads {' and '.join(STORAGES)})")
    mode = _field(info, "compression_mode", str(folder)).lower()
    fmt = _field(info, "compression_format", str(folder)).lower()
    if mode not in COMPRESSION_MODES:
        raise LogReadError(folder, f"its {BAG_METADATA} names the compression mode "
                                   f"{mode[:40]!r} (rosbag2 writes file or message)")
    mode = "" if mode == "none" else mode
    if mode and fmt != "zstd":
        raise LogReadError(folder, f"its {BAG_METADATA} names the compression format "
                                   f"{fmt[:40]!r} (rosbag2 writes zstd)")
    meta = BagMetadata(version, storage, [], mode, fmt if mode else "",
                       _field(info, "ros_distro", str(folder)))
    if version > KNOWN_VERSION:
        meta.warnings.append(f"its {BAG_METADATA} is of version {version}, newer than the "
                             f"{KNOWN_VERSION} sbc knows; read as version {KNOWN_VERSION}")
    meta.parts = _parts(folder, info.get("relative_file_paths"), limits, meta.warnings)
    meta.custom_data = _custom(info.get("custom_data"))
    meta.topics = _topics(folder, info.get("topics_with_message_count"), limits)
    return meta


def _parts(folder: Path, names: Any, limits: Limits, warnings: list[str]) -> list[Part]:
    """The storage files, in the order listed; a name listed twice is read once."""
    if not isinstance(names, list) or not names:
        raise LogReadError(folder, f"its {BAG_METADATA} lists no storage files "
                                   "(relative_file_paths)")
    if len(names) > limits.max_parts:
        raise LogReadError(folder, f"its {BAG_METADATA} lists {len(names)} storage files, more "
                                   f"than the {limits.max_parts} sbc reads (inputs.max_parts)")
    parts: list[Part] = []
    seen: dict[str, str] = {}
    for raw in names:
        listed = as_text(raw)
        if not listed:
            raise LogReadError(folder, f"its {BAG_METADATA} lists a storage file that is not "
                                       "a name (relative_file_paths)")
        # rosbag2 before metadata version 4 wrote the bag folder's name in front of each
        # file; only the file name counts, so no entry can reach outside the folder
        name = PurePath(listed).name
        if name in ("", ".", ".."):
            raise LogReadError(folder, f"its {BAG_METADATA} lists {listed[:80]}, which names "
                                       "no file")
        if name in seen:
            also = f" (also as {seen[name][:80]})" if seen[name] != listed else ""
            warnings.append(f"its {BAG_METADATA} lists {listed[:80]} twice{also}; the file is "
                            "read once")
            continue
        seen[name] = listed
        parts.append(Part(listed, folder / name))
    for part in parts:
        try:
            check_regular(part.path)
        except InputFileError as e:
            lists = f"its {BAG_METADATA} lists {part.listed[:80]}"
            if e.problem != "no such file":
                raise LogReadError(folder, f"{lists}: {e.problem}") from None
            if part.path.name != part.listed:
                raise LogReadError(folder, f"{lists}, which is not in the bag folder (sbc looks "
                                           f"for {part.path.name[:80]} there: metadata.yaml "
                                           "names a bag's files by name)") from None
            raise LogReadError(folder, f"{lists}, which is not in the bag folder (a split bag "
                                       "with a part missing?)") from None
    return parts


def _custom(custom: Any) -> dict[str, str]:
    """rosbag2's `custom_data` (metadata version 6 and later): text values only."""
    if not isinstance(custom, dict):
        return {}
    out = {}
    for key, value in custom.items():
        text = as_text(value)
        if text is not None:
            out[str(key)] = text
    return out


def _topics(folder: Path, entries: Any, limits: Limits) -> dict[str, dict[str, int]]:
    """topic -> type -> count from `topics_with_message_count` (entries without a name or
    type are left out: they are only compared with what is read)."""
    if not isinstance(entries, list):
        return {}
    if len(entries) > limits.max_topics:
        raise LogReadError(folder, f"its {BAG_METADATA} lists {len(entries)} topics, more than "
                                   f"the {limits.max_topics} sbc reads (inputs.max_topics)")
    out: dict[str, dict[str, int]] = {}
    for entry in entries:
        tm = entry.get("topic_metadata") if isinstance(entry, dict) else None
        if not isinstance(tm, dict):
            continue
        name, typ = as_text(tm.get("name")), as_text(tm.get("type"))
        count = as_int(entry.get("message_count"))
        if name and typ:
            types = out.setdefault(name, {})
            types[typ] = types.get(typ, 0) + (count or 0)
    return out


def claims_warnings(meta: BagMetadata, read: dict[str, dict[str, int]],
                    topics: Collection[str]) -> list[str]:
    """Where what was read on `topics` (topic -> type -> count) disagrees with metadata.yaml."""
    out = []
    for topic in topics:
        claimed, got = meta.topics.get(topic), read.get(topic, {})
        if claimed is None:
            if got:
                out.append(f"topic {topic} is not listed in its {BAG_METADATA} but its storage "
                           f"files hold {sum(got.values())} message(s) on it")
            continue
        stored = {t for t in got if t not in claimed}
        if stored:
            out.append(f"topic {topic}: its {BAG_METADATA} gives the type "
                       f"{', '.join(sorted(claimed))} but the storage files "
                       f"{', '.join(sorted(stored))}; read as the storage files say")
        n_claimed, n_got = sum(claimed.values()), sum(got.values())
        if n_claimed != n_got:
            out.append(f"topic {topic}: its {BAG_METADATA} counts {n_claimed} message(s), the "
                       f"storage files hold {n_got}"
                       + (" (the recorder did not finish, or a part is missing)"
                          if n_got < n_claimed else ""))
    return out


class TempSpace:
    """A private temporary folder whose files count against `max_temp_bytes` and free space."""

    def __init__(self, bag: Path, limits: Limits):
        self.bag, self.limits = bag, limits
        self._dir: tempfile.TemporaryDirectory[str] | None = None
        self.used = 0

    def _folder(self) -> Path:
        if self._dir is None:
            self._dir = tempfile.TemporaryDirectory(prefix="sbc-bag-")
        return Path(self._dir.name)

    def _room(self) -> tuple[int, str]:
        """The bytes sbc may still write, and the bound that says so."""
        free = shutil.disk_usage(self._folder()).free
        left = self.limits.max_temp_bytes - self.used
        if free < left:
            return free, f"the {free} bytes free in the temporary folder {self._folder().parent}" \
                         " (set TMPDIR to one with more room)"
        return left, f"the {self.limits.max_temp_bytes} bytes sbc writes to temporary files " \
                     "(inputs.max_temp_bytes)"

    def inflate(self, part: Part, storage: str) -> Path:
        """A file-compressed part inflated into the folder (removed by `release`)."""
        room, bound = self._room()
        out = self._folder() / (Path(part.path.name).stem or "part")
        magic, what = ((SQLITE_MAGIC, "an SQLite3 database") if storage == "sqlite3"
                       else (MCAP_MAGIC, "an MCAP file"))
        try:
            with open_regular(part.path) as src, open(out, "wb") as dst:
                self.used += inflate_file(src, dst, "zstd", room, "inputs.max_temp_bytes",
                                          magic, what)
        except InflateError as e:
            self.release(out)
            text = str(e).replace(f"the {room} bytes sbc decompresses (inputs.max_temp_bytes)",
                                  bound)
            raise LogReadError(self.bag, f"{part.listed[:80]} (file-compressed): {text}") \
                from None
        except InputFileError as e:
            self.release(out)
            raise LogReadError(self.bag, f"{part.listed[:80]}: {e.problem}") from None
        except OSError as e:
            self.release(out)
            raise LogReadError(self.bag, f"{part.listed[:80]}: cannot inflate it into the "
                                         f"temporary folder ({os_problem(e)})") from None
        return out

    def copy(self, db: Path, extras: list[Path]) -> Path:
        """A database and its log or journal copied into the folder (removed by `release`)."""
        room, bound = self._room()
        need = sum(p.stat().st_size for p in [db, *extras])
        if need > room:
            raise LogReadError(self.bag, f"{db.name}: reading it with its "
                                         f"{', '.join(p.name for p in extras)} needs a copy of "
                                         f"{need} bytes, more than {bound}")
        where = self._folder() / db.name
        try:
            for p in [db, *extras]:
                with open_regular(p) as src, open(where.parent / p.name, "wb") as dst:
                    shutil.copyfileobj(src, dst, 1 << 20)
        except (OSError, InputFileError) as e:
            for p in [db, *extras]:
                self.release(where.parent / p.name)
            why = e.problem if isinstance(e, InputFileError) else os_problem(e)
            raise LogReadError(self.bag, f"{db.name}: cannot copy it to read its "
                                         f"write-ahead log ({why})") from None
        self.used += need
        return where

    def release(self, path: Path) -> None:
        """Remove a file sbc wrote here (and SQLite's files beside it)."""
        for p in (path, path.with_name(path.name + "-wal"), path.with_name(path.name + "-shm"),
                  path.with_name(path.name + "-journal")):
            try:
                size = p.stat().st_size
                p.unlink()
                self.used = max(0, self.used - size)
            except OSError:
                pass

    def close(self) -> None:
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None
            self.used = 0


class StorageError(ValueError):
    """A storage file that is not a sound rosbag2 database; the message is the problem."""


@dataclass(frozen=True)
class Topic:
    """One row of a storage file's topics table."""

    id: int
    name: str
    type: str
    serialization_format: str


_TABLES = {"topics": ("id", "name", "type", "serialization_format"),
           "messages": ("id", "topic_id", "timestamp", "data")}


class SqliteStorage:
    """One rosbag2 SQLite3 storage file, read-only (module docstring)."""

    def __init__(self, path: Path, limits: Limits, temp: TempSpace | None = None,
                 label: str | None = None):
        self.path, self.limits, self.label = path, limits, label or path.name
        self.warnings: list[str] = []
        self.topics: list[Topic] = []
        self.definitions: dict[str, tuple[str, str]] = {}
        """type -> (encoding, text) of the definitions the file stores (schema 4 and later)."""
        self.ros_distro = ""
        self._copy: Path | None = None
        self._temp = temp
        self.con = self._connect()
        try:
            self._check_tables()
            self._read_topics()
        except BaseException:
            self.close()
            raise

    def fail(self, problem: str) -> StorageError:
        return StorageError(problem)

    def _connect(self) -> sqlite3.Connection:
        check_regular(self.path)
        logs = [p for p in (self.path.with_name(self.path.name + "-wal"),
                            self.path.with_name(self.path.name + "-journal"))
                if p.is_file() and p.stat().st_size > 0]
        if logs:
            if self._temp is None:
                raise self.fail(f"has a {'write-ahead log' if 'wal' in logs[0].name else 'journal'}"
                                f" {logs[0].name} that sbc can read only through a copy")
            self._copy = self._temp.copy(self.path, logs)
            what = ("write-ahead log" if logs[0].name.endswith("-wal")
                    else "rollback journal")
            self.warnings.append(f"{self.label}: read with its {what} {logs[0].name} "
                                 f"({logs[0].stat().st_size} bytes not yet in the database: "
                                 "the recorder did not close the bag)")
            con = sqlite3.connect(str(self._copy), check_same_thread=False)
        else:
            con = sqlite3.connect(f"file:{quote(str(self.path.resolve()))}?mode=ro&immutable=1",
                                  uri=True, check_same_thread=False)
        if hasattr(con, "setlimit"):  # Python 3.11 and later
            con.setlimit(sqlite3.SQLITE_LIMIT_LENGTH,
                         min(max(self.limits.max_message_bytes, self.limits.max_metadata_bytes)
                             + 1024, 2**31 - 1))
        con.execute("PRAGMA query_only = 1")
        return con

    def _check_tables(self) -> None:
        rows = dict(self.con.execute(
            "SELECT name, type || ' ' || coalesce(sql, '') FROM sqlite_master "
            "WHERE name IN ('topics', 'messages', 'schema', 'message_definitions')"))
        missing = [t for t in _TABLES if t not in rows]
        if missing:
            raise self.fail(f"database missing tables ({', '.join(missing)}): not a rosbag2 "
                            "database")
        for name, decl in rows.items():
            kind, _, sql = decl.partition(" ")
            if kind != "table" or sql.upper().lstrip().startswith("CREATE VIRTUAL"):
                raise self.fail(f"its {name} is a {'virtual table' if kind == 'table' else kind}"
                                ", not a table (rosbag2 writes tables)")
            cols = {r[1]: r[6] for r in self.con.execute(f"PRAGMA table_xinfo({name})")}
            generated = sorted(c for c, hidden in cols.items() if hidden)
            if generated:
                raise self.fail(f"its {name} table has generated columns "
                                f"({', '.join(generated)[:80]}); rosbag2 writes none, and "
                                "reading them runs whatever they compute")
            lack = [c for c in _TABLES.get(name, ()) if c not in cols]
            if lack:
                raise self.fail(f"its {name} table has no column {lack[0]} (not a rosbag2 "
                                "database)")
        self._optional = set(rows) - set(_TABLES)

    def _read_topics(self) -> None:
        (n,) = self.con.execute("SELECT count(*) FROM topics").fetchone()
        if n > self.limits.max_topics:
            raise self.fail(f"{n} topics, more than the {self.limits.max_topics} sbc reads "
                            "(inputs.max_topics)")
        for row in self.con.execute("SELECT id, name, type, serialization_format FROM topics "
                                    "ORDER BY id"):
            if not (isinstance(row[0], int) and all(isinstance(v, str) for v in row[1:])):
                raise self.fail(f"its topics table has a row that is not (id, name, type, "
                                f"format) text: {str(row)[:80]}")
            self.topics.append(Topic(*row))
        if "schema" in self._optional:
            row = self.con.execute("SELECT * FROM schema LIMIT 1").fetchone()
            if row is not None and len(row) > 1 and isinstance(row[1], str):
                self.ros_distro = row[1][:40]
        if "message_definitions" in self._optional:
            self._read_definitions()

    def _read_definitions(self) -> None:
        limit = self.limits.max_metadata_bytes
        (n,) = self.con.execute("SELECT count(*) FROM message_definitions").fetchone()
        if n > self.limits.max_topics:
            raise self.fail(f"{n} message definitions, more than the {self.limits.max_topics} "
                            "sbc reads (inputs.max_topics)")
        for typ, size in self.con.execute(
                "SELECT topic_type, length(encoded_message_definition) "
                "FROM message_definitions ORDER BY id"):
            if isinstance(size, int) and size > limit:
                raise self.fail(f"the message definition of {str(typ)[:80]} has {size} bytes, "
                                f"more than the {limit} sbc reads (inputs.max_metadata_bytes)")
        for typ, enc, text in self.con.execute(
                "SELECT topic_type, encoding, encoded_message_definition "
                "FROM message_definitions ORDER BY id"):
            if (isinstance(typ, str) and enc in ("ros2msg", "ros2idl") and isinstance(text, str)
                    and text.strip()):
                self.definitions.setdefault(typ, (enc, text))

    def messages(self, ids: Collection[int]) -> Iterator[tuple[int, int, bytes]]:
        """(topic id, timestamp ns, data) of the messages on `ids`, in the order recorded."""
        if not ids:
            return
        limit = self.limits.max_message_bytes
        marks = ",".join("?" * len(ids))
        rows = self.con.execute(
            "SELECT topic_id, timestamp, CASE WHEN length(data) <= ? THEN data END, length(data)"
            f" FROM messages NOT INDEXED WHERE topic_id IN ({marks}) ORDER BY rowid",
            (limit, *sorted(ids)))
        for tid, stamp, data, size in rows:
            if data is None:
                if isinstance(size, int) and size > limit:
                    raise self.fail(f"a message of {size} bytes, more than the {limit} sbc "
                                    "reads (inputs.max_message_bytes)")
                raise self.fail("a message without data (NULL)")
            if not isinstance(data, bytes) or not isinstance(stamp, int):
                raise self.fail("a message whose data is not a blob or whose timestamp is not "
                                "an integer (not a rosbag2 database)")
            yield tid, stamp, data

    def close(self) -> None:
        con, self.con = getattr(self, "con", None), None  # type: ignore[assignment]
        if con is not None:
            con.close()
        if self._copy is not None and self._temp is not None:
            self._temp.release(self._copy)
            for p in self._copy.parent.glob(self._copy.name + "*"):
                self._temp.release(p)
            self._copy = None


def storage_problem(e: BaseException) -> str:
    """An SQLite or OS failure in words."""
    if isinstance(e, OSError):
        return os_problem(e)
    text = " ".join(str(e).split()) or type(e).__name__
    return text[:300]
