"""Per-approach metrics of any number of logs: success, time, helpfulness, friendliness.

`compute_metrics` expands files and folders to MCAP logs with
`sbc_cli.files.discover.find_logs` (sorted, so the output order is
deterministic; run folders verified against their manifest), reads one
file at a time (sbc's own format, or a foreign MCAP through a `Mapping`),
segments it into approaches, and reduces each approach to one row of the
documented column set (docs/metrics.md). Only the per-approach rows are kept across files, so
memory stays bounded by one file plus the table; the per-step table is
either streamed to a sink or, when asked for, collected. A file that cannot
be used is skipped with its reason. This module owns the reduction; the
measures themselves live in `measures.py`, file formats in `sbc_cli.logs`,
and it must not print, write files or import click.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sbc_cli.config import Config, InputsConfig
from sbc_cli.errors import ConfigError, LogError, SbcError, Status
from sbc_cli.files.discover import choose_config, discover, recording_kind
from sbc_cli.logs.container import Limits
from sbc_cli.logs.reader import (
    ApproachInfo,
    LogReadError,
    Session,
    open_mcap,
    read_sbc_session,
    segment_steps,
)
from sbc_cli.logs.schema import SESSION_METADATA
from sbc_cli.logs.validate import meta_float, meta_int, step_array_problem
from sbc_cli.metrics.measures import cosine, step_measures
from sbc_cli.recordings.mapping import Mapping, load_mapping
from sbc_cli.recordings.plausibility import plausibility_warnings
from sbc_cli.recordings.resample import read_mapped, read_session
from sbc_cli.recordings.sessions import SessionTables, apply_labels

__all__ = [
    "APPROACH_COLUMNS",
    "STEP_COLUMNS",
    "MetricsResult",
    "SessionLoader",
    "compute_metrics",
    "error_json",
    "load_session",
    "session_metrics",
    "approach_summary",
    "SUMMARY_KEYS",
]

APPROACH_COLUMNS: tuple[str, ...] = (
    "source", "policy", "intent_level", "autonomy_level", "intent_tau_s", "autonomy_offset_m",
    "set", "participant", "condition", "trial", "trial_order", "session_kind", "synthetic",
    "bolt",
    "approach", "n_steps", "success", "completion_time", "helpfulness", "friendliness",
    "sim_outcome", "outcome_agrees", "derived", "measures", "measures_note", "incomplete",
    "recording", "seed",
    "config_digest", "wrong_target_s", "wrong_closest_m", "wrong_reached_s",
    "end_to_nominal_m", "standstill_s", "sigma_n", "sigma_a",
)
"""The per-approach column set (docs/metrics.md), in this order."""

_VEC_STEP = ("tip", "x", "y", "m", "true", "nominal")
STEP_COLUMNS: tuple[str, ...] = (
    "source", "approach", "step", "t",
    *(f"{v}_{c}" for v in _VEC_STEP[:4] for c in "xyz"), "alpha",
    *(f"{v}_{c}" for v in _VEC_STEP[4:] for c in "xyz"),
    "dist_true", "helpfulness", "friendliness",
)
"""The per-step column set (docs/metrics.md)."""

_INT_COLUMNS = ("intent_level", "autonomy_level", "set", "trial", "trial_order", "bolt",
                "approach", "n_steps", "seed")
_FLOAT_COLUMNS = ("intent_tau_s", "autonomy_offset_m", "completion_time", "helpfulness",
                  "friendliness", "wrong_target_s", "wrong_closest_m", "wrong_reached_s",
                  "end_to_nominal_m", "standstill_s", "sigma_n", "sigma_a")
_STR_COLUMNS = ("source", "policy", "participant", "condition", "session_kind", "synthetic",
                "sim_outcome",
                "derived", "measures", "measures_note", "incomplete", "recording",
                "config_digest")
MEASURES: tuple[str, ...] = ("success", "completion_time", "helpfulness", "friendliness")
"""Every per-approach measure, in the `measures` column's order."""

StepSink = Callable[[pd.DataFrame], None]


