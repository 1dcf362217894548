"""Post-trial questionnaires: import the CSV, score the two portions, join to trials.

The paper gives each participant an eight-statement questionnaire after every
trial and plots, per condition and policy, the summed scores of its positive
and of its negative statements, "the higher the score is, the better" for
both (Fig. 14). The CSV (docs/experiments.md) is long format, one row per
statement answered: `participant,condition,policy,trial,statement,agreement`.
Which statements are positive, how many there are and the Likert scale come
from the config's `[experiment]` section; negative statements are
reverse-scored (`likert_min + likert_max - agreement`) before summing so that
a higher negative-portion score also means a better opinion of the robot.

A file that cannot be read, or lacks a column, is skipped with its reason; a
row with a bad value is dropped with its line number (data lost, the CLI's
exit 3); a file with only the header holds no answers, which loses nothing
(a note, not a skip: an experiment session recorded without a questionnaire
by an earlier sbc has such a file); a questionnaire portion with a statement
missing is left unscored rather than summed short. This module owns the format and the scoring; it
reads only the CSV files it is given and must not read logs or draw.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sbc_cli.config import ExperimentConfig
from sbc_cli.errors import LogError
from sbc_cli.files.atomic import write_text
from sbc_cli.files.formats import QUESTIONNAIRE_NAME

__all__ = [
    "ANSWER_COLUMNS",
    "KEY_COLUMNS",
    "QUESTIONNAIRE_NAME",
    "SCORE_COLUMNS",
    "QuestionnaireError",
    "Questionnaires",
    "find_questionnaires",
    "is_questionnaire",
    "join_scores",
    "load_questionnaires",
    "read_questionnaire",
    "score_answers",
    "read_answer_rows",
    "write_answer_rows",
]

KEY_COLUMNS: tuple[str, ...] = ("participant", "condition", "policy", "trial")
"""What identifies one questionnaire (one trial of one participant)."""
ANSWER_COLUMNS: tuple[str, ...] = (*KEY_COLUMNS, "statement", "agreement")
"""The CSV's header, in this order (extra columns are ignored)."""
SCORE_COLUMNS: tuple[str, ...] = (*KEY_COLUMNS, "positive_score", "negative_score",
                                  "answered", "source")
"""Columns of `Questionnaires.scores`."""


class QuestionnaireError(LogError):
    """A questionnaire file that cannot be used at all."""


