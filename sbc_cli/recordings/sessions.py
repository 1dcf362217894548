"""Session tables: which bag holds which participant, condition, policy and trial.

A lab's bags rarely say in themselves who was recorded under which
condition. A **session table** beside the bags does (docs/mapping.md,
"Session tables"): `sessions.toml` or `sessions.csv` in a folder labels the
MCAP files of that folder and its subfolders, one entry per file, with any
of the metadata keys a mapping may set (participant, condition, policy,
trial, trial_order, ...), and may name the mapping that reads them. The
nearest table up the folder tree from a file governs it. Labels from the table win
over the file's own metadata; where both give a different non-empty value
the file's is replaced and a warning says so.

This module owns the table format and the lookup; it reads only the table
files and must not read MCAP, compute metrics or print.
"""

from __future__ import annotations

import csv
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from sbc_cli.errors import ConfigError

__all__ = [
    "LABEL_KEYS",
    "TABLE_NAMES",
    "SessionTable",
    "SessionTables",
    "apply_labels",
    "load_session_table",
]

TABLE_NAMES = ("sessions.toml", "sessions.csv")
"""The file names of a session table, looked for in every folder up the tree."""

LABEL_KEYS: tuple[str, ...] = (
    "participant", "condition", "policy", "trial", "trial_order", "session_kind", "synthetic",
    "intent_tau_s", "autonomy_offset_m", "intent_level", "autonomy_level", "set", "seed",
    "success_radius", "config_digest",
)
"""The metadata keys a session table may set (the metrics' metadata columns)."""


@dataclass(frozen=True)
class SessionTable:
    """One parsed session table.

    Attributes:
        path: the table file.
        mapping: mapping file for every listed bag (absolute), or None.
        rows: file (resolved path) -> labels, plus an optional per-file `mapping`.
    """

    path: Path
    mapping: Path | None = None
    rows: dict[Path, dict[str, str]] = field(default_factory=dict)

    def labels(self, log: Path) -> dict[str, str]:
        """The labels of one file (empty when the table does not list it)."""
        row = self.rows.get(log.resolve(), {})
        return {k: v for k, v in row.items() if k != "mapping"}

    def mapping_for(self, log: Path) -> Path | None:
        """The mapping the table names for this file (its row's, else the table's)."""
        row = self.rows.get(log.resolve(), {})
        if "mapping" in row:
            return (self.path.parent / row["mapping"]).resolve()
        return self.mapping

    def listed(self, log: Path) -> bool:
        """True when the table has a row for this file."""
        return log.resolve() in self.rows

    def missing_files(self) -> list[Path]:
        """Listed files that do not exist."""
        return [p for p in self.rows if not p.exists()]


def _value(v: Any, where: str) -> str:
    if isinstance(v, bool) or not isinstance(v, (str, int, float)):
        raise ConfigError(f"{where} must be a string or a number")
    return repr(v) if isinstance(v, float) else str(v)


def _row(entry: dict[str, Any], base: Path, where: str) -> tuple[Path, dict[str, str]]:
    unknown = sorted(set(entry) - {"file", "mapping", *LABEL_KEYS})
    if unknown:
        raise ConfigError(f"{where}: unknown key(s): {', '.join(unknown)} (labels: "
                          f"{', '.join(LABEL_KEYS)})")
    file = entry.get("file")
    if not isinstance(file, str) or not file.strip():
        raise ConfigError(f"{where}: needs file = \"path of the bag, relative to the table\"")
    labels = {k: _value(v, f"{where}.{k}").strip() for k, v in entry.items()
              if k != "file" and _value(v, f"{where}.{k}").strip() != ""}
    return (base / file.strip()).resolve(), labels