@dataclass
class MetricsResult:
    """What `compute_metrics` returns.

    Attributes:
        approaches: one row per approach, columns `APPROACH_COLUMNS`.
        steps: one row per step (columns `STEP_COLUMNS`) when asked for without a sink.
        skipped: (file, reason) for every input that could not be used.
        summary: counts and means, as documented in docs/metrics.md.
        warnings: (file, warning) for every file read with a warning.
        incomplete: (run folder, reason) for runs whose manifest plans unwritten logs.
    """

    approaches: pd.DataFrame
    steps: pd.DataFrame | None = None
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    warnings: list[tuple[Path, str]] = field(default_factory=list)
    incomplete: list[tuple[Path, str]] = field(default_factory=list)

    @property
    def status(self) -> Status:
        """What was skipped, incomplete and warned about; nothing processed is a failure."""
        failed = []
        if self.summary.get("processed", 0) == 0:
            n = len(self.skipped)
            none = " (no log found: .mcap, .db3, .bag or a bag folder)"
            failed.append("no input could be processed" + (f" ({n} skipped)" if n else none))
        return Status(list(self.skipped), list(self.incomplete), failed,
                      [f"{p}: {w}" for p, w in self.warnings])

    def to_json(self, out: Path | None, steps_out: Path | None,
                strict: bool = False) -> dict[str, Any]:
        """The summary document of `sbc metrics --format json` (docs/metrics.md); `out` and
        `steps_out` are None when nothing was written."""
        return {**self.summary, "out": str(out) if out is not None else None,
                "steps_out": str(steps_out) if steps_out is not None else None,
                "exit_code": self.status.exit_code(strict)}


def error_json(inputs: Sequence[Path], error: SbcError) -> dict[str, Any]:
    """The `sbc metrics --format json` document when the command stopped before reading:
    the summary's keys, nothing processed, and why."""
    return {"inputs": len(inputs), "processed": 0, "skipped": 0, "error": str(error),
            "skipped_files": [], "warnings": [], "out": None, "steps_out": None,
            "exit_code": error.exit_code}


def load_session(path: str | Path, mapping: Mapping | None = None,
                 config: Config | None = None) -> Session:
    """Read one log: sbc's format when it has `sbc.session` metadata, else through mapping.

    A ROS bag (a bag folder, `.db3`, ROS 1 `.bag`) is always read through the mapping.

    Raises:
        LogError: naming the file and the problem.
    """
    cfg = config.inputs if config is not None else InputsConfig()
    limits = Limits(cfg.max_record_bytes, cfg.max_chunk_bytes, cfg.max_file_bytes,
                    cfg.max_metadata_bytes)
    kind = recording_kind(Path(path))
    if kind in ("mcap", None):
        with open_mcap(path, limits=limits) as src:
            if SESSION_METADATA in src.metadata or mapping is None:
                return read_sbc_session(src, cfg.alpha_tol, cfg.max_steps)
            session = read_session(mapping, src)
    elif mapping is None:
        raise LogReadError(path, "a ROS bag, not an sbc log; read it through a mapping file "
                                 "(--mapping of sbc metrics, compare or report, or a session "
                                 "table that names one; `sbc inspect` drafts one)")
    else:
        session = read_mapped(path, mapping, limits)
    seg = segment_steps(session.segment, session.true, session.has_events,
                        session.target_change_tol)
    why = step_array_problem(session.t, session.alpha, seg, cfg.alpha_tol)
    if why is not None:
        raise LogReadError(path, f"mapped steps: {why}")
    return session