@dataclass
class Questionnaires:
    """What `load_questionnaires` returns.

    Attributes:
        answers: every kept answer, columns `ANSWER_COLUMNS` plus `source`, `line`.
        scores: one row per questionnaire, columns `SCORE_COLUMNS`; a portion with a
            statement unanswered is NaN.
        skipped: (file, reason) for files that could not be used.
        dropped: (file, reason) for rows dropped for a bad value (data lost).
        warnings: unscored portions, unknown conditions and the like.
    """

    answers: pd.DataFrame
    scores: pd.DataFrame
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    dropped: list[tuple[Path, str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def partial(self) -> bool:
        """True when a file was skipped or a row dropped."""
        return bool(self.skipped or self.dropped)


def is_questionnaire(path: Path) -> bool:
    """True for a CSV whose header has the questionnaire's columns."""
    if path.suffix.lower() != ".csv" or not path.is_file():
        return False
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            header = next(csv.reader(fh), [])
    except (OSError, UnicodeDecodeError, csv.Error):
        return False
    return set(ANSWER_COLUMNS) <= {h.strip() for h in header}


def find_questionnaires(inputs: Iterable[str | Path]) -> list[Path]:
    """Questionnaire files among the inputs: folders searched for `questionnaire.csv`.

    Files named directly count when their header is a questionnaire's. Hidden
    folders and files are skipped; the result is sorted and without duplicates.
    """
    found: list[Path] = []
    seen: set[Path] = set()
    for raw in inputs:
        p = Path(raw)
        if p.is_dir():
            cands = sorted(f for f in p.rglob(QUESTIONNAIRE_NAME)
                           if f.is_file() and not any(part.startswith(".")
                                                      for part in f.relative_to(p).parts))
        else:
            cands = [p] if is_questionnaire(p) else []
        for f in cands:
            if f.resolve() not in seen:
                seen.add(f.resolve())
                found.append(f)
    return found


def _int(text: str, what: str) -> int:
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{what} {text!r} is not an integer") from None
    if not math.isfinite(v) or v != int(v):
        raise ValueError(f"{what} {text!r} is not an integer")
    return int(v)


def _row(rec: dict[str, str], config: ExperimentConfig) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in ("participant", "condition", "policy"):
        v = (rec.get(key) or "").strip()
        if not v:
            raise ValueError(f"empty {key}")
        out[key] = v
    trial = _int((rec.get("trial") or "").strip(), "trial")
    if trial < 0:
        raise ValueError(f"trial {trial} is negative")
    statement = _int((rec.get("statement") or "").strip(), "statement")
    if not 1 <= statement <= config.statements:
        raise ValueError(f"statement {statement} is not in 1..{config.statements}")
    agreement = _int((rec.get("agreement") or "").strip(), "agreement")
    if not config.likert_min <= agreement <= config.likert_max:
        raise ValueError(f"agreement {agreement} is outside the scale "
                         f"{config.likert_min}..{config.likert_max}")
    out.update(trial=trial, statement=statement, agreement=agreement)
    return out


def read_questionnaire(path: str | Path, config: ExperimentConfig
                       ) -> tuple[pd.DataFrame, list[tuple[Path, str]]]:
    """Read one questionnaire CSV.

    Returns:
        (answers, dropped): the kept rows (`ANSWER_COLUMNS`, `source`, `line`) and
        (file, "line N: reason") for each row dropped for a bad value. A file with
        only the header holds no answers: no rows, nothing dropped.

    Raises:
        QuestionnaireError: the file cannot be read or lacks a column.
    """
    p = Path(path)
    rows: list[dict[str, Any]] = []
    dropped: list[tuple[Path, str]] = []
    try:
        with open(p, encoding="utf-8-sig", newline="") as fh:
            reader = csv.DictReader(fh)
            header = [h.strip() for h in (reader.fieldnames or [])]
            missing = [c for c in ANSWER_COLUMNS if c not in header]
            if missing:
                raise QuestionnaireError(
                    f"{p}: not a questionnaire CSV: no column(s) {', '.join(missing)} "
                    f"(header: {','.join(header) or '(empty)'}; expected "
                    f"{','.join(ANSWER_COLUMNS)})")
            reader.fieldnames = header
            for rec in reader:
                line = reader.line_num
                try:
                    row = _row(rec, config)
                except ValueError as e:
                    dropped.append((p, f"line {line}: {e}; row dropped"))
                    continue
                rows.append({**row, "source": str(p), "line": line})
    except FileNotFoundError:
        raise QuestionnaireError(f"{p}: no such file") from None
    except UnicodeDecodeError:
        raise QuestionnaireError(f"{p}: not UTF-8 text") from None
    except (OSError, csv.Error) as e:
        raise QuestionnaireError(f"{p}: cannot read the CSV ({e})") from None
    df = pd.DataFrame(rows, columns=[*ANSWER_COLUMNS, "source", "line"])
    return df, dropped


def _dedupe(answers: pd.DataFrame, warnings: list[str], dropped: list[tuple[Path, str]]
            ) -> pd.DataFrame:
    """One answer per (questionnaire, statement): equal repeats kept once, conflicts dropped."""
    key = [*KEY_COLUMNS, "statement"]
    dup = answers.duplicated(subset=key, keep=False)
    if not dup.any():
        return answers
    keep = ~dup
    for _, g in answers[dup].groupby(key, sort=True):
        first = g.iloc[0]
        where = f"{first['source']} lines {', '.join(str(v) for v in g['line'])}"
        if g["agreement"].nunique() == 1:
            keep[g.index[0]] = True
            warnings.append(f"{where}: the same answer to statement {first['statement']} "
                            f"of {_who(first)} repeated; counted once")
        else:
            dropped.append((Path(str(first["source"])),
                            f"{where}: conflicting answers to statement {first['statement']} "
                            f"of {_who(first)}; all dropped"))
    return answers[keep]


def _who(r: Any) -> str:
    return f"{r['participant']} {r['condition']} {r['policy']} trial {r['trial']}"


def score_answers(answers: pd.DataFrame, config: ExperimentConfig
                  ) -> tuple[pd.DataFrame, list[str]]:
    """Sum each questionnaire's positive and reverse-scored negative statements.

    Returns:
        (scores, warnings): `SCORE_COLUMNS` rows, a portion NaN when one of its
        statements is unanswered, and a warning per unscored portion.
    """
    positive = set(config.positive_statements)
    negative = set(range(1, config.statements + 1)) - positive
    flip = config.likert_min + config.likert_max
    warnings: list[str] = []
    rows: list[dict[str, Any]] = []
    for key, g in answers.groupby(list(KEY_COLUMNS), sort=True):
        got = dict(zip(g["statement"].astype(int), g["agreement"].astype(int), strict=True))
        row: dict[str, Any] = dict(zip(KEY_COLUMNS, key, strict=True))
        for name, part in (("positive", positive), ("negative", negative)):
            lack = sorted(part - set(got))
            if lack:
                row[f"{name}_score"] = math.nan
                warnings.append(f"questionnaire of {_who(row)} lacks statement(s) "
                                f"{', '.join(map(str, lack))}: its {name} portion is not scored")
            else:
                vals = [got[k] if name == "positive" else flip - got[k] for k in part]
                row[f"{name}_score"] = float(sum(vals))
        row["answered"] = len(got)
        row["source"] = ", ".join(sorted(set(g["source"].astype(str))))
        rows.append(row)
    return pd.DataFrame(rows, columns=list(SCORE_COLUMNS)), warnings


def load_questionnaires(paths: Sequence[str | Path], config: ExperimentConfig
                        ) -> Questionnaires:
    """Read and score every questionnaire file; unusable files are skipped, not raised."""
    frames: list[pd.DataFrame] = []
    skipped: list[tuple[Path, str]] = []
    dropped: list[tuple[Path, str]] = []
    warnings: list[str] = []
    for p in paths:
        try:
            df, lost = read_questionnaire(p, config)
        except QuestionnaireError as e:
            skipped.append((Path(p), str(e).removeprefix(f"{p}: ")))
            continue
        dropped.extend(lost)
        if len(df):
            frames.append(df)
        elif not lost:  # nothing lost: a questionnaire not (yet) answered
            warnings.append(f"{p}: no answers (only a header)")
    answers = pd.concat(frames, ignore_index=True) if frames else \
        pd.DataFrame(columns=[*ANSWER_COLUMNS, "source", "line"])
    answers = _dedupe(answers, warnings, dropped)
    unknown = sorted(set(answers["condition"].astype(str)) - set(config.conditions))
    if unknown:
        warnings.append(f"questionnaire condition(s) {', '.join(unknown)} are not in "
                        f"experiment.conditions ({', '.join(config.conditions)})")
    scores, notes = score_answers(answers, config)
    return Questionnaires(answers.reset_index(drop=True), scores, skipped, dropped,
                          warnings + notes)


def join_scores(trials: pd.DataFrame, scores: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """Attach each trial's questionnaire scores; say which side has no partner.

    `trials` has one row per trial with the `KEY_COLUMNS` (trial may be empty);
    scores join on all four keys, or on (participant, condition, policy) for a
    trial without a trial number when that questionnaire is the only one.

    Returns:
        (trials with positive_score / negative_score columns, warnings).
    """
    out = trials.copy()
    out["positive_score"] = math.nan
    out["negative_score"] = math.nan
    warnings: list[str] = []
    if scores.empty:
        return out, warnings
    used: set[int] = set()
    for i, r in out.iterrows():
        same = scores[(scores["participant"] == r["participant"])
                      & (scores["condition"] == r["condition"])
                      & (scores["policy"] == r["policy"])]
        trial = r.get("trial")
        if trial is not None and not pd.isna(trial):
            same = same[same["trial"] == int(trial)]
        if len(same) == 1:
            j = int(same.index[0])
            used.add(j)
            out.at[i, "positive_score"] = same.at[j, "positive_score"]
            out.at[i, "negative_score"] = same.at[j, "negative_score"]
        elif len(same) > 1:
            warnings.append(f"trial of {_who(r)} matches {len(same)} questionnaires; none "
                            "joined (give the trial number)")
    orphans = [j for j in scores.index if j not in used]
    if orphans:
        names = [_who(scores.loc[j]) for j in orphans[:5]]
        warnings.append(f"{len(orphans)} questionnaire(s) match no recorded trial (e.g. "
                        f"{'; '.join(names)}); they still count in the questionnaire figure")
    return out, warnings


def read_answer_rows(path: Path) -> list[dict[str, str]]:
    """The raw rows of an existing questionnaire CSV (none when there is no file).

    The reading rules of `read_questionnaire`: UTF-8 with or without a byte
    order mark, header names stripped, the `ANSWER_COLUMNS` required (extra
    columns kept as read); values are not checked here.

    Raises:
        QuestionnaireError: the file is not a questionnaire CSV.
    """
    if not path.exists():
        return []
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            reader = csv.DictReader(fh)
            header = [h.strip() for h in (reader.fieldnames or [])]
            missing = [c for c in ANSWER_COLUMNS if c not in header]
            if missing:
                raise QuestionnaireError(f"{path}: not a questionnaire CSV: no column(s) "
                                         f"{', '.join(missing)}")
            reader.fieldnames = header
            return list(reader)
    except UnicodeDecodeError:
        raise QuestionnaireError(f"{path}: not UTF-8 text") from None
    except (OSError, csv.Error) as e:
        raise QuestionnaireError(f"{path}: cannot read the CSV ({e})") from None


def write_answer_rows(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Write every answer row atomically, `ANSWER_COLUMNS` header first (UTF-8)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=ANSWER_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row[k] for k in ANSWER_COLUMNS})
    write_text(path, buf.getvalue())
