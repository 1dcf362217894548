"""Per-approach tables: reading and writing them, and judging what they stand for.

`read_table` reads a table of docs/metrics.md from CSV, Parquet or JSON and
checks it (a policy column, `success` as booleans, numeric measures in
range); `table_is_current` says whether a folder's table can stand in for
the folder's logs; `duplicate_sources` finds the same trial given twice;
`write_table` and `StepTableWriter` write tables through the one atomic
writer; `read_columns` reads only some columns of a large CSV table sbc
wrote, in chunks, into compact dtypes (categoricals for text, the smallest
integer type), holding no value as a Python object. This module owns table
files; it computes no measure.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sbc_cli.files.atomic import AtomicFile
from sbc_cli.files.discover import Source
from sbc_cli.files.formats import EXTENSIONS, TABLE_FORMATS
from sbc_cli.files.manifest import RunCheck

__all__ = [
    "MAX_TABLE_BYTES",
    "StepTableWriter",
    "TEXT_COLUMNS",
    "ANALYSIS_COLUMNS",
    "TableError",
    "as_bool",
    "read_columns",
    "duplicate_sources",
    "read_table",
    "duplicate_recordings",
    "table_is_current",
    "write_table",
]

TEXT_COLUMNS = ("source", "policy", "participant", "condition", "session_kind", "synthetic",
                "sim_outcome",
                "derived", "measures", "measures_note", "incomplete", "recording",
                "config_digest")
"""Columns always read as text (a policy named "1" stays "1")."""

ANALYSIS_COLUMNS = ("policy", "intent_level", "autonomy_level", "intent_tau_s",
                    "autonomy_offset_m", "set", "participant", "condition", "trial",
                    "trial_order", "session_kind", "synthetic", "success", "completion_time",
                    "helpfulness", "friendliness", "sim_outcome", "seed", "config_digest",
                    "wrong_closest_m", "wrong_reached_s", "end_to_nominal_m", "standstill_s",
                    "sigma_n", "sigma_a")
"""The per-approach columns compare, check and the report read (docs/metrics.md); the
others (`source`, `bolt`, `approach`, `n_steps`, `outcome_agrees`, `derived`, `measures`,
`measures_note`, `wrong_target_s`) say where a row came from and how it was made."""

MAX_TABLE_BYTES = 4 * 2**30
"""A table file larger than this is refused (a 100-set sweep's metrics.csv is ~15 MB)."""

_RANGES = {"helpfulness": (-1.0, 1.0), "friendliness": (-1.0, 1.0),
           "completion_time": (0.0, math.inf), "n_steps": (0.0, math.inf)}
_INT_COLUMNS = ("intent_level", "autonomy_level", "set", "approach", "bolt")


class TableError(ValueError):
    """A table that cannot be used; the message is the problem (no file name)."""


_WORDS = {"true": True, "false": False, "1": True, "0": False, "1.0": True, "0.0": False}


def as_bool(s: pd.Series) -> pd.Series:
    """A column of truth values as a nullable boolean Series.

    Accepts booleans, 0/1 and the words true/false (any case); missing values
    stay missing. Anything else raises TableError naming the value.
    """
    if pd.api.types.is_bool_dtype(s):
        return s.astype("boolean")

    def one(v: Any) -> Any:
        if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
            return pd.NA
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        word = str(v).strip().lower()
        if word in _WORDS:
            return _WORDS[word]
        raise TableError(f"column {s.name or 'success'} has a value that is not a boolean: "
                         f"{str(v)[:40]!r}")

    return pd.Series(pd.array([one(v) for v in s], dtype="boolean"), index=s.index,
                     name=s.name)


def _load(path: Path, kind: str) -> pd.DataFrame:
    if kind == "csv":
        header = pd.read_csv(path, nrows=0)
        dtype = {c: str for c in TEXT_COLUMNS if c in header.columns}
        return pd.read_csv(path, dtype=dtype)  # type: ignore[arg-type]
    if kind == "parquet":
        return pd.read_parquet(path)
    # json.load rather than pd.read_json: the latter would parse *_time columns as dates.
    with open(path, encoding="utf-8") as fh:
        data = json.load(fh)
    if not isinstance(data, list) or not all(isinstance(r, dict) for r in data):
        raise TableError("not a JSON array of records")
    return pd.DataFrame.from_records(data) if data else pd.DataFrame(columns=["policy"])


def _check(df: pd.DataFrame) -> pd.DataFrame:
    if "policy" not in df.columns:
        raise TableError("no policy column; not a per-approach table (docs/metrics.md)")
    if df.columns.duplicated().any():
        raise TableError("a column name appears twice")
    for c in TEXT_COLUMNS:
        if c in df.columns:
            df[c] = df[c].fillna("").astype(str).astype(object)
    if "success" in df.columns:
        df["success"] = as_bool(df["success"])
    for c, (lo, hi) in _RANGES.items():
        if c not in df.columns:
            continue
        col = df[c]
        if pd.api.types.is_bool_dtype(col):
            raise TableError(f"column {c} holds booleans, not numbers")
        num = pd.to_numeric(col, errors="coerce").astype(float)
        bad = (num.isna() & col.notna()) | np.isinf(num) | (num < lo) | (num > hi)
        if bad.any():
            raise TableError(f"column {c} has a value that is not a number in "
                             f"[{lo:g}, {hi:g}]: {str(col[bad].iloc[0])[:40]!r}")
        df[c] = num
    for c in _INT_COLUMNS:
        if c not in df.columns:
            continue
        col = df[c]
        num = pd.to_numeric(col, errors="coerce")
        bad = (num.isna() & col.notna() & (col.astype(str).str.strip() != "")) \
            | (num.notna() & ((num < 0) | (num != np.floor(num)) | np.isinf(num)))
        if bad.any():
            raise TableError(f"column {c} has a value that is not a non-negative integer: "
                             f"{str(col[bad].iloc[0])[:40]!r}")
    return df


def read_table(path: str | Path) -> pd.DataFrame:
    """Read and check one per-approach table (format from the extension).

    Raises:
        TableError: the problem, without the file name (the caller names the file).
    """
    p = Path(path)
    kind = EXTENSIONS.get(p.suffix.lower())
    if kind not in TABLE_FORMATS:
        raise TableError(f"unknown table extension {p.suffix or '(none)'}; use .csv, "
                         ".parquet or .json")
    try:
        if p.stat().st_size > MAX_TABLE_BYTES:
            raise TableError(f"larger than the {MAX_TABLE_BYTES} bytes sbc reads as a table")
        return _check(_load(p, kind))
    except TableError:
        raise
    except RecursionError:
        raise TableError("JSON nested too deeply") from None
    except UnicodeDecodeError:
        raise TableError("not UTF-8 text") from None
    except OSError as e:
        raise TableError(f"cannot be read ({e.strerror or e})") from None
    except Exception as e:  # pandas/pyarrow raise many types for malformed files
        first = str(e).splitlines()[0] if str(e) else ""
        raise TableError(f"not a readable {kind} table ({type(e).__name__}: {first[:200]})"
                         ) from None


def _small_int(values: np.ndarray) -> np.ndarray:
    """Integers in the smallest signed dtype that holds them all."""
    if not values.size:
        return values
    lo, hi = int(values.min()), int(values.max())
    for dt in (np.int8, np.int16, np.int32):
        if np.iinfo(dt).min <= lo and hi <= np.iinfo(dt).max:
            return values.astype(dt)
    return values


def _joined(c: str, parts: list[Any]) -> Any:
    """One column from its chunks, compact."""
    from pandas.api.types import union_categoricals

    if c in TEXT_COLUMNS:
        return union_categoricals(parts, sort_categories=True) if parts else \
            pd.Categorical([], categories=pd.Index([], dtype=object))
    values = np.concatenate(parts) if parts else np.empty(0)
    if c == "success":
        return as_bool(pd.Series(values, name=c)).array
    if values.dtype.kind in "iu":
        return _small_int(values)
    return values


def read_columns(path: str | Path, columns: Sequence[str] = ANALYSIS_COLUMNS,
                 chunk_rows: int = 16_384) -> pd.DataFrame:
    """The given columns of a per-approach CSV table sbc wrote, read `chunk_rows` at a time.

    The values are `read_table`'s (text "" where empty, integers, numbers, `success` as
    booleans; an integer column with an empty cell is float64 there and here), in
    compact dtypes: text columns are categoricals with sorted categories, integer
    columns the smallest integer dtype that holds them. Columns the table lacks are
    left out. It does not check ranges: read inputs with `read_table`.

    Raises:
        TableError: the file cannot be read as CSV.
    """
    try:
        header = list(pd.read_csv(path, nrows=0).columns)
        use = [c for c in columns if c in header]
        dtype = {c: str for c in TEXT_COLUMNS if c in use}
        parts: dict[str, list[Any]] = {c: [] for c in use}
        for chunk in pd.read_csv(path, usecols=use, dtype=dtype,  # type: ignore[call-overload]
                                 chunksize=chunk_rows):
            for c in use:
                col = chunk[c]
                parts[c].append(pd.Categorical(col.fillna("").astype(str))
                                if c in TEXT_COLUMNS else col.to_numpy())
    except OSError as e:
        raise TableError(f"cannot be read ({e.strerror or e})") from None
    except (ValueError, pd.errors.ParserError) as e:
        raise TableError(f"not a readable csv table ({e})") from None
    kinds = {c: {p.dtype.kind for p in parts[c]} for c in use if c not in TEXT_COLUMNS}
    for c, k in kinds.items():  # a chunk with an empty cell: float64 for the whole column
        if "f" in k and len(k) > 1:
            parts[c] = [p.astype(float) for p in parts[c]]
    # Each column joined as its chunks are let go, and the frame made without a copy: the
    # chunks, the joined columns and a consolidated copy of them were 3x the table at once.
    joined = {c: _joined(c, parts.pop(c)) for c in use}
    return pd.DataFrame(joined, columns=use, copy=False)


def _tails(sources: Sequence[str]) -> dict[str, set[str]]:
    """Every path-component suffix of each source -> the sources that end with it."""
    index: dict[str, set[str]] = {}
    for src in sources:
        parts = src.replace("\\", "/").split("/")
        for i in range(len(parts)):
            index.setdefault("/".join(parts[i:]), set()).add(src)
    return index


def _modified(log: Path) -> float:
    """When a log last changed; a ROS 2 bag folder changes when any of its files does."""
    if log.is_dir():
        return max((f.stat().st_mtime for f in log.iterdir() if f.is_file()),
                   default=log.stat().st_mtime)
    return log.stat().st_mtime


def table_is_current(table: pd.DataFrame, table_path: Path, source: Source) -> str | None:
    """Why a folder's table cannot stand in for the folder's logs, or None when it can.

    The logs are the folder's own and, for a folder of run (or session) folders,
    theirs (`Source.runs`). It can when its rows are exactly those of the logs to
    read (every one of them has rows, no row names another log), it is newer than
    all of them, and, for each run folder, each log has as many rows as the
    manifest records approaches and the rows' seed and config digest are the run's.
    """
    groups = [(source.check, source.logs), *((r.check, r.logs) for r in source.runs)]
    logs = [f for _check, files in groups for f in files]
    if not logs and source.kind == "folder" and not source.runs:
        return None
    srcs = sorted(set(table["source"].astype(str))) if "source" in table.columns else []
    index = _tails(srcs)
    rels = {f: f.relative_to(source.path).as_posix() for f in logs}
    uncovered = [f for f, rel in rels.items() if rel not in index]
    if uncovered:
        return f"it has no rows of {len(uncovered)} log(s) in the folder"
    matched = set().union(*(index[rel] for rel in rels.values())) if rels else set()
    extra = [s for s in srcs if s not in matched]
    if extra:
        return f"it has rows of {len(extra)} log(s) that are not in the run, e.g. {extra[0]}"
    newest = max((_modified(f) for f in logs), default=0.0)
    if table_path.stat().st_mtime < newest:
        return "a log in the folder is newer than it"
    for check, files in groups:
        if check is not None:
            why = _agrees_with_run(table, check, {f: rels[f] for f in files}, index)
            if why is not None:
                return why
    return None


def _agrees_with_run(table: pd.DataFrame, check: RunCheck, rels: dict[Path, str],
                     index: dict[str, set[str]]) -> str | None:
    """Why the table's rows of one run's logs disagree with its manifest, or None."""
    run = check.manifest
    if not rels:
        return None
    sources = table["source"].astype(str)
    counts = sources.value_counts()
    for f, rel in rels.items():
        entry = run.written_index.get(f.relative_to(run.folder).as_posix())
        want = entry.outcomes if entry is not None else None
        have = sum(int(counts[s]) for s in index[rel])
        if want is not None and have != want:
            return f"it has {have} row(s) of {rel}, the manifest records {want}"
    mine = sources.isin(set().union(*(index[r] for r in rels.values())))
    for col, key in (("seed", "seed"), ("config_digest", "config_digest")):
        want = run.data.get(key)
        if col in table.columns and want is not None:
            values = {str(v) for v in table.loc[mine, col].dropna().tolist() if str(v) != ""}
            if values and values != {str(want)}:
                return f"its {col} ({', '.join(sorted(values))}) is not the run's ({want})"
    return None


def _plain(v: Any) -> Any:
    if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
        return None
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    return str(v)


def _source_rows(rows: pd.DataFrame, cols: list[str], floats: list[str]
                 ) -> tuple[tuple[Any, ...], np.ndarray]:
    """A source's rows as (exact key of the non-float columns, float matrix), sorted."""
    exact = [c for c in cols if c not in floats]
    keyed = sorted(
        ((tuple(_plain(v) for v in r[:len(exact)]), tuple(float(x) for x in r[len(exact):]))
         for r in rows[exact + floats].itertuples(index=False)),
        key=lambda kv: (repr(kv[0]), kv[1]))
    key = tuple(k for k, _ in keyed)
    values = np.array([v for _, v in keyed], dtype=float).reshape(len(keyed), len(floats))
    return key, values


def duplicate_sources(table: pd.DataFrame) -> list[tuple[str, str]]:
    """(duplicate, first) for each source whose rows repeat an earlier source's.

    Two sources are the same trial when their rows match on every column but
    `source`: text, integer and boolean columns exactly, numbers to a relative
    1e-8 (so a CSV or JSON round trip, which rounds, still matches): the same
    session metadata and the same content. Sources are first grouped by a hash
    of their exact columns (vectorised); only sources that share one are
    compared value by value.
    """
    if "source" not in table.columns or table.empty:
        return []
    cols = [c for c in table.columns if c != "source"]
    floats = [c for c in cols if pd.api.types.is_float_dtype(table[c])]
    exact = [c for c in cols if c not in floats]
    src = table["source"].astype(str)
    h = (pd.util.hash_pandas_object(table[exact].astype(str), index=False).to_numpy()
         if exact else np.zeros(len(table), dtype=np.uint64))
    keys = pd.DataFrame({"source": src, "lo": (h & 0xFFFFFFFF).astype(np.int64),
                         "hi": (h >> np.uint64(32)).astype(np.int64)})
    sig = keys.groupby("source", sort=False).agg(n=("lo", "size"), lo=("lo", "sum"),
                                                 hi=("hi", "sum"))
    order = {s: i for i, s in enumerate(pd.unique(src))}
    dups: list[tuple[str, str]] = []
    for _key, group in sig.groupby(["n", "lo", "hi"], sort=False):
        if len(group) < 2:
            continue
        names = sorted(group.index, key=order.__getitem__)
        kept: list[tuple[str, tuple[Any, ...], np.ndarray]] = []
        for name in names:
            key, values = _source_rows(table.loc[src == name], cols, floats)
            same = next((first for first, k, v in kept if k == key and
                         np.allclose(v, values, rtol=1e-8, atol=1e-10, equal_nan=True)), None)
            if same is not None:
                dups.append((name, same))
            else:
                kept.append((name, key, values))
    return sorted(dups, key=lambda d: order[d[0]])


def duplicate_recordings(table: pd.DataFrame) -> list[tuple[str, str, str]]:
    """(duplicate, first, recording) for each source whose `recording` an earlier source has.

    `recording` (mapped logs) says what the recording holds whatever mapping read it, so
    the same trial read twice (two session tables, two mappings, a copy in another storage)
    is caught even when the two readings' rows differ.
    """
    if not {"source", "recording"} <= set(table.columns) or table.empty:
        return []
    pairs = table[["source", "recording"]].astype(str).drop_duplicates()
    pairs = pairs[pairs["recording"].str.strip() != ""]
    first: dict[str, str] = {}
    out = []
    for src, rec in pairs.itertuples(index=False, name=None):
        if rec in first and first[rec] != src:
            out.append((src, first[rec], rec))
        else:
            first.setdefault(rec, src)
    return out


def write_table(df: pd.DataFrame, path: Path, fmt: str) -> Path:
    """Write a table atomically in csv, parquet or json (an array of records)."""
    if fmt == "parquet":
        with AtomicFile(path, "wb") as f:
            df.to_parquet(f.stream, index=False)
    else:
        with AtomicFile(path, "w") as f:
            if fmt == "csv":
                df.to_csv(f.stream, index=False)
            else:
                f.write(df.to_json(orient="records", double_precision=15) + "\n")
    return path


class StepTableWriter:
    """Streams per-step chunks to a temporary file; `commit` renames it into place."""

    def __init__(self, path: Path, fmt: str, columns: Sequence[str]):
        self.path, self.fmt, self.columns = path, fmt, list(columns)
        self.rows = 0
        self._pq: Any = None
        self._file = AtomicFile(path, "wb" if fmt == "parquet" else "w")
        if fmt == "json":
            self._file.write("[")

    def __call__(self, df: pd.DataFrame) -> None:
        """Append one file's steps."""
        if df.empty:
            return
        if self.fmt == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq
            if self._pq is None:
                table = pa.Table.from_pandas(df, preserve_index=False)
                self._pq = pq.ParquetWriter(self._file.stream, table.schema)
            else:
                table = pa.Table.from_pandas(df, schema=self._pq.schema, preserve_index=False)
            self._pq.write_table(table)
        elif self.fmt == "csv":
            df.to_csv(self._file.stream, index=False, header=self.rows == 0)
        else:
            body = df.to_json(orient="records", double_precision=15)[1:-1]
            self._file.write(("," if self.rows else "") + body)
        self.rows += len(df)

    def commit(self) -> None:
        """Finish the file and rename it into place."""
        if self.fmt == "parquet":
            if self._pq is None:
                pd.DataFrame(columns=self.columns).to_parquet(self._file.stream, index=False)
            else:
                self._pq.close()
                self._pq = None
        elif self.fmt == "csv" and self.rows == 0:
            self._file.write(",".join(self.columns) + "\n")
        elif self.fmt == "json":
            self._file.write("]\n")
        self._file.commit()

    def discard(self) -> None:
        """Drop the temporary file (idempotent)."""
        if self._pq is not None:
            with contextlib.suppress(Exception):  # closing a writer of a file being dropped
                self._pq.close()
            self._pq = None
        self._file.discard()