class SessionLoader:
    """Reads each log with its session table's labels and mapping (docs/mapping.md).

    The nearest `sessions.toml`/`sessions.csv` in a log's folder or above it
    labels it and may name its mapping, which then wins over `mapping` (the
    one given for every other foreign file).
    """

    def __init__(self, mapping: Mapping | None):
        self.mapping = mapping
        self.tables = SessionTables()
        self._mappings: dict[Path, Mapping | ConfigError] = {}
        self.warnings: list[tuple[Path, str]] = []
        """(session table, warning): the given mapping overruled by a table's own."""
        self._overruled: set[Path] = set()

    def _mapping(self, file: Path) -> Mapping:
        if file not in self._mappings:
            try:
                self._mappings[file] = load_mapping(file)
            except ConfigError as e:
                self._mappings[file] = e
        got = self._mappings[file]
        if isinstance(got, ConfigError):
            raise got
        return got

    def _overrule(self, table: Path, named: Mapping) -> None:
        """A warning (once per table) when the table's mapping is not the one given."""
        given = self.mapping
        if given is None or table in self._overruled:
            return
        if dataclasses.replace(given, path=None) == dataclasses.replace(named, path=None):
            return
        self._overruled.add(table)
        self.warnings.append((table, f"names the mapping {named.path}, which reads the bags "
                                     "it governs instead of the mapping given "
                                     f"({given.path or given.name}); remove one of the two "
                                     "if that is not what you mean"))

    def load(self, path: Path, config: Config | None = None) -> Session:
        """The session of one file, labelled; raises LogError naming the file."""
        try:
            table = self.tables.for_log(path)
            named = table.mapping_for(path) if table is not None else None
            own = self._mapping(named) if named is not None else None
        except ConfigError as e:
            raise LogReadError(path, f"cannot be labelled: {e}") from None
        if table is not None and own is not None:
            self._overrule(table.path, own)
        mapping = own if own is not None else self.mapping
        session = load_session(path, mapping, config)
        if table is not None and table.listed(path):
            session.metadata, notes = apply_labels(session.metadata, table.labels(path),
                                                   table.path)
            session.warnings.extend(notes)
        elif table is not None and table.rows and "mapping" in session.metadata:
            # sbc's own logs carry their labels; a foreign one the table forgot may not
            session.warnings.append(f"not listed in the session table {table.path}")
        return session


def _metadata_columns(session: Session, config: Config) -> tuple[dict[str, Any], float]:
    """The per-approach columns the metadata gives, and the success radius, all checked.

    Levels must be integers within the config's levels; numbers must be finite.
    """
    meta, t = session.metadata, config.trial
    try:
        radius = meta_float(meta, "success_radius")
        levels = {"intent_level": meta_int(meta, "intent_level", 0, len(t.intent_levels_s) - 1),
                  "autonomy_level": meta_int(meta, "autonomy_level", 0,
                                             len(t.autonomy_levels_m) - 1)}
        numbers = {k: meta_float(meta, k, 0.0) for k in ("intent_tau_s", "autonomy_offset_m")}
        ints = {k: meta_int(meta, k) for k in ("set", "trial", "trial_order", "seed")}
    except ValueError as e:
        raise LogReadError(session.path, str(e)) from None
    if radius is None:
        radius = t.success_radius
    if not radius > 0:
        raise LogReadError(session.path, f"success radius {radius!r} is not > 0")
    base = {
        "source": str(session.path), "policy": meta.get("policy", ""), **levels, **numbers,
        "set": ints["set"], "participant": meta.get("participant", ""),
        "condition": meta.get("condition", ""), "trial": ints["trial"],
        "trial_order": ints["trial_order"], "session_kind": meta.get("session_kind", ""),
        "synthetic": "true" if meta.get("synthetic", "").strip().lower() in ("true", "1", "yes")
        else "",
        "seed": ints["seed"], "config_digest": meta.get("config_digest", ""),
        "derived": ",".join(session.derived),
        "measures": ",".join(m for m in MEASURES if m not in session.unsupported),
        "measures_note": "; ".join(f"{m}: {why}" for m, why in session.unsupported.items()),
        "incomplete": "", "recording": session.recording,
        **{k: _estimate(meta, k) for k in ("sigma_n", "sigma_a")},
    }
    return base, radius


def _estimate(meta: dict[str, str], key: str) -> float:
    """A recorded uncertainty estimate (m), NaN when absent or unusable.

    Informative only (`sbc check` reads the policies' estimates from them), so a
    bad value must not make a log unreadable that is otherwise fine.
    """
    try:
        value = meta_float(meta, key, 0.0)
    except ValueError:
        return math.nan
    return math.nan if value is None else value


