"""The experiment part of a run: condition labels, trials, questionnaires, comparisons.

Experiment rows are the per-approach rows (docs/metrics.md) with an
experiment condition: the `condition` column when the log or its session
table gives one, else, for a row without simulation levels, the label of
the config's `[experiment]` condition whose wrong-target period and autonomy
offset match `intent_tau_s` and `autonomy_offset_m`. `experiment_analysis`
labels them, summarises them per trial, scores and joins the
questionnaires, and compares every policy with the bell-shaped one per
condition at the experiment thresholds (`stats.exp_thresholds`), for the
approach measures and for the two questionnaire portions. It returns data;
the report draws it and `sbc_cli.check.experiment` judges it. This module
must not read logs (it gets the table) or draw.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sbc_cli.config import Config, ExperimentConfig
from sbc_cli.files.questionnaire import (
    KEY_COLUMNS,
    SCORE_COLUMNS,
    Questionnaires,
    join_scores,
    load_questionnaires,
)
from sbc_cli.model.policies import POLICY_LABELS
from sbc_cli.stats.compare import CompareResult, CompareSpec, compare
from sbc_cli.stats.defaults import DEFAULT_MEASURES
from sbc_cli.stats.nested import UNIT, nested_compare

__all__ = [
    "SCORE_MEASURES",
    "TRIAL_COLUMNS",
    "ExperimentData",
    "condition_labels",
    "condition_order",
    "experiment_analysis",
    "experiment_rows",
    "sort_by_condition",
    "trial_table",
]

SCORE_MEASURES: tuple[str, ...] = ("positive_score", "negative_score")
"""The questionnaire measures compared per condition (Fig. 14)."""

TRIAL_COLUMNS: tuple[str, ...] = (
    "participant", "condition", "policy", "trial", "trial_order", "source", "approaches",
    "successes", "success_rate", "median_completion_time", "mean_helpfulness",
    "mean_friendliness", "positive_score", "negative_score",
)
"""Columns of `ExperimentData.trials`: one row per recorded trial."""

_NO_SUCCESS_WARNING = "the table has no success column"
EXPERIMENT_KINDS = ("", "experiment")
"""`session_kind` values whose rows can be experiment rows."""


def _text(table: pd.DataFrame, column: str) -> pd.Series:
    if column not in table.columns:
        return pd.Series("", index=table.index, dtype=object)
    return table[column].map(lambda v: "" if v is None or (isinstance(v, float) and
                                                          math.isnan(v)) or v is pd.NA
                             else str(v).strip())


def _number(table: pd.DataFrame, column: str) -> pd.Series:
    if column not in table.columns:
        return pd.Series(np.nan, index=table.index)
    return pd.to_numeric(table[column], errors="coerce")


def condition_labels(table: pd.DataFrame, config: ExperimentConfig) -> pd.Series:
    """Each row's experiment condition: its `condition`, else the matching pair's label.

    Rows with simulation levels (intent_level and autonomy_level) and no
    `condition` get "" (they are simulation rows), and so do rows whose
    `session_kind` is set to anything but "experiment" (practice trials, a lone
    `sbc teleop` session, an example bag).
    """
    given = _text(table, "condition")
    placed = _number(table, "intent_level").notna() & _number(table, "autonomy_level").notna()
    tau, off = _number(table, "intent_tau_s"), _number(table, "autonomy_offset_m")
    kind = _text(table, "session_kind")
    out = given.where(kind.isin(EXPERIMENT_KINDS), "")
    todo = (out == "") & kind.isin(EXPERIMENT_KINDS) & ~placed & tau.notna() & off.notna()
    for label, t, o in zip(config.conditions, config.condition_intent_s,
                           config.condition_autonomy_m, strict=True):
        hit = todo & np.isclose(tau, t, rtol=0, atol=1e-9) & np.isclose(off, o, rtol=0,
                                                                          atol=1e-9)
        out[hit] = label
    return out


def condition_order(labels: Sequence[str], config: ExperimentConfig) -> list[str]:
    """The config's conditions present, in its order, then any other label sorted."""
    present = {str(v) for v in labels if str(v)}
    known = [c for c in config.conditions if c in present]
    return known + sorted(present - set(known))