def _from_toml(path: Path) -> SessionTable:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    unknown = sorted(set(data) - {"sessions", "session"})
    if unknown:
        raise ConfigError(f"{path}: unknown table(s): {', '.join(unknown)} (use [sessions] "
                          "and [[session]])")
    head = data.get("sessions", {})
    if not isinstance(head, dict):
        raise ConfigError(f"{path}: [sessions] must be a table")
    bad = sorted(set(head) - {"mapping", "version"})
    if bad:
        raise ConfigError(f"{path}: [sessions]: unknown key(s): {', '.join(bad)}")
    if head.get("version", 1) != 1:
        raise ConfigError(f"{path}: [sessions].version {head.get('version')!r} is not 1")
    mapping = head.get("mapping")
    if mapping is not None and (not isinstance(mapping, str) or not mapping):
        raise ConfigError(f"{path}: [sessions].mapping must be a file name")
    entries = data.get("session", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise ConfigError(f"{path}: session entries must be [[session]] tables")
    rows: dict[Path, dict[str, str]] = {}
    for k, entry in enumerate(entries):
        log, labels = _row(entry, path.parent, f"{path}: [[session]] {k + 1}")
        if log in rows:
            raise ConfigError(f"{path}: {entry['file']} is listed twice")
        rows[log] = labels
    return SessionTable(path, (path.parent / mapping).resolve() if mapping else None, rows)


def _from_csv(path: Path) -> SessionTable:
    rows: dict[Path, dict[str, str]] = {}
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            reader = csv.DictReader(fh)
            header = [h.strip() for h in (reader.fieldnames or [])]
            if "file" not in header:
                raise ConfigError(f"{path}: a session table needs a 'file' column "
                                  f"(header: {','.join(header) or '(empty)'})")
            reader.fieldnames = header
            for rec in reader:
                where = f"{path}: line {reader.line_num}"
                if None in rec:
                    raise ConfigError(f"{where}: more cells than header columns")
                log, labels = _row({k: v for k, v in rec.items() if v is not None},
                                   path.parent, where)
                if log in rows:
                    raise ConfigError(f"{where}: {rec['file']} is listed twice")
                rows[log] = labels
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text") from None
    except csv.Error as e:
        raise ConfigError(f"{path}: cannot read the CSV ({e})") from None
    return SessionTable(path, None, rows)


def load_session_table(path: str | Path) -> SessionTable:
    """Parse a `sessions.toml` or `sessions.csv`.

    Raises:
        ConfigError: naming the file and the problem (unknown keys are errors).
    """
    p = Path(path)
    try:
        return _from_toml(p) if p.suffix.lower() == ".toml" else _from_csv(p)
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such session table") from None
    except OSError as e:
        raise ConfigError(f"{p}: cannot read ({e})") from None


class SessionTables:
    """Finds and caches the session table governing each log file."""

    def __init__(self) -> None:
        self._by_dir: dict[Path, SessionTable | ConfigError | None] = {}
        self.tables: list[SessionTable] = []

    def _at(self, folder: Path) -> SessionTable | ConfigError | None:
        if folder not in self._by_dir:
            found = [folder / n for n in TABLE_NAMES if (folder / n).is_file()]
            entry: SessionTable | ConfigError | None = None
            if len(found) > 1:
                entry = ConfigError(f"{folder}: both sessions.toml and sessions.csv; keep one")
            elif found:
                try:
                    entry = load_session_table(found[0])
                    self.tables.append(entry)
                except ConfigError as e:
                    entry = e
            self._by_dir[folder] = entry
        return self._by_dir[folder]

    def for_log(self, log: Path) -> SessionTable | None:
        """The nearest table in the log's folder or a folder above it, or None.

        The same rule however the file was found (named directly or inside a
        folder given as input), as `.editorconfig` files are found.

        Raises:
            ConfigError: the governing table is broken (the log cannot be labelled).
        """
        for folder in log.resolve().parents:
            entry = self._at(folder)
            if isinstance(entry, ConfigError):
                raise entry
            if entry is not None:
                return entry
        return None


def apply_labels(metadata: dict[str, str], labels: dict[str, str], table: Path
                 ) -> tuple[dict[str, str], list[str]]:
    """Metadata with the table's labels laid over it, and a warning per conflict."""
    out = dict(metadata)
    warnings = []
    for key, value in labels.items():
        old = out.get(key, "")
        if old not in ("", "None") and old != value:
            warnings.append(f"{key} is {old!r} in the file but {value!r} in {table}; "
                            "the session table wins")
        out[key] = value
    return out, warnings
