"""A run folder's `manifest.json`: reading it, writing it, verifying the logs against it.

The manifest is the run's record (docs/robustness.md): what was planned
(`planned`, one entry per log with its relative path) and what was written
(`written`, each log's path, size and SHA-256, with what it holds). A log
is used only when it is in `written` and its bytes still hash to the
recorded SHA-256; every other log file in the folder is named: changed
(hash differs), unplanned (not in `planned`), unrecorded (planned but not
recorded as written: an older or interrupted run), and every recorded log
that is gone is named as missing. This module owns the manifest file and
the verification; it must not read what is inside a log.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from sbc_cli.errors import LogError
from sbc_cli.files.atomic import write_json
from sbc_cli.files.formats import LOG_SUFFIX, MANIFEST_NAME

__all__ = [
    "MANIFEST_FORMAT",
    "MAX_MANIFEST_BYTES",
    "SESSION_FORMAT",
    "Manifest",
    "ManifestError",
    "RunCheck",
    "log_entry",
    "read_manifest",
    "run_logs_on_disk",
    "sha256_file",
    "verify_run",
    "write_manifest",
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
"""A manifest larger than this is refused (a 100-set sweep's is about 6 MB)."""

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
    with open(path, "rb") as f:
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


@dataclass
class Manifest:
    """A read manifest: the raw document plus the parsed plan and record."""

    path: Path
    data: dict[str, Any]
    planned: list[str]
    written: dict[str, dict[str, Any]]

    @property
    def folder(self) -> Path:
        """The run folder the manifest describes."""
        return self.path.parent

    @property
    def complete(self) -> bool:
        """True when every planned log is recorded as written."""
        return bool(self.planned) and all(p in self.written for p in self.planned)


def _entries(path: Path, data: dict[str, Any], key: str) -> list[dict[str, Any]]:
    items = data.get(key, [])
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise ManifestError(path, f"'{key}' is not a list of objects")
    return items


def read_manifest(path: str | Path) -> Manifest:
    """Read and check a manifest.

    Raises:
        ManifestError: unreadable, too large, not JSON, not a sweep manifest, or an
            entry with an unsafe path or no valid SHA-256.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_MANIFEST_BYTES:
            raise ManifestError(p, f"manifest is {size} bytes, more than the "
                                   f"{MAX_MANIFEST_BYTES} sbc reads")
        data = json.loads(p.read_bytes().decode("utf-8"))
    except ManifestError:
        raise
    except OSError as e:
        raise ManifestError(p, f"cannot read the manifest ({e.strerror or e})") from None
    except UnicodeDecodeError:
        raise ManifestError(p, "manifest is not UTF-8 text") from None
    except RecursionError:
        raise ManifestError(p, "manifest JSON is nested too deeply") from None
    except ValueError as e:
        raise ManifestError(p, f"manifest is not valid JSON ({e})") from None
    keys = FORMAT_KEYS.get(str(data.get("format"))) if isinstance(data, dict) else None
    if keys is None:
        raise ManifestError(p, f"not an sbc run manifest (format is not one of "
                               f"{', '.join(FORMAT_KEYS)})", foreign=True)
    planned: list[str] = []
    for item in _entries(p, data, keys[0]):
        rel = _safe_rel(item.get("path"))
        if rel is None:
            raise ManifestError(p, f"planned entry with an unsafe path {item.get('path')!r}")
        planned.append(rel)
    written: dict[str, dict[str, Any]] = {}
    for item in _entries(p, data, keys[1]):
        rel = _safe_rel(item.get("path"))
        if rel is None:
            raise ManifestError(p, f"written entry with an unsafe path {item.get('path')!r}")
        sha, nbytes = item.get("sha256"), item.get("size")
        if not isinstance(sha, str) or not _SHA.match(sha):
            raise ManifestError(p, f"written entry {rel} has no valid SHA-256")
        if isinstance(nbytes, bool) or not isinstance(nbytes, int) or nbytes < 0:
            raise ManifestError(p, f"written entry {rel} has no valid size")
        if rel in written:
            raise ManifestError(p, f"log {rel} is recorded as written twice")
        written[rel] = item
    return Manifest(p, data, planned, written)


def write_manifest(path: Path, doc: dict[str, Any]) -> Path:
    """Write a manifest atomically (the whole document, replacing the old one)."""
    return write_json(path, doc, indent=1)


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
    for f in on_disk:
        rel = f.relative_to(folder).as_posix()
        seen.add(rel)
        entry = manifest.written.get(rel)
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
    for rel in manifest.written:
        if rel not in seen:
            check.problems.append((folder / rel, f"recorded in {MANIFEST_NAME} but not on "
                                                 "disk"))
    check.unwritten = [rel for rel in manifest.planned
                       if rel not in manifest.written and rel not in seen]
    return check


def _changed(f: Path, entry: dict[str, Any]) -> str | None:
    try:
        if f.stat().st_size != entry["size"]:
            return (f"changed since the run ({f.stat().st_size} bytes, {MANIFEST_NAME} "
                    f"records {entry['size']})")
        if sha256_file(f) != entry["sha256"]:
            return f"changed since the run (SHA-256 differs from {MANIFEST_NAME})"
    except OSError as e:
        return f"cannot be read ({e.strerror or e})"
    return None
