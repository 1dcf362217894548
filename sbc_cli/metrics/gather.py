"""The per-approach table of any inputs, the one way report, check and compare read them.

`gather` classifies the inputs (`discover`), takes the config (the caller's,
else the first run manifest's, else the documented defaults), and reads
each input once: a folder from its top-level table when `table_is_current`
says it stands for the folder's logs, otherwise from its logs through
`compute_metrics` (run folders: only the logs the manifest verifies);
tables by extension; logs one file at a time. Rows of the same trial
given twice are counted once and the repeat is named. Everything that
could not be used is in `skipped` with its reason; nothing is raised for a
bad input, only `NoInputError` when no input exists at all. A table at the
top of a folder of runs or sessions (`sbc metrics DIR --out DIR/m.csv`)
stands for their logs when it is current, as a run folder's does, and the
runs are then not read again. `Gathered.composition` says what the data is
(simulated or recorded rows, sweeps and sessions) for a summary. This
module owns the gathering; it computes no measure itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sbc_cli.config import Config
from sbc_cli.errors import Status
from sbc_cli.files.discover import Source, choose_config, discover
from sbc_cli.files.manifest import MANIFEST_FORMAT, SESSION_FORMAT
from sbc_cli.files.tables import (
    TableError,
    duplicate_recordings,
    duplicate_sources,
    read_table,
    table_is_current,
)
from sbc_cli.metrics.compute import APPROACH_COLUMNS, compute_metrics
from sbc_cli.recordings.mapping import Mapping

__all__ = ["Gathered", "gather", "empty_table"]


def empty_table() -> pd.DataFrame:
    """A per-approach table with the documented columns and no rows."""
    return pd.DataFrame({c: pd.Series(dtype=object) for c in APPROACH_COLUMNS})


@dataclass
class Gathered:
    """Everything `gather` found.

    Attributes:
        table: the per-approach rows of every usable input.
        config: the config used; config_source says where it came from.
        manifests: (manifest path, document) of each run folder or manifest named.
        used: (input, how it was read, rows) for every input that gave rows.
        files: every file read (logs and tables), to refuse an output that is one.
        skipped: (path, reason) for every input, log or repeat that was not used.
        warnings: notes on inputs that were ignored or do not fit together.
        incomplete: (run folder, reason) for runs whose manifest plans unwritten logs.
        missing_logs: those planned logs.
        given, missing: inputs named, and how many of them do not exist.
        file_warnings: (file, warning) of every log read with a warning (a mapping's
            typo, implausible units, an approach without an end).
        unended: (file, approach, why) of every approach whose end matched no rule; such
            rows are left out of `table` (they were never measured).
    """

    table: pd.DataFrame
    config: Config
    config_source: str
    manifests: list[tuple[Path, dict[str, Any]]] = field(default_factory=list)
    used: list[tuple[str, str, int]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    incomplete: list[tuple[Path, str]] = field(default_factory=list)
    missing_logs: list[str] = field(default_factory=list)
    given: int = 0
    missing: int = 0
    file_warnings: list[tuple[Path, str]] = field(default_factory=list)
    unended: list[tuple[str, int, str]] = field(default_factory=list)

    @property
    def partial(self) -> bool:
        """True when an input was skipped or planned data is missing (exit 3)."""
        return bool(self.skipped or self.incomplete or self.missing_logs)

    @property
    def status(self) -> Status:
        """The inputs skipped, the runs incomplete and the notes on the inputs."""
        return Status(list(self.skipped), list(self.incomplete), [],
                      [*self.warnings, *(f"{p}: {w}" for p, w in self.file_warnings)])

    def composition(self) -> dict[str, int]:
        """What the data is, for a command's summary line.

        `simulated`: rows with simulation levels (intent_level and autonomy_level);
        `recorded`: the other rows (experiment sessions, teleop trials, foreign
        recordings); `sweeps` and `sessions`: the run manifests (sbc simulate and
        friends; sbc experiment) the inputs named or held.
        """
        t = self.table
        placed = (pd.to_numeric(t["intent_level"], errors="coerce").notna()
                  & pd.to_numeric(t["autonomy_level"], errors="coerce").notna()
                  if {"intent_level", "autonomy_level"} <= set(t.columns)
                  else pd.Series(False, index=t.index))
        formats = [str(doc.get("format")) for _p, doc in self.manifests]
        return {"simulated": int(placed.sum()), "recorded": int((~placed).sum()),
                "sweeps": formats.count(MANIFEST_FORMAT),
                "sessions": formats.count(SESSION_FORMAT)}


class _Reader:
    """Reads sources into frames, keeping the bookkeeping of `Gathered`."""

    def __init__(self, out: Gathered, mapping: Mapping | None):
        self.out, self.mapping = out, mapping
        self.frames: list[pd.DataFrame] = []
        self.owner: dict[str, str] = {}

    def add(self, df: pd.DataFrame, label: str, how: str) -> None:
        if not len(df):
            return
        if "source" in df.columns:
            srcs = df["source"].astype(str)
            again = srcs.map(lambda s: s in self.owner)
            for s in sorted(set(srcs[again])):
                self.out.skipped.append((Path(s), f"already read from {self.owner[s]}; "
                                                  "counted once"))
            df = df.loc[~again]
            for s in set(srcs[~again]):
                self.owner[s] = label
        if len(df):
            self.frames.append(df)
            self.out.used.append((label, how, len(df)))

    def logs(self, files: list[Path], label: str, how: str) -> None:
        res = compute_metrics(files, self.out.config, self.mapping)
        self.out.skipped.extend(res.skipped)
        self.out.file_warnings.extend(res.warnings)
        self.out.files.extend(files)
        self.add(res.approaches, label, how)

    def current_table(self, s: Source) -> tuple[Path, pd.DataFrame] | None:
        """The folder's first table that stands for its logs (notes on the others)."""
        for t in s.tables:
            try:
                df = read_table(t)
            except TableError as e:
                self.out.warnings.append(f"{t}: ignored, not a per-approach metrics table "
                                         f"({e})")
                continue
            why = table_is_current(df, t, s)
            if why is None:
                return t, df
            self.out.warnings.append(f"{t}: not used ({why}); the logs were read instead")
        return None

    def folder(self, s: Source, decided: dict[int, tuple[Path, pd.DataFrame] | None]) -> None:
        """A run folder or folder: its current table (in `decided` if chosen already),
        else its logs."""
        chosen = decided[id(s)] if id(s) in decided else self.current_table(s)
        if chosen is not None:
            t, df = chosen
            self.out.files.append(t)
            where = ("run folder" if s.check else
                     f"folder, for its {len(s.runs)} run folder(s)" if s.runs else "folder")
            self.add(df, str(t), f"metrics table in the {where}")
            return
        if s.logs:
            self.logs(s.logs, str(s.path), f"{len(s.logs)} log(s), metrics computed")
        elif s.kind == "folder" and not s.runs:
            self.out.skipped.append((s.path, "no metrics table or .mcap log in this folder"))
        elif s.check is not None and not s.check.problems and not s.check.unwritten:
            self.out.skipped.append((s.path, "the run folder has no logs or metrics table"))

    def table(self, s: Source) -> None:
        try:
            df = read_table(s.path)
        except TableError as e:
            self.out.skipped.append((s.path, str(e)))
            return
        self.out.files.append(s.path)
        if "source" not in df.columns:  # the file is the rows' provenance
            df.insert(0, "source", str(s.path))
        self.add(df, str(s.path), "metrics table")