def session_metrics(session: Session, config: Config, per_step: bool = False
                    ) -> tuple[list[dict[str, Any]], pd.DataFrame | None]:
    """Per-approach rows (dicts keyed by `APPROACH_COLUMNS`) and optionally the step table."""
    mc = config.metrics
    base, radius = _metadata_columns(session, config)

    v_cT = session.true - session.tip
    nan = np.full(session.n_steps, math.nan)
    H, F = step_measures(session.alpha, session.x, session.y, session.m, v_cT, mc.zero_speed,
                         mc.zero_distance)
    if "helpfulness" in session.unsupported:
        H = nan
    if "friendliness" in session.unsupported:
        F = nan
    dist = np.sqrt(np.einsum("ij,ij->i", v_cT, v_cT))
    inside = dist <= radius
    still = None  # the friendliness's "both zero" steps, by the measures' own zero test
    if "friendliness" not in session.unsupported:
        _, x_zero, m_zero = cosine(session.x, session.m, mc.zero_speed)
        still = x_zero & m_zero
    seg = segment_steps(session.segment, session.true, session.has_events,
                        session.target_change_tol)
    n_approaches = len(session.approaches) if session.has_events else \
        (int(seg.max()) + 1 if seg.size else 0)

    rows: list[dict[str, Any]] = []
    step_frames: list[pd.DataFrame] = []
    for k in range(n_approaches):
        idx = np.flatnonzero(seg == k)
        info = session.approaches[k] if session.has_events else None
        n = int(idx.size)
        if info is not None and info.incomplete is not None:
            rows.append(_incomplete_row(base, info, n))
            continue
        hit = idx[inside[idx]]
        t0 = float(session.t[idx[0]]) if n else math.nan
        if info is not None:
            bolt: Any = info.bolt
            index = info.index
            outcome = info.outcome or ""
        else:
            tid = session.true_id[idx[0]] if n else math.nan
            bolt = int(tid) if math.isfinite(tid) else None
            index, outcome = k, ""
        tip_success = bool(hit.size)
        dt = _median_step(session.t[idx])
        success, ctime = _outcome(session, info, tip_success,
                                  float(session.t[hit[0]]) - t0 if tip_success else math.nan,
                                  float(session.t[idx[-1]]) - t0 if n else math.nan)
        rows.append({
            **base,
            "bolt": bolt,
            "approach": index,
            "n_steps": n,
            "success": success,
            "completion_time": ctime,
            "helpfulness": float(H[idx].mean()) if n else math.nan,
            "friendliness": float(F[idx].mean()) if n else math.nan,
            "sim_outcome": outcome,
            "outcome_agrees": (tip_success == (outcome == "success")) if outcome else None,
            **_wrong_target(session, idx, t0, radius, dt),
            **_end_and_standstill(session, idx, still, dt),
        })
        if n == 0 and info is not None and info.summary:
            rows[-1].update(_from_summary(info.summary, base["derived"]))
        if per_step and n:
            step_frames.append(_step_frame(session, base["source"], index, idx, t0,
                                           (dist, H, F)))
    steps = None
    if per_step:
        steps = pd.concat(step_frames, ignore_index=True) if step_frames else _empty_steps()
    return rows, steps


def _step_frame(session: Session, source: str, index: int, idx: np.ndarray, t0: float,
                measures: tuple[np.ndarray, np.ndarray, np.ndarray]) -> pd.DataFrame:
    """The per-step rows of one approach (`STEP_COLUMNS`); `measures` is the session's
    distance to the true target, H_t and F_t."""
    dist, H, F = measures
    cols: dict[str, Any] = {"source": source, "approach": index, "step": np.arange(idx.size),
                            "t": session.t[idx] - t0}
    for name in _VEC_STEP:
        arr = getattr(session, name)[idx]
        for j, c in enumerate("xyz"):
            cols[f"{name}_{c}"] = arr[:, j]
    cols["alpha"] = session.alpha[idx]
    cols["dist_true"] = dist[idx]
    cols["helpfulness"] = H[idx]
    cols["friendliness"] = F[idx]
    return pd.DataFrame(cols, columns=list(STEP_COLUMNS))


