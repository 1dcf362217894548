"""A run folder's `manifest.json`: reading it, writing it, verifying the logs against it.

The manifest is the run's record (docs/robustness.md): what was planned
(`planned`, one entry per log with its relative path) and what was written
(`written`, each log's path, size and SHA-256, with what it holds). A log
is used only when it is in `written` and its bytes still hash to the
recorded SHA-256; every other log file in the folder is named: changed
(hash differs), unplanned (not in `planned`), unrecorded (planned but not
recorded as written: an older or interrupted run), and every recorded log
that is gone is named as missing.

A sweep's manifest (format version 2, docs/log-format.md) is two files:
`manifest.json`, the header (the plan's options, config, calibration,
whether the run is complete), written when the run starts and when it ends
or stops, and `manifest.jsonl`, the record: one JSON line per planned log,
then one per written log, appended as units finish (never rewritten while
the run goes on) and compacted (sorted by path, each log once) when it ends.
A record cut short by `kill -9` loses at most its unfinished last line. The
record is read only when a caller asks for the plan or the written logs
(`Manifest.planned`, `Manifest.written`, `iter_written`), so a reader of the
header alone (a manifest named as an input) holds nothing per log. Version 1
(everything in `manifest.json`) and experiment sessions' manifests are read
as before. This module owns the manifest files and the verification; it must
not read what is inside a log.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, NamedTuple

from sbc_cli.errors import LogError, OutputError
from sbc_cli.files.atomic import AtomicFile, write_json
from sbc_cli.files.formats import LOG_SUFFIX, MANIFEST_NAME
from sbc_cli.openfile import InputFileError, open_regular, read_regular

__all__ = [
    "MANIFEST_FORMAT",
    "MANIFEST_VERSION",
    "MAX_MANIFEST_BYTES",
    "RECORD_NAME",
    "SESSION_FORMAT",
    "Manifest",
    "WrittenLog",
    "ManifestError",
    "RunCheck",
    "append_record",
    "compact_record",
    "log_entry",
    "read_manifest",
    "run_logs_on_disk",
    "sha256_file",
    "verify_run",
    "write_manifest",
    "write_record",
]

MANIFEST_FORMAT = "sbc-sweep"
"""The `format` of a sweep's manifest (sbc simulate, merge, reproduce, evaluate)."""
SESSION_FORMAT = "sbc-experiment-session"
"""The `format` of an experiment session's manifest (sbc experiment)."""
FORMAT_KEYS: dict[str, tuple[str, str]] = {
    MANIFEST_FORMAT: ("planned", "written"),
    SESSION_FORMAT: ("order", "done"),
}
"""Manifest formats sbc verifies -> (key of the plan, key of the record of written logs)."""
MAX_MANIFEST_BYTES = 256 * 2**20
"""A manifest larger than this is refused (a 100-set sweep's header is about 5 KB; a
version-1 manifest with every log in it was 14 MB)."""
MANIFEST_VERSION = "2"
"""The `format_version` of the sweep manifests sbc writes: a header and its record."""
RECORD_NAME = "manifest.jsonl"
"""The record of a version-2 sweep manifest, beside `manifest.json`: one JSON line per
planned log (`{"planned": entry}`), then one per written log (`{"written": entry}`)."""

_SHA = re.compile(r"^[0-9a-f]{64}$")


class ManifestError(LogError):
    """A manifest that cannot be read or is not one of sbc's run manifests.

    `foreign` is True when the file is valid JSON of another format (not a run
    manifest at all, so its folder is an ordinary folder).
    """

    def __init__(self, path: Path, problem: str, foreign: bool = False):
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem
        self.foreign = foreign

    def __reduce__(self) -> tuple[type, tuple[Path, str, bool]]:
        return type(self), (self.path, self.problem, self.foreign)


def sha256_file(path: Path) -> str:
    """SHA-256 of a file's bytes, read in blocks."""
    h = hashlib.sha256()
    with open_regular(path) as f:
        while block := f.read(1 << 20):
            h.update(block)
    return h.hexdigest()


def log_entry(folder: Path, rel: str, **fields: Any) -> dict[str, Any]:
    """A `written` entry for the log `folder/rel`: path, size, SHA-256 and `fields`."""
    p = folder / rel
    return {"path": rel, **fields, "size": p.stat().st_size, "sha256": sha256_file(p)}


