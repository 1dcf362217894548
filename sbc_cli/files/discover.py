"""What the inputs of a command are, and which log files they hold.

An input is a run folder (it holds `manifest.json`: its logs are verified
against the manifest, see `sbc_cli.files.manifest`), a ROS 2 bag folder (it
holds a rosbag2 `metadata.yaml`: one log, however many files it is split
into), any other folder (its logs, recursively, and perhaps a per-approach
table at its top; run folders and bag folders inside it are taken as
such), a log file (`.mcap`, `.db3`, `.bag`, or any file that starts with
the MCAP, SQLite3 or ROS 1 bag magic bytes), a per-approach table (`.csv`,
`.parquet`, `.json`) or a manifest named directly (its config and plan,
no data). Hidden files and folders (a writer's temporary files) are never
inputs. A name that does not exist, or a dangling link, is skipped with its
reason and counted, so a command can tell "some inputs were skipped" (exit
3) from "no input exists" (exit 2). This module owns that classification;
it reads no log and no table.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from sbc_cli.config import Config, config_from_dict
from sbc_cli.errors import ConfigError, NoInputError
from sbc_cli.files.formats import (
    BAG_INFO_KEY,
    BAG_METADATA,
    EXTENSIONS,
    LOG_FORMATS,
    MANIFEST_NAME,
    MCAP_MAGIC,
    ROS1_MAGIC,
    SQLITE_MAGIC,
    TABLE_FORMATS,
    format_of,
    input_kind,
)
from sbc_cli.files.manifest import (
    MANIFEST_FORMAT,
    Manifest,
    ManifestError,
    RunCheck,
    read_manifest,
    verify_run,
)
from sbc_cli.openfile import InputFileError, describe, open_regular

__all__ = ["InputSet", "Source", "choose_config", "discover", "find_logs", "folder_tables",
           "NOT_TABLES", "is_bag_folder", "recording_kind", "unusable_file"]

NOT_TABLES = frozenset({"manifest", "compare", "findings", "reproduce", "sensitivity",
                        "questionnaire", "sessions"})
"""Stems of files other commands write into a run folder; never per-approach tables."""



def is_bag_folder(folder: Path) -> bool:
    """True when the folder holds a rosbag2 `metadata.yaml` (any folder that claims to be one).

    Only the key is looked for, without parsing, so that a damaged
    metadata.yaml still makes the folder a bag, to be refused with its reason;
    a metadata.yaml that is not a regular file (a FIFO) makes it one too,
    without being opened, to be refused as such.
    """
    meta = folder / BAG_METADATA
    try:
        mode = os.stat(meta).st_mode
    except OSError:
        return False
    if not stat.S_ISREG(mode):
        return not stat.S_ISDIR(mode)
    try:
        with open_regular(meta) as f:
            return BAG_INFO_KEY.encode() in f.read(1 << 16)
    except (OSError, InputFileError):
        return False


def recording_kind(path: Path) -> str | None:
    """'bag' (a ROS 2 bag folder), 'mcap', 'db3', 'ros1' or None, from the content first
    (a file that is not a regular one is never opened: its suffix decides)."""
    if path.is_dir():
        return "bag" if is_bag_folder(path) else None
    try:
        with open_regular(path) as f:
            head = f.read(16)
    except (OSError, InputFileError):
        head = b""
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(SQLITE_MAGIC):
        return "db3"
    if head.startswith(ROS1_MAGIC):
        return "ros1"
    return {".mcap": "mcap", ".db3": "db3", ".bag": "ros1"}.get(path.suffix.lower())


@dataclass
class Source:
    """One input (or one run folder found inside a folder input).

    Attributes:
        path: the input as given (or the run folder found).
        kind: "run", "folder", "log", "table" or "manifest".
        logs: the log files to read: for a run folder only the verified ones.
        tables: per-approach table candidates at a folder's top level, `metrics.*` first.
        check: a run folder's verification against its manifest.
        manifest: a run folder's manifest, or the manifest named directly.
        runs: for a folder, the run (or session) folders found below it; they are
            sources of their own too (listed before the folder), and a table at the
            folder's top may stand in for their logs as well as the folder's own.
    """

    path: Path
    kind: str
    logs: list[Path] = field(default_factory=list)
    tables: list[Path] = field(default_factory=list)
    check: RunCheck | None = None
    manifest: Manifest | None = None
    runs: list[Source] = field(default_factory=list)


@dataclass
class InputSet:
    """Everything `discover` found.

    Attributes:
        sources: the usable inputs in the order given.
        skipped: (path, reason) for inputs and logs that must not be used.
        incomplete: (run folder, reason) for each whose manifest plans logs never written.
        missing_logs: those planned, never written logs (paths).
        given: how many inputs were named; missing: how many of them do not exist.
    """

    sources: list[Source] = field(default_factory=list)
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    incomplete: list[tuple[Path, str]] = field(default_factory=list)
    missing_logs: list[str] = field(default_factory=list)
    given: int = 0
    missing: int = 0

    @property
    def logs(self) -> list[Path]:
        """Every log file to read, in input order."""
        return [f for s in self.sources for f in s.logs]

    @property
    def manifests(self) -> list[Manifest]:
        """The manifests of the run folders and of the manifests named, in input order."""
        return [s.manifest for s in self.sources if s.manifest is not None]

    def require_some(self) -> None:
        """Raise NoInputError when every input named is missing."""
        if self.given and self.missing == self.given:
            names = "; ".join(f"{p}: {why}" for p, why in self.skipped[:3])
            raise NoInputError(f"no input exists ({names})")


def folder_tables(folder: Path) -> list[Path]:
    """Candidate per-approach tables at a folder's top level, `metrics.*` first."""
    try:
        entries = list(folder.iterdir())
    except OSError:
        return []
    found = [f for f in entries
             if f.is_file() and EXTENSIONS.get(f.suffix.lower()) in TABLE_FORMATS
             and f.stem not in NOT_TABLES and not f.name.startswith(".")]
    return sorted(found, key=lambda f: (f.stem != "metrics", f.name))