def _incomplete_row(base: dict[str, Any], info: ApproachInfo, n: int) -> dict[str, Any]:
    """An approach whose end no rule matched: counted, never measured as if it ended."""
    nan = math.nan
    return {**base, "bolt": info.bolt, "approach": info.index, "n_steps": n, "success": None,
            "completion_time": nan, "helpfulness": nan, "friendliness": nan,
            "sim_outcome": "", "outcome_agrees": None, "measures": "",
            "measures_note": f"incomplete approach: {info.incomplete}",
            "incomplete": info.incomplete, "wrong_target_s": nan, "wrong_closest_m": nan,
            "wrong_reached_s": nan, "end_to_nominal_m": nan, "standstill_s": nan}


SUMMARY_KEYS = ("n_steps", "success", "completion_time", "helpfulness", "friendliness",
                "outcome_agrees", "wrong_target_s", "wrong_closest_m", "wrong_reached_s",
                "end_to_nominal_m", "standstill_s")
"""The measures an end event's `summary` carries for an approach logged without its steps."""


def approach_summary(row: dict[str, Any]) -> dict[str, Any]:
    """The end event's `summary` of an approach from its metrics row (NaN as null)."""
    out = {}
    for k in SUMMARY_KEYS:
        v = row[k]
        out[k] = None if isinstance(v, float) and math.isnan(v) else v
    return out


def _from_summary(summary: dict[str, Any], derived: str) -> dict[str, Any]:
    """The measures of an approach logged without steps, as its end event states them."""
    out: dict[str, Any] = {}
    for k in SUMMARY_KEYS:
        v = summary.get(k)
        out[k] = (math.nan if v is None else float(v)) if k in _FLOAT_COLUMNS else v
    out["derived"] = ",".join(d for d in (derived, "summary") if d)
    return out


def _outcome(session: Session, info: ApproachInfo | None, tip_success: bool, tip_time: float,
             last_time: float) -> tuple[bool, float]:
    """(success, completion time) from the tip, or from the end event where the mapping says.

    With `event_outcome` the end event's outcome decides success (an approach
    without one falls back to the tip, with a warning); with `event_time` the
    completion time is the event's duration. A success the tip never shows
    takes the event's duration, else the approach's last step.
    """
    success, ctime = tip_success, tip_time
    if session.event_outcome and info is not None:
        if info.outcome:
            success = info.outcome.lower() in session.success_outcomes
        else:
            session.warnings.append(f"approach {info.index} has no outcome in its end event; "
                                    "its success is the tip's")
    event_t = info.duration if info is not None else None
    if not success:
        return False, math.nan
    if session.event_time and event_t is not None:
        return True, float(event_t)
    if not math.isfinite(ctime):
        ctime = float(event_t) if event_t is not None else last_time
    return True, ctime


def _median_step(t: np.ndarray) -> float:
    """`np.median(np.diff(t))` (0 with fewer than two steps), without np.median's overhead.

    The same number: the middle difference, or the mean of the middle two
    ((a + b) / 2, as np.mean of two values); np.median itself wherever a
    difference is NaN.
    """
    n = t.size - 1
    if n < 1:
        return 0.0
    d = np.diff(t)
    half = n // 2
    if n % 2:
        mid = float(np.partition(d, half)[half])
    else:
        part = np.partition(d, (half - 1, half))
        mid = float((part[half - 1] + part[half]) / 2.0)
    return float(np.median(d)) if math.isnan(mid) or np.isnan(d).any() else mid


def _wrong_target(session: Session, idx: np.ndarray, t0: float, radius: float, dt: float
                  ) -> dict[str, float]:
    """The wrong-target period of one approach: how long, how close the tip came, when it arrived.

    The period is the steps whose nominal bolt is not the true one (sbc logs
    record both ids); `wrong_reached_s` is the first of them with the tip
    within the success radius of the robot's target. All NaN when the log
    has no nominal ids; `wrong_target_s` = 0 and the others NaN when the
    approach has no such step. `dt` is the approach's median step (`_median_step`).
    """
    nan = {"wrong_target_s": math.nan, "wrong_closest_m": math.nan, "wrong_reached_s": math.nan}
    if session.nominal_id is None or idx.size == 0 or (session.nominal_id[idx] < 0).any():
        return nan
    wrong = idx[session.nominal_id[idx] != session.true_id[idx]]
    if wrong.size == 0:
        return {**nan, "wrong_target_s": 0.0}
    gap = session.nominal[wrong] - session.tip[wrong]
    d = np.sqrt(np.einsum("ij,ij->i", gap, gap))
    near = wrong[d <= radius]
    return {"wrong_target_s": wrong.size * dt, "wrong_closest_m": float(d.min()),
            "wrong_reached_s": float(session.t[near[0]]) - t0 if near.size else math.nan}


