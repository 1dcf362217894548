"""The output folder's lifecycle: what an existing folder means, and which files are sbc's own.

Every command that writes a folder opens it here, with `prepare_output(out,
kind, force=, resume=)`: `sbc simulate`, `sbc merge`, `sbc reproduce` and
`sbc evaluate` write a run (`RUN`), `sbc sensitivity` a study (`STUDY`, a
run folder per variant under `variants/`), `sbc experiment` a session
(`SESSION`). The one rule (docs/robustness.md, "Output folders"):

- a folder that does not exist is created when the command writes, and
  removed again when the command fails before it wrote anything;
- a folder that holds nothing of sbc's is written into as it is;
- a folder that holds what this kind of command wrote before is refused
  (`OutputExistsError`, exit 2, naming the folder) unless `force`, which
  removes exactly sbc's own files of that earlier output: the manifest
  first, every log the manifest plans or records, the outputs other
  commands write at the top of a run (`DERIVED_OUTPUTS`), a session's
  questionnaire, a study's tables and variant runs, sbc's temporary files,
  and the folders this leaves empty under `logs/` or `variants/`;
- `resume` continues the earlier output instead (its manifest is returned);
- files sbc did not write are never removed: a log that no manifest plans
  or records, a manifest of another kind, another program's `manifest.json`
  or one that cannot be read refuse the folder even with `force`.

The `OutputFolder` returned knows its manifest and writes it; every
manifest of an output goes through it (`files.manifest` is the format),
including a sweep's record beside the header (`manifest.jsonl`, appended as
units finish, removed with the manifest by `force`).
This module owns those decisions; it reads no log and computes nothing.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sbc_cli.errors import ConfigError, OutputError, OutputExistsError
from sbc_cli.files.atomic import clean_temp_files
from sbc_cli.files.formats import MANIFEST_NAME, QUESTIONNAIRE_NAME
from sbc_cli.files.manifest import (
    MANIFEST_FORMAT,
    RECORD_NAME,
    SESSION_FORMAT,
    Manifest,
    ManifestError,
    append_record,
    compact_record,
    read_manifest,
    run_logs_on_disk,
    write_manifest,
    write_record,
)

__all__ = [
    "DERIVED_OUTPUTS",
    "FolderKind",
    "OutputFolder",
    "RUN",
    "SESSION",
    "STUDY",
    "STUDY_OUTPUTS",
    "existing_manifest",
    "prepare_output",
    "resumable_manifest",
]

DERIVED_OUTPUTS: tuple[str, ...] = (
    "metrics.csv", "metrics.parquet", "metrics.json", "compare.json", "compare.csv",
    "compare.txt", "findings.json", "findings.txt", "report.html", "reproduce.json",
    "scorecard.json", "scorecard.html")
"""Files other commands write at the top of a run or session (`sbc metrics RUN --out
RUN/metrics.csv`, `sbc reproduce`, `sbc evaluate`); they belong to the run."""
STUDY_OUTPUTS: tuple[str, ...] = ("sensitivity.json", "sensitivity.csv", "sensitivity.md",
                                  "sensitivity.txt")
"""The tables `sbc sensitivity` writes at the top of its study folder."""


@dataclass(frozen=True)
class FolderKind:
    """What one kind of command writes into its output folder.

    Attributes:
        name: "run", "session" or "study".
        noun: how messages name it ("a sweep").
        manifest_format: the `format` of its `manifest.json` (None: it has none).
        outputs: the other files it (or a command reading it) writes at its top.
        subruns: the folder of run folders it owns (a study's `variants`), or None.
    """

    name: str
    noun: str
    manifest_format: str | None
    outputs: tuple[str, ...]
    subruns: str | None = None


RUN = FolderKind("run", "a sweep", MANIFEST_FORMAT, (RECORD_NAME, *DERIVED_OUTPUTS))
"""A run folder: `sbc simulate`, `sbc merge`, `sbc reproduce`, `sbc evaluate`."""
SESSION = FolderKind("session", "an experiment session", SESSION_FORMAT,
                     (QUESTIONNAIRE_NAME, *DERIVED_OUTPUTS))
"""A participant's session folder of `sbc experiment`."""
STUDY = FolderKind("study", "a sensitivity study", None, STUDY_OUTPUTS, subruns="variants")
"""The study folder of `sbc sensitivity`: its tables and one run folder per variant."""

_BY_FORMAT = {MANIFEST_FORMAT: RUN, SESSION_FORMAT: SESSION}


@dataclass
class OutputFolder:
    """A prepared output folder: where to write, its manifest, and whether sbc created it.

    Attributes:
        path: the folder.
        kind: what is written into it.
        manifest: the earlier run's manifest when resuming, else None.
        created: the folder did not exist; `discard` removes it again.
    """

    path: Path
    kind: FolderKind
    manifest: Manifest | None = None
    created: bool = False

    @property
    def manifest_path(self) -> Path:
        """The folder's `manifest.json`."""
        return self.path / MANIFEST_NAME

    def make(self) -> None:
        """Create the folder (and its parents).

        Raises:
            OutputError: it cannot be created.
        """
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(self.path, e.strerror or str(e)) from None

    @property
    def record_path(self) -> Path:
        """The record beside a sweep's manifest (`manifest.jsonl`)."""
        return self.path / RECORD_NAME

    def write_manifest(self, doc: dict[str, Any]) -> Path:
        """Write the folder's manifest atomically (the whole document: a sweep's header)."""
        return write_manifest(self.manifest_path, doc)

    def write_record(self, planned: Iterable[dict[str, Any]],
                     written: Iterable[dict[str, Any]] = ()) -> Path:
        """Write a sweep's record atomically: its planned logs and those already written."""
        return write_record(self.record_path, planned, written)

    def append_record(self, written: list[dict[str, Any]]) -> None:
        """Append the entries of logs just written to the sweep's record (synced)."""
        append_record(self.record_path, written)

    def compact_record(self) -> int:
        """Sort the record's written entries by path (the run ended or stopped)."""
        try:
            return compact_record(self.record_path)
        except OSError as e:
            raise OutputError(self.record_path, e.strerror or str(e)) from None

    def clean_temp(self, include_own: bool = False) -> list[Path]:
        """Remove sbc's temporary files whose writer is gone (and this process's, if asked)."""
        return clean_temp_files(self.path, include_own=include_own)

    def discard(self, written: Iterable[Path] = ()) -> None:
        """Undo a call that failed: remove the folder if this call created it, else the
        files it `written` (and the folders under `logs/` that leaves empty)."""
        if self.created:
            shutil.rmtree(self.path, ignore_errors=True)
            return
        for f in written:
            with contextlib.suppress(OSError):
                f.unlink(missing_ok=True)
        if (self.path / "logs").is_dir():
            _prune(self.path / "logs")


@dataclass
class _Found:
    """What an existing folder holds: sbc's own files and the logs no manifest names."""

    manifests: list[Path] = field(default_factory=list)
    own: list[Path] = field(default_factory=list)
    foreign_logs: list[Path] = field(default_factory=list)

    @property
    def files(self) -> list[Path]:
        """Every own file, manifests first (a half-cleared folder is then never a run)."""
        return list(dict.fromkeys([*self.manifests, *self.own]))


def _read(mpath: Path, kind: FolderKind) -> Manifest:
    """The manifest at `mpath`, which must be one of `kind`'s (else the folder is refused)."""
    folder = mpath.parent
    try:
        m = read_manifest(mpath)
    except ManifestError as e:
        if e.foreign:
            raise OutputExistsError(f"{mpath}: another program's manifest, not sbc's; sbc does "
                                    "not replace it (not even with --force): choose another "
                                    "--out") from None
        raise OutputExistsError(f"{mpath}: {e.problem}; sbc cannot tell which files in "
                                f"{folder} are its own (not even with --force): move the "
                                "folder aside or choose another --out") from None
    other = _BY_FORMAT.get(str(m.data.get("format")))
    if other is not kind:
        noun = other.noun if other is not None else "another kind of sbc output"
        raise OutputExistsError(f"{folder}: holds {noun} ({MANIFEST_NAME}), not {kind.noun}; "
                                "--force replaces only what this command wrote: choose "
                                "another --out")
    return m


def existing_manifest(out: str | Path, kind: FolderKind) -> Manifest | None:
    """The manifest of `kind` already in `out` (None when there is none); nothing is changed.

    Raises:
        OutputExistsError: `out/manifest.json` is of another kind, not sbc's, or unreadable.
    """
    mpath = Path(out) / MANIFEST_NAME
    if not (mpath.exists() or mpath.is_symlink()):
        return None
    return _read(mpath, kind)


def resumable_manifest(out: str | Path, kind: FolderKind) -> Manifest:
    """The manifest of the earlier output in `out` that `resume` continues.

    Raises:
        ConfigError: there is none, it cannot be read, or it is of another kind.
    """
    mpath = Path(out) / MANIFEST_NAME
    if not mpath.is_file():
        raise ConfigError(f"{out}: nothing to resume (no {MANIFEST_NAME})")
    try:
        m = read_manifest(mpath)
    except ManifestError as e:
        raise ConfigError(f"cannot resume: {e}") from None
    if m.data.get("format") != kind.manifest_format:
        raise ConfigError(f"{mpath}: not {kind.noun}'s manifest; cannot resume it")
    return m


def _present(p: Path) -> bool:
    return p.exists() or p.is_symlink()


def _run_files(m: Manifest, kind: FolderKind, found: _Found) -> None:
    """A run's (or session's) own files: its manifest, planned and recorded logs, outputs."""
    found.manifests.append(m.path)
    if m.record is not None and _present(m.record):
        found.manifests.append(m.record)
    for rel in dict.fromkeys([*m.planned, *m.written_index]):
        if _present(m.folder / rel):
            found.own.append(m.folder / rel)
    found.own.extend(m.folder / n for n in kind.outputs if _present(m.folder / n))


def _existing(path: Path, kind: FolderKind) -> _Found:
    """Classify what `path` holds (see the module docstring); raises for a folder to refuse."""
    found = _Found()
    if not path.is_dir():
        return found
    top = existing_manifest(path, kind)  # a study has none: any manifest is another kind's
    if top is not None:
        _run_files(top, kind, found)
    else:
        found.own.extend(path / n for n in kind.outputs if _present(path / n))
    if kind.subruns is not None and (path / kind.subruns).is_dir():
        for sub in sorted(p for p in (path / kind.subruns).iterdir() if p.is_dir()):
            m = existing_manifest(sub, RUN)
            if m is not None:
                _run_files(m, RUN, found)
            else:
                found.own.extend(sub / n for n in RUN.outputs if _present(sub / n))
    own = set(found.own)
    found.foreign_logs = [f for f in run_logs_on_disk(path) if f not in own]
    return found


def _remove(path: Path, kind: FolderKind, found: _Found) -> None:
    """Remove sbc's own files (manifests first), then the folders that leaves empty."""
    for f in found.files:
        try:
            f.unlink(missing_ok=True)
        except OSError as e:
            raise OutputError(f, f"cannot remove it ({e.strerror or e})") from None
    for name in ("logs", kind.subruns):
        if name is not None and (path / name).is_dir():
            _prune(path / name)


def _prune(root: Path) -> None:
    """Remove the empty folders below `root`, and `root` itself when it ends up empty."""
    for d in sorted((p for p in root.rglob("*") if p.is_dir() and not p.is_symlink()),
                    key=lambda p: len(p.parts), reverse=True):
        with contextlib.suppress(OSError):
            d.rmdir()
    with contextlib.suppress(OSError):
        root.rmdir()


def _refusal(path: Path, kind: FolderKind, found: _Found, resumable: bool) -> str:
    names = [f.relative_to(path).as_posix() for f in found.files]
    logs = sum(1 for n in names if n.endswith(".mcap"))
    listed = [n for n in names if not n.endswith(".mcap")][:4]
    what = ", ".join(listed + ([f"{logs} log(s)"] if logs else []))
    if found.manifests and kind.manifest_format is not None:
        how = ("use --resume to finish it or --force to replace it" if resumable
               else "use --force to replace it")
        return f"{path}: holds {kind.noun} already ({what}); {how}"
    return f"{path}: holds sbc's outputs of {kind.noun} ({what}); use --force to replace them"


def prepare_output(out: str | Path, kind: FolderKind, *, force: bool = False,
                   resume: bool = False, resumable: bool = False) -> OutputFolder:
    """Decide what the existing folder `out` means for a command writing `kind` into it.

    Args:
        out: the output folder (need not exist; it is not created here).
        kind: RUN, SESSION or STUDY.
        force: replace what the command wrote there before (sbc's own files only).
        resume: continue the earlier output: its manifest is `OutputFolder.manifest`.
        resumable: the command has `--resume` (named in the refusal).

    Returns:
        The OutputFolder to write into.

    Raises:
        ConfigError: both force and resume; resume without a manifest of `kind`.
        OutputExistsError: `out` is a file; it holds what the command wrote before and
            not force; it holds logs no manifest records, a manifest of another kind,
            another program's or an unreadable one (even with force).
        OutputError: an own file could not be removed.
    """
    path = Path(out)
    if resume and force:
        raise ConfigError("--resume continues a run and --force replaces it; give one")
    if _present(path) and not path.is_dir():
        raise OutputExistsError(f"{path}: exists and is not a folder")
    folder = OutputFolder(path, kind, created=not path.exists())
    if resume:
        folder.manifest = resumable_manifest(path, kind)
        folder.clean_temp()
        return folder
    found = _existing(path, kind)
    if found.foreign_logs:
        raise OutputExistsError(
            f"{path}: holds {len(found.foreign_logs)} log(s) that no manifest records (e.g. "
            f"{found.foreign_logs[0]}); sbc cannot tell it wrote them, so not even --force "
            "removes them: move them away or choose another --out")
    if found.files and not force:
        raise OutputExistsError(_refusal(path, kind, found, resumable))
    if found.files:
        _remove(path, kind, found)
    if path.is_dir():
        folder.clean_temp(include_own=force)
    return folder