def _safe_rel(rel: Any) -> str | None:
    """A relative POSIX path that stays inside the run folder, or None."""
    if not isinstance(rel, str) or not rel or "\\" in rel or "\x00" in rel:
        return None
    pp = PurePosixPath(rel)
    if pp.is_absolute() or any(part in ("", ".", "..") for part in rel.split("/")):
        return None
    return str(pp)


class WrittenLog(NamedTuple):
    """What a manifest records of one written log that checking the folder needs."""

    size: int
    sha256: str
    outcomes: int | None
    """The number of approaches (outcomes) recorded for the log; None when not recorded."""

    @classmethod
    def of(cls, entry: dict[str, Any]) -> WrittenLog:
        """The compact form of one `written` entry (already checked by `read_manifest`)."""
        outcomes = entry.get("outcomes")
        return cls(int(entry["size"]), str(entry["sha256"]),
                   len(outcomes) if isinstance(outcomes, list) else None)


class Manifest:
    """A read manifest: the header document, and the plan and record of written logs.

    Attributes:
        path: the manifest file.
        data: the header (a version-1 manifest: the whole document).
    """

    def __init__(self, path: Path, data: dict[str, Any], planned: list[str] | None = None,
                 written: dict[str, dict[str, Any]] | None = None):
        self.path, self.data = path, data
        self._planned, self._written = planned, written
        self._index: dict[str, WrittenLog] | None = None

    @property
    def folder(self) -> Path:
        """The run folder the manifest describes."""
        return self.path.parent

    @property
    def record(self) -> Path | None:
        """The record file of a version-2 sweep manifest (None: everything is in `data`)."""
        return self.path.with_name(RECORD_NAME) if _has_record(self.data) else None

    @property
    def planned(self) -> list[str]:
        """The planned logs' relative paths, in plan order."""
        if self._planned is None:
            self._planned = [e["path"] for e in self.iter_planned()]
        return self._planned

    @property
    def written(self) -> dict[str, dict[str, Any]]:
        """Relative path -> `written` entry of every log recorded as written."""
        if self._written is None:
            self._written = {e["path"]: e for e in self.iter_written()}
        return self._written

    @property
    def written_index(self) -> dict[str, WrittenLog]:
        """Relative path -> size, SHA-256 and outcome count of every log recorded as written.

        What checking a run folder needs, kept in a few hundred bytes per log: a
        1,000-set sweep records 108,000 logs, whose whole `written` entries (tracking
        summaries, outcomes) would take about 700 MB as Python objects.
        """
        if self._index is None:
            self._index = {e["path"]: WrittenLog.of(e) for e in self.iter_written()}
        return self._index

    def iter_planned(self) -> Iterator[dict[str, Any]]:
        """The planned entries in plan order (read from the record, not kept)."""
        return self._entries("planned")

    def iter_written(self) -> Iterator[dict[str, Any]]:
        """The written entries in record order (read from the record, not kept)."""
        if self._written is not None:
            return iter(self._written.values())
        return self._entries("written")

    def _entries(self, kind: str) -> Iterator[dict[str, Any]]:
        """The header's list of `kind` entries (version 1), or the record's lines of it."""
        if self.record is None:
            keys = FORMAT_KEYS.get(str(self.data.get("format")), ("planned", "written"))
            yield from self.data.get(keys[("planned", "written").index(kind)], [])
            return
        for k, entry in _record_lines(self.record, self.path):
            if k == kind:
                yield entry

    @property
    def complete(self) -> bool:
        """True when every planned log is recorded as written."""
        return bool(self.planned) and all(p in self.written for p in self.planned)


def _has_record(data: dict[str, Any]) -> bool:
    return data.get("format") == MANIFEST_FORMAT and data.get("format_version") == \
        MANIFEST_VERSION


def _entries(path: Path, data: dict[str, Any], key: str) -> list[dict[str, Any]]:
    items = data.get(key, [])
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise ManifestError(path, f"'{key}' is not a list of objects")
    return items