def _end_and_standstill(session: Session, idx: np.ndarray, still: np.ndarray | None,
                        dt: float) -> dict[str, float]:
    """Where the approach ended relative to the robot's target, and how long nobody moved.

    `end_to_nominal_m` is the tip's distance to the nominal target at the last
    step (NaN when the log has no nominal target); `standstill_s` counts the
    steps with both |x_t| and |m_t| at most the zero speed (the friendliness's
    "both zero" case, F_t = 1) times the median step, NaN when the log cannot
    give friendliness (no human input or command). `still` marks the session's
    steps with both speeds zero (None without friendliness); `dt` is the
    approach's median step.
    """
    out = {"end_to_nominal_m": math.nan, "standstill_s": math.nan}
    if idx.size == 0:
        return out
    gap = session.nominal[idx[-1]] - session.tip[idx[-1]]
    out["end_to_nominal_m"] = float(np.sqrt(gap @ gap))
    if still is not None:
        out["standstill_s"] = float(still[idx].sum()) * dt
    return out


def _empty_steps() -> pd.DataFrame:
    df = pd.DataFrame({c: pd.Series(dtype="float64") for c in STEP_COLUMNS})
    df["source"] = df["source"].astype(object)
    return df


def approaches_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """The per-approach table with the documented column order and dtypes."""
    df = pd.DataFrame(rows, columns=list(APPROACH_COLUMNS))
    for c in _INT_COLUMNS:
        df[c] = pd.array([None if v is None or (isinstance(v, float) and math.isnan(v)) else
                          int(v) for v in df[c]], dtype="Int64")
    for c in _FLOAT_COLUMNS:
        df[c] = pd.to_numeric(df[c], errors="coerce").astype("float64")
    for c in _STR_COLUMNS:
        df[c] = df[c].fillna("").astype(str).astype(object)
    # an incomplete approach has no success value: nullable only where one is empty
    df["success"] = df["success"].astype("boolean" if df["success"].isna().any() else bool)
    df["outcome_agrees"] = pd.array(list(df["outcome_agrees"]), dtype="boolean")
    return df


def _mean(s: pd.Series) -> float | None:
    v = s.dropna()
    return float(v.mean()) if len(v) else None


def _summary(table: pd.DataFrame, n_inputs: int, n_processed: int, n_steps: int,
             skipped: list[tuple[Path, str]], derived: dict[str, int], metrics: Any
             ) -> dict[str, Any]:
    unended = table["incomplete"] != ""
    df = table.loc[~unended].astype({"success": bool})
    compared = df["outcome_agrees"].notna()

    def block(d: pd.DataFrame) -> dict[str, Any]:
        n = len(d)
        return {
            "approaches": n,
            "successes": int(d["success"].sum()),
            "success_rate": float(d["success"].mean()) if n else None,
            "mean_completion_time": _mean(d.loc[d["success"], "completion_time"]),
            "mean_helpfulness": _mean(d["helpfulness"]),
            "mean_friendliness": _mean(d["friendliness"]),
        }

    return {
        "inputs": n_inputs,
        "processed": n_processed,
        "skipped": len(skipped),
        "steps": n_steps,
        **block(df),
        "approaches_without_end": int(unended.sum()),
        "outcomes_compared": int(compared.sum()),
        "outcomes_agree": int(df.loc[compared, "outcome_agrees"].astype(bool).sum()),
        "derived": dict(sorted(derived.items())),
        "by_policy": {str(p): block(g) for p, g in df.groupby("policy", sort=True)},
        "zero_speed": metrics.zero_speed,
        "zero_distance": metrics.zero_distance,
        "skipped_files": [{"file": str(p), "reason": r} for p, r in skipped],
    }