def gather(inputs: Sequence[str | Path], config: Config | None = None,
           mapping: Mapping | None = None) -> Gathered:
    """Read manifests, tables and logs into one per-approach table; choose the config.

    Args:
        inputs: run folders, folders, MCAP logs, per-approach tables, manifests.
        config: the config to use; default the first run manifest's, else the defaults.
        mapping: how to read MCAP files that are not sbc logs (None: sbc logs only).

    Raises:
        NoInputError: none of the inputs exists (every other problem is in `skipped`).
        ConfigError: the config given is invalid.
    """
    found = discover(inputs)
    found.require_some()
    cfg, source, warnings = choose_config(found, config)
    out = Gathered(table=empty_table(), config=cfg, config_source=source,
                   manifests=[(m.path, m.data) for m in found.manifests],
                   skipped=list(found.skipped), warnings=warnings,
                   incomplete=list(found.incomplete), missing_logs=list(found.missing_logs),
                   given=found.given, missing=found.missing)
    reader = _Reader(out, mapping)
    # A table at the top of a folder of runs stands for their logs: decided before the
    # runs (listed first) are read, so that they are then not read a second time.
    tables = {id(s): reader.current_table(s) for s in found.sources if s.runs and s.tables}
    covered = {id(r) for s in found.sources if tables.get(id(s)) for r in s.runs}
    for s in found.sources:
        if id(s) in covered:
            continue
        if s.kind in ("run", "folder"):
            reader.folder(s, tables)
        elif s.kind == "log":
            reader.logs([s.path], str(s.path), "log, metrics computed")
        elif s.kind == "table":
            reader.table(s)
    if reader.frames:
        out.table = pd.concat(reader.frames, ignore_index=True, sort=False)
    _drop_unended(out)
    dups = duplicate_sources(out.table)
    for dup, first in dups:
        out.skipped.append((Path(dup), f"the same trial as {first} (same session metadata "
                                       "and content); counted once"))
    again = duplicate_recordings(out.table.loc[~out.table["source"].astype(str).isin(
        {d for d, _ in dups})]) if len(out.table) else []
    for dup, first, rec in again:
        out.skipped.append((Path(dup), f"the same recording as {first} ({rec}), read a second "
                                       "time (another mapping or session table?); counted once"))
    if dups or again:
        drop = out.table["source"].astype(str).isin({d for d, _ in dups}
                                                    | {d for d, _, _ in again})
        out.table = out.table.loc[~drop]
    out.table = out.table.reset_index(drop=True)
    return out


def _drop_unended(out: Gathered) -> None:
    """Rows of approaches whose end matched no rule (the `incomplete` column) leave the
    analysis: they were never measured, and a failure must not pass as one."""
    t = out.table
    if "incomplete" not in t.columns or t.empty:
        return
    why = t["incomplete"].fillna("").astype(str)
    bad = why != ""
    if not bad.any():
        return
    for (src, k, reason) in zip(t.loc[bad, "source"].astype(str),
                                pd.to_numeric(t.loc[bad, "approach"], errors="coerce"),
                                why[bad], strict=True):
        out.unended.append((src, int(k) if pd.notna(k) else -1, reason))
    out.warnings.append(f"{int(bad.sum())} approach(es) whose end matched no rule are left "
                        "out of the analysis (their rows say incomplete)")
    out.table = t.loc[~bad]