def _walk(folder: Path, out: InputSet, seen: set[Path]) -> list[Path]:
    """Logs under a folder that is not a run folder; run folders inside become sources."""
    logs: list[Path] = []
    for root, dirs, files in os.walk(folder):
        base = Path(root)
        keep = []
        for d in sorted(dirs):
            if d.startswith("."):
                continue
            sub = base / d
            if (sub / MANIFEST_NAME).is_file() and not sub.is_symlink():
                _run_folder(sub, out, seen)
            elif is_bag_folder(sub):  # one recording, however many files it is split into
                if not sub.is_symlink() and _new(sub, seen):
                    logs.append(sub)
            else:
                keep.append(d)
        dirs[:] = keep
        for n in files:
            if n.startswith(".") or format_of(n) not in LOG_FORMATS:
                continue
            f = base / n
            why = unusable_file(f)
            if why is not None:
                out.skipped.append((f, why))
            elif _new(f, seen):
                logs.append(f)
    return sorted(logs, key=lambda f: f.relative_to(folder).parts)


def _folder(folder: Path, out: InputSet, seen: set[Path]) -> None:
    """A folder that is not a run folder: its own logs and tables, and the runs inside.

    A folder whose only content is run (or session) folders, such as an
    experiment's folder of participant sessions, is not a source of its own
    unless it holds a table (`sbc metrics DIR --out DIR/metrics.csv`), which
    may stand in for all of their logs.
    """
    first, before = len(out.sources), len(out.sources) + len(out.skipped)
    logs, tables = _walk(folder, out, seen), folder_tables(folder)
    if logs or tables or len(out.sources) + len(out.skipped) == before:
        runs = [s for s in out.sources[first:] if s.kind == "run"]
        out.sources.append(Source(folder, "folder", logs=logs, tables=tables, runs=runs))


def unusable_file(p: Path) -> str | None:
    """Why a file named as an input, or found in a folder, cannot be read (None: it can):
    it does not exist, is a dangling link or a link loop, or is not a regular file (a FIFO
    or a device would block or stream without end, so it is never opened)."""
    try:
        mode = os.stat(p).st_mode
    except OSError as e:
        if e.errno == errno.ELOOP:
            return "a symbolic link loop (the link leads back to itself)"
        if p.is_symlink():
            return "dangling symbolic link"
        return "no such file or directory"
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    return f"{describe(mode)}, not a regular file; sbc reads only regular files"