def _read_one(path: Path, config: Config, loader: SessionLoader, want_steps: bool
              ) -> tuple[list[dict[str, Any]], pd.DataFrame | None, Session] | str:
    """One file's rows, steps and session, or the reason it cannot be used."""
    try:
        session = loader.load(path, config)
        rows, steps = session_metrics(session, config, want_steps)
        if "mapping" in session.metadata or session.metadata.get("source") == "sbc teleop":
            session.warnings.extend(plausibility_warnings(
                session, config.plausibility, config.metrics.zero_speed))
        return rows, steps, session
    except LogReadError as e:
        return e.problem
    except LogError as e:
        return str(e)
    except (MemoryError, RecursionError, OverflowError) as e:
        return f"too large or too deeply nested to read ({type(e).__name__})"
    except Exception as e:  # one file never takes the batch down (docs/robustness.md)
        return (f"cannot be read ({type(e).__name__}: {str(e)[:200]}); if the file is valid "
                "this is a bug in sbc")


def compute_metrics(inputs: list[Path], config: Config | None = None,
                    mapping: Mapping | None = None, per_step: bool = False, *,
                    step_sink: StepSink | None = None) -> MetricsResult:
    """Metrics of every approach in the given log files and folders.

    Args:
        inputs: files and folders (searched recursively for `*.mcap`; run folders
            give only the logs their manifest verifies).
        config: supplies `metrics.zero_speed`, `metrics.zero_distance`, the value checks
            of `[inputs]` and the fallback `trial.success_radius`; default the first run
            manifest's config, else the documented defaults.
        mapping: how to read MCAP files that are not sbc logs; None reads sbc logs only.
        per_step: also return the per-step table (collected in memory).
        step_sink: instead of collecting it, hand each file's step table to this
            callable as soon as the file is done (bounded memory).

    Returns:
        A MetricsResult; unusable files are listed in `skipped`, not raised.

    Raises:
        NoInputError: none of the inputs exists.
    """
    found = discover(inputs)
    found.require_some()
    config = choose_config(found, config)[0]
    files = found.logs
    skipped = list(found.skipped)
    skipped += [(s.path, "a per-approach table, not a log") for s in found.sources
                if s.kind == "table"]
    loader = SessionLoader(mapping)
    n_inputs = len(files) + len(skipped)
    want_steps = per_step or step_sink is not None
    rows: list[dict[str, Any]] = []
    steps: list[pd.DataFrame] = []
    derived: dict[str, int] = {}
    warnings: list[tuple[Path, str]] = []
    partial: list[dict[str, str]] = []
    processed = n_steps = 0
    for path in files:
        got = _read_one(path, config, loader, want_steps)
        if isinstance(got, str):
            skipped.append((path, got))
            continue
        file_rows, file_steps, session = got
        processed += 1
        warnings.extend((path, w) for w in session.warnings)
        if session.unsupported:
            partial.append({"file": str(path), "measures": file_rows[0]["measures"]
                            if file_rows else "", "note": "; ".join(
                                f"{m}: {why}" for m, why in session.unsupported.items())})
        n_steps += sum(r["n_steps"] for r in file_rows if not r["incomplete"])
        for d in session.derived:
            derived[d] = derived.get(d, 0) + 1
        del session, got  # one file's session at a time
        rows.extend(file_rows)
        if file_steps is not None:
            if step_sink is not None:
                step_sink(file_steps)
            else:
                steps.append(file_steps)
    warnings.extend(loader.warnings)
    df = approaches_frame(rows)
    steps_df = None
    if per_step and step_sink is None:
        steps_df = pd.concat(steps, ignore_index=True) if steps else _empty_steps()
    summary = _summary(df, n_inputs, processed, n_steps, skipped, derived, config.metrics)
    summary["partial_files"] = partial
    summary["warnings"] = [{"file": str(p), "warning": w} for p, w in warnings]
    summary["incomplete"] = [{"run": str(p), "reason": r} for p, r in found.incomplete]
    return MetricsResult(df, steps_df, skipped, summary, warnings, list(found.incomplete))