def _record_lines(record: Path, manifest: Path) -> Iterator[tuple[str, dict[str, Any]]]:
    """("planned" or "written", entry) for every line of a record; a last line without its
    newline (a writer stopped mid-line by kill -9) is left out.

    Raises:
        ManifestError: the record cannot be read or a line is not one entry.
    """
    try:
        f = open_regular(record)
    except InputFileError as e:
        raise ManifestError(manifest, f"cannot read its record {record.name} "
                                      f"({e.problem})") from None
    with f:
        for n, line in enumerate(f, 1):
            if not line.endswith(b"\n"):
                return
            try:
                obj = json.loads(line)
            except ValueError:
                raise ManifestError(manifest, f"{record.name} line {n} is not JSON") from None
            if not (isinstance(obj, dict) and len(obj) == 1):
                raise ManifestError(manifest, f"{record.name} line {n} is not one entry")
            (kind, entry), = obj.items()
            if kind not in ("planned", "written") or not isinstance(entry, dict):
                raise ManifestError(manifest, f"{record.name} line {n} is neither a planned "
                                              "nor a written entry")
            yield kind, entry


def _check_planned(p: Path, item: dict[str, Any]) -> str:
    rel = _safe_rel(item.get("path"))
    if rel is None:
        raise ManifestError(p, f"planned entry with an unsafe path {item.get('path')!r}")
    return rel


def _check_written(p: Path, item: dict[str, Any]) -> str:
    rel = _safe_rel(item.get("path"))
    if rel is None:
        raise ManifestError(p, f"written entry with an unsafe path {item.get('path')!r}")
    sha, nbytes = item.get("sha256"), item.get("size")
    if not isinstance(sha, str) or not _SHA.match(sha):
        raise ManifestError(p, f"written entry {rel} has no valid SHA-256")
    if isinstance(nbytes, bool) or not isinstance(nbytes, int) or nbytes < 0:
        raise ManifestError(p, f"written entry {rel} has no valid size")
    return rel


def _load_header(p: Path) -> dict[str, Any]:
    try:
        data = json.loads(read_regular(p, MAX_MANIFEST_BYTES, None).decode("utf-8"))
    except InputFileError as e:
        raise ManifestError(p, f"cannot read the manifest: {e.problem}") from None
    except UnicodeDecodeError:
        raise ManifestError(p, "manifest is not UTF-8 text") from None
    except RecursionError:
        raise ManifestError(p, "manifest JSON is nested too deeply") from None
    except ValueError as e:
        raise ManifestError(p, f"manifest is not valid JSON ({e})") from None
    return data  # type: ignore[no-any-return]


def read_manifest(path: str | Path) -> Manifest:
    """Read and check a manifest (a version-2 sweep's record is checked, not kept).

    Raises:
        ManifestError: unreadable, too large, not JSON, not a sweep manifest, or an
            entry with an unsafe path or no valid SHA-256.
    """
    p = Path(path)
    data = _load_header(p)
    keys = FORMAT_KEYS.get(str(data.get("format"))) if isinstance(data, dict) else None
    if keys is None:
        raise ManifestError(p, f"not an sbc run manifest (format is not one of "
                               f"{', '.join(FORMAT_KEYS)})", foreign=True)
    if _has_record(data):
        seen: set[str] = set()
        for kind, item in _record_lines(p.with_name(RECORD_NAME), p):
            if kind == "planned":
                _check_planned(p, item)
                continue
            rel = _check_written(p, item)
            if rel in seen:
                raise ManifestError(p, f"log {rel} is recorded as written twice")
            seen.add(rel)
        return Manifest(p, data)
    planned = [_check_planned(p, item) for item in _entries(p, data, keys[0])]
    written: dict[str, dict[str, Any]] = {}
    for item in _entries(p, data, keys[1]):
        rel = _check_written(p, item)
        if rel in written:
            raise ManifestError(p, f"log {rel} is recorded as written twice")
        written[rel] = item
    return Manifest(p, data, planned, written)


def write_manifest(path: Path, doc: dict[str, Any]) -> Path:
    """Write a manifest atomically (the whole document, replacing the old one): a version-2
    sweep's header, or a version-1 or session manifest with its entries."""
    return write_json(path, doc, indent=1)


def _line(kind: str, entry: dict[str, Any]) -> bytes:
    return (json.dumps({kind: entry}, separators=(",", ":"), allow_nan=False) + "\n").encode()


def write_record(path: Path, planned: Iterable[dict[str, Any]],
                 written: Iterable[dict[str, Any]] = ()) -> Path:
    """Write a record atomically: the planned entries, then the written ones, streamed."""
    with AtomicFile(path, "wb") as f:
        for kind, entries in (("planned", planned), ("written", written)):
            buf: list[bytes] = []
            for e in entries:
                buf.append(_line(kind, e))
                if len(buf) >= 4096:
                    f.write(b"".join(buf))
                    buf.clear()
            f.write(b"".join(buf))
    return path