def experiment_rows(table: pd.DataFrame, config: ExperimentConfig) -> pd.DataFrame:
    """The rows with an experiment condition, with `condition` filled in."""
    labels = condition_labels(table, config)
    rows = table.loc[labels != ""].copy()
    rows["condition"] = labels[rows.index].astype(object)
    return rows.reset_index(drop=True)


def _trial_keys(rows: pd.DataFrame) -> pd.DataFrame:
    keys = pd.DataFrame({c: _text(rows, c) for c in ("participant", "condition", "policy",
                                                     "source")})
    for c in ("trial", "trial_order"):
        keys[c] = _number(rows, c)
    return keys


def trial_table(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per trial (log file): its approaches, success rate and mean measures."""
    if rows.empty:
        return pd.DataFrame(columns=list(TRIAL_COLUMNS))
    data = _trial_keys(rows)
    data["success"] = rows["success"].map(lambda v: str(v).strip().lower() in
                                          ("true", "1", "1.0")).to_numpy()
    for m in DEFAULT_MEASURES:
        data[m] = _number(rows, m).to_numpy()
    out = []
    keys = ["source", "participant", "condition", "policy", "trial", "trial_order"]
    for key, g in data.groupby(keys, dropna=False, sort=True):
        rec: dict[str, Any] = dict(zip(keys, key, strict=True))
        ok = g["success"].to_numpy(dtype=bool)
        times = g.loc[ok, "completion_time"].dropna()
        rec.update(approaches=len(g), successes=int(ok.sum()), success_rate=float(ok.mean()),
                   median_completion_time=float(times.median()) if len(times) else math.nan,
                   mean_helpfulness=float(g["helpfulness"].mean()),
                   mean_friendliness=float(g["friendliness"].mean()))
        out.append(rec)
    df = pd.DataFrame(out)
    for c in ("trial", "trial_order"):
        df[c] = pd.array([None if pd.isna(v) else int(v) for v in df[c]], dtype="Int64")
    df["positive_score"] = math.nan
    df["negative_score"] = math.nan
    return df[list(TRIAL_COLUMNS)]


@dataclass
class ExperimentData:
    """Everything the experiment figures and findings need.

    Attributes:
        rows: the per-approach experiment rows, `condition` filled in.
        trials: one row per trial, `TRIAL_COLUMNS`, with the questionnaire scores joined.
        scores: every scored questionnaire (`SCORE_COLUMNS`), joined to a trial or not.
        conditions: condition labels with data, the config's order first.
        policies: policies with data, the paper's order first.
        compare: the approach measures per condition at the experiment thresholds, with
            participants as the unit (`sbc_cli.stats.nested`) unless the spec says otherwise.
        score_compare: the questionnaire portions per condition, same thresholds and test.
        paper_compare, paper_score_compare: the same by Mann-Whitney over approaches (and
            questionnaires) as independent samples, as the paper tested; `sbc check` judges
            the paper's findings with these.
        questionnaires: what the questionnaire import found, or None without files.
        warnings: unlabelled experiment sessions, unmatched questionnaires, ...
    """

    rows: pd.DataFrame
    trials: pd.DataFrame
    scores: pd.DataFrame
    conditions: list[str]
    policies: list[str]
    compare: CompareResult | None = None
    score_compare: CompareResult | None = None
    questionnaires: Questionnaires | None = None
    warnings: list[str] = field(default_factory=list)
    paper_compare: CompareResult | None = None
    paper_score_compare: CompareResult | None = None

    @property
    def empty(self) -> bool:
        """True when there is neither an experiment approach nor a questionnaire."""
        result: bool = self.rows.empty and self.scores.empty
        return result

    @property
    def participants(self) -> list[str]:
        """Participant ids of the approaches and questionnaires, sorted."""
        ids = set(_text(self.rows, "participant")) | set(_text(self.scores, "participant"))
        return sorted(i for i in ids if i)

    @property
    def skipped(self) -> list[tuple[Path, str]]:
        """Questionnaire files that could not be used."""
        return list(self.questionnaires.skipped) if self.questionnaires else []

    @property
    def dropped(self) -> list[tuple[Path, str]]:
        """Questionnaire rows dropped for a bad value."""
        return list(self.questionnaires.dropped) if self.questionnaires else []


def _policies(*frames: pd.DataFrame) -> list[str]:
    present = {str(p) for f in frames if "policy" in f.columns for p in f["policy"]
               if str(p)}
    known = [p for p in POLICY_LABELS if p in present]
    return known + sorted(present - set(known))


def _compare(table: pd.DataFrame, measures: tuple[str, ...], config: Config,
             order: list[str], warnings: list[str], spec: CompareSpec) -> CompareResult | None:
    """Each policy against the reference per condition (or as `spec` says), rows in
    condition order: participants as the unit (`nested_compare`) unless the spec asks for
    Mann-Whitney over approaches or groups by the participant itself."""
    if table.empty:
        return None
    args = spec.arguments(config, measures, ("condition",), "exp")
    nested = spec.test == "auto" and UNIT not in args["group_by"]
    res = nested_compare(table, **args) if nested else compare(table, **args)
    warnings.extend(w for w in res.warnings if not w.startswith(_NO_SUCCESS_WARNING))
    return sort_by_condition(res, order)


def sort_by_condition(res: CompareResult, order: Sequence[str]) -> CompareResult:
    """The result's tables with their rows in condition order (stable otherwise)."""
    if "condition" not in res.group_by:
        return res
    rank = {c: k for k, c in enumerate(order)}
    for name in ("tests", "success"):
        df = getattr(res, name)
        if len(df):
            key = df["condition"].map(lambda c: rank.get(str(c), len(rank)))
            setattr(res, name, df.iloc[key.argsort(kind="stable")].reset_index(drop=True))
    return res


def experiment_analysis(table: pd.DataFrame, config: Config,
                        questionnaires: Sequence[Path] = (),
                        spec: CompareSpec | None = None) -> ExperimentData:
    """Label, summarise and compare the experiment rows of a table, with questionnaires.

    Args:
        table: per-approach rows of any kind (simulation rows are left out).
        config: `[experiment]` for labels and scoring, `stats.exp_thresholds`.
        questionnaires: questionnaire CSV files (see `find_questionnaires`).
        spec: how to compare (default: per condition at `stats.exp_thresholds`); its
            measures apply to the approaches, the questionnaires keep `SCORE_MEASURES`.
    """
    spec = spec or CompareSpec()
    ex = config.experiment
    warnings: list[str] = []
    rows = experiment_rows(table, ex) if len(table) else pd.DataFrame()
    kind = _text(table, "session_kind") if len(table) else pd.Series(dtype=object)
    unlabelled = int(((kind == "experiment") & (condition_labels(table, ex) == "")).sum()) \
        if len(table) else 0
    if unlabelled:
        warnings.append(f"{unlabelled} approach(es) of experiment sessions have no condition "
                        "(no condition label, and intent_tau_s/autonomy_offset_m match no "
                        "[experiment] condition); they are left out")
    q = load_questionnaires(list(questionnaires), ex) if questionnaires else None
    scores = q.scores if q is not None else pd.DataFrame(columns=list(SCORE_COLUMNS))
    if q is not None:
        warnings.extend(q.warnings)
    trials = trial_table(rows)
    if len(trials) and len(scores):
        trials, notes = join_scores(trials, scores)
        warnings.extend(notes)
    elif len(scores) and not len(trials):
        warnings.append(f"{len(scores)} questionnaire(s) but no experiment approach: only "
                        "the questionnaire figure can be drawn")
    conditions = condition_order([*_text(rows, "condition"), *_text(scores, "condition")], ex)
    measures = spec.measures or tuple(m for m in DEFAULT_MEASURES if m in rows.columns) \
        or DEFAULT_MEASURES
    cmp = _compare(rows, measures, config, conditions, warnings, spec)
    score_table = scores[[*KEY_COLUMNS, *SCORE_MEASURES]] if len(scores) else scores
    score_spec = dataclasses.replace(spec, measures=None)
    score_cmp = _compare(score_table, SCORE_MEASURES, config, conditions, warnings, score_spec)
    paper = dataclasses.replace(spec, test="mannwhitney")
    same = spec.test == "mannwhitney"
    return ExperimentData(
        rows=rows, trials=trials, scores=scores, conditions=conditions,
        policies=_policies(rows, scores), compare=cmp, score_compare=score_cmp,
        questionnaires=q, warnings=warnings,
        paper_compare=cmp if same else _compare(rows, measures, config, conditions, [], paper),
        paper_score_compare=score_cmp if same else _compare(
            score_table, SCORE_MEASURES, config, conditions, [],
            dataclasses.replace(paper, measures=None)))