def _new(f: Path, seen: set[Path]) -> bool:
    key = f.resolve()
    if key in seen:
        return False
    seen.add(key)
    return True


def _run_folder(folder: Path, out: InputSet, seen: set[Path]) -> None:
    try:
        manifest = read_manifest(folder / MANIFEST_NAME)
    except ManifestError as e:
        if e.foreign:  # another program's manifest.json: an ordinary folder
            _folder(folder, out, seen)
            return
        out.skipped.append((folder, f"{e.problem}; its logs cannot be verified (give its "
                                    "logs/ folder to read them unverified)"))
        return
    check = verify_run(manifest)
    out.skipped.extend(check.problems)
    if check.unwritten:
        n = len(manifest.planned)
        how = (f"`sbc simulate --resume --out {folder}` finishes it"
               if manifest.data.get("format") == MANIFEST_FORMAT
               else "resuming the command that wrote it finishes it")
        out.incomplete.append((folder, f"incomplete run: {len(check.unwritten)} of {n} "
                                       f"planned log(s) not written (e.g. "
                                       f"{check.unwritten[0]}); {how}"))
        out.missing_logs.extend(str(folder / rel) for rel in check.unwritten)
    logs = [f for f in check.usable if _new(f, seen)]
    out.sources.append(Source(folder, "run", logs=logs, tables=folder_tables(folder),
                              check=check, manifest=manifest))


def discover(inputs: Iterable[str | Path]) -> InputSet:
    """Classify the inputs and list their logs (see the module docstring for the rules)."""
    out = InputSet()
    seen: set[Path] = set()
    for raw in inputs:
        p = Path(raw)
        out.given += 1
        why = unusable_file(p)
        if why is not None:
            out.missing += not p.exists()  # a FIFO exists; a dangling link or a loop does not
            out.skipped.append((p, why))
        elif p.is_dir():
            if is_bag_folder(p):
                if _new(p, seen):
                    out.sources.append(Source(p, "log", logs=[p]))
            elif (p / MANIFEST_NAME).is_file():
                _run_folder(p, out, seen)
            else:
                _folder(p, out, seen)
        else:
            kind = input_kind(p)
            if kind is None and recording_kind(p) is not None:
                kind = "log"  # an MCAP, SQLite3 or ROS 1 bag by its first bytes
            if kind is None:
                out.skipped.append((p, f"unknown extension {p.suffix or '(none)'}; use "
                                       ".mcap, .db3, .bag or a ROS 2 bag folder (a log), "
                                       ".csv, .parquet or .json (a table)"))
            elif kind == "manifest":
                try:
                    out.sources.append(Source(p, kind, manifest=read_manifest(p)))
                except ManifestError as e:
                    out.skipped.append((p, e.problem))
            elif _new(p, seen):
                out.sources.append(Source(p, kind, logs=[p] if kind == "log" else []))
    return out


def choose_config(found: InputSet, config: Config | None = None
                  ) -> tuple[Config, str, list[str]]:
    """The config to read the inputs with: the caller's, else the first manifest's, else
    the documented defaults; with where it came from and notes on manifests not used."""
    notes: list[str] = []
    if config is not None:
        config.validate()
        return config, "the --config file or the caller", notes
    for m in found.manifests:
        if isinstance(m.data.get("config"), dict):
            try:
                return (config_from_dict(m.data["config"], where=str(m.path)),
                        f"the manifest {m.path}", notes)
            except ConfigError as e:
                notes.append(f"the config in {m.path} cannot be used ({e}); the defaults are "
                             "used instead")
    cfg = Config()
    cfg.validate()
    return cfg, "the documented defaults", notes


def find_logs(inputs: Iterable[str | Path]) -> tuple[list[Path], list[tuple[Path, str]]]:
    """The log files of the inputs (run folders verified), and (path, reason) for the rest.

    Tables and manifests named directly are not logs and are listed with a reason.
    """
    found = discover(inputs)
    skipped = list(found.skipped)
    skipped.extend(found.incomplete)
    for s in found.sources:
        if s.kind == "table":
            skipped.append((s.path, "a per-approach table, not a log"))
    return found.logs, skipped