def append_record(path: Path, written: Sequence[dict[str, Any]]) -> None:
    """Append written entries to a record in one write, synced (the run's progress).

    Raises:
        OutputError: the record cannot be written.
    """
    data = b"".join(_line("written", e) for e in written)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as e:
        raise OutputError(path, e.strerror or str(e)) from None


def compact_record(path: Path) -> int:
    """Rewrite a record with its written entries sorted by path, each log once (its last
    entry), and a torn last line dropped; returns the number of written entries.

    Only each written line's path and place are held, not the entries.
    """
    places: dict[str, tuple[int, int]] = {}
    planned_end = 0
    with open(path, "rb") as f:
        offset = 0
        for line in f:
            if not line.endswith(b"\n"):
                break
            if line.startswith(b'{"planned":'):
                planned_end = offset + len(line)
            else:
                places[json.loads(line)["written"]["path"]] = (offset, len(line))
            offset += len(line)
        with AtomicFile(path, "wb") as out:
            f.seek(0)
            out.write(f.read(planned_end))
            for rel in sorted(places):
                start, n = places[rel]
                f.seek(start)
                out.write(f.read(n))
    return len(places)


def run_logs_on_disk(folder: Path) -> list[Path]:
    """Every non-hidden `*.mcap` (or dangling link named so) under a folder, sorted by parts.

    Symbolic links to folders are not followed, so a link loop cannot make
    the walk endless.
    """
    found: list[Path] = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        base = Path(root)
        found.extend(base / n for n in files
                     if n.lower().endswith(LOG_SUFFIX) and not n.startswith("."))
        # a dangling link to a file shows up among dirs on some systems; os.walk lists it
        # in files, so nothing more is needed here
    return sorted(found, key=lambda f: f.relative_to(folder).parts)


@dataclass
class RunCheck:
    """The logs of a run folder against its manifest."""

    manifest: Manifest
    usable: list[Path] = field(default_factory=list)
    problems: list[tuple[Path, str]] = field(default_factory=list)
    """(log, reason) for every log on disk that must not be used and every recorded log
    that is gone."""
    unwritten: list[str] = field(default_factory=list)
    """Planned logs never recorded as written and not on disk (an unfinished run)."""

    @property
    def ok(self) -> bool:
        """True when every planned log is usable and nothing else is there."""
        return not self.problems and not self.unwritten


def verify_run(manifest: Manifest, logs: Iterable[Path] | None = None) -> RunCheck:
    """Check every log in the run folder against the manifest (size, then SHA-256)."""
    folder = manifest.folder
    on_disk = list(logs) if logs is not None else run_logs_on_disk(folder)
    planned = set(manifest.planned)
    check = RunCheck(manifest)
    seen: set[str] = set()
    written = manifest.written_index
    for f in on_disk:
        rel = f.relative_to(folder).as_posix()
        seen.add(rel)
        entry = written.get(rel)
        if not f.exists():
            check.problems.append((f, "dangling symbolic link"))
        elif entry is not None:
            reason = _changed(f, entry)
            if reason is None:
                check.usable.append(f)
            else:
                check.problems.append((f, reason))
        elif rel in planned:
            check.problems.append((f, f"planned by {MANIFEST_NAME} but not recorded as "
                                      "written (an interrupted or older run; resume it)"))
        else:
            check.problems.append((f, f"not planned by {MANIFEST_NAME} (a stray or older "
                                      "log)"))
    for rel in written:
        if rel not in seen:
            check.problems.append((folder / rel, f"recorded in {MANIFEST_NAME} but not on "
                                                 "disk"))
    check.unwritten = [rel for rel in manifest.planned
                       if rel not in written and rel not in seen]
    return check


def _changed(f: Path, entry: WrittenLog) -> str | None:
    try:
        if f.stat().st_size != entry.size:
            return (f"changed since the run ({f.stat().st_size} bytes, {MANIFEST_NAME} "
                    f"records {entry.size})")
        if sha256_file(f) != entry.sha256:
            return f"changed since the run (SHA-256 differs from {MANIFEST_NAME})"
    except OSError as e:
        return f"cannot be read ({e.strerror or e})"
    except InputFileError as e:
        return f"cannot be read ({e.problem})"
    return None
