"""The post-trial questionnaire: asking a participant, and the questionnaire CSV.

After each trial the participant marks their agreement with each statement
of `[protocol].statement_texts` on the Likert scale of `[experiment]`
(`likert_min` = strongly disagree .. `likert_max` = strongly agree), in the
terminal (`TerminalQuestioner`, interactive by design) or in the live
window (`WindowQuestioner`, number keys). Answers are written in the
questionnaire CSV format sbc's experiment analysis reads
(`sbc_cli.experiment.questionnaire`, whose column names this uses): long
format, one row per statement. The tool stores the
lab's participant id only, never names. This module asks and writes; it
does not score.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import click

from sbc_cli.experiment.questionnaire import ANSWER_COLUMNS, QUESTIONNAIRE_NAME
from sbc_cli.runs.atomic import write_text

__all__ = [
    "QUESTIONNAIRE_COLUMNS",
    "QUESTIONNAIRE_FILE",
    "Questioner",
    "TerminalQuestioner",
    "WindowQuestioner",
    "read_rows",
    "write_rows",
]

QUESTIONNAIRE_COLUMNS = ANSWER_COLUMNS
QUESTIONNAIRE_FILE = QUESTIONNAIRE_NAME


class Questioner(Protocol):
    """Asks the statements after a trial; returns one agreement per statement."""

    def ask(self, statements: Sequence[str], low: int, high: int, title: str) -> list[int]: ...


def _scale_help(low: int, high: int) -> str:
    return f"{low} = strongly disagree ... {high} = strongly agree"


class TerminalQuestioner:
    """click prompts on the terminal, one statement at a time, re-asked until valid."""

    def ask(self, statements: Sequence[str], low: int, high: int, title: str) -> list[int]:
        click.echo(f"\n{title}\nHow much do you agree? ({_scale_help(low, high)})")
        return [int(click.prompt(f"  {k}. {text}", type=click.IntRange(low, high)))
                for k, text in enumerate(statements, start=1)]


class WindowQuestioner:
    """The statements in the live window; the participant answers with the number keys."""

    def __init__(self, view: Any, events: Any):
        self.view, self.events = view, events

    def ask(self, statements: Sequence[str], low: int, high: int, title: str) -> list[int]:
        import time

        pg = self.events.pg
        keys = {getattr(pg, f"K_{n}"): n for n in range(max(low, 0), min(high, 9) + 1)}
        answers: list[int] = []
        while len(answers) < len(statements):
            k = len(answers)
            self.view.message([title, f"Statement {k + 1} of {len(statements)}:",
                               statements[k], "", f"Press {low}-{high}: " + _scale_help(low, high)])
            self.events.pump()
            if self.events.quit:
                from sbc_cli.teleop.session import SessionInterruptedError

                raise SessionInterruptedError("stopped during the questionnaire")
            for key in self.events.pressed:
                if key in keys and len(answers) < len(statements):
                    answers.append(keys[key])
            time.sleep(0.02)
        return answers


def read_rows(path: Path) -> list[dict[str, str]]:
    """The rows of an existing questionnaire CSV (empty when there is none)."""
    if not path.exists():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != QUESTIONNAIRE_COLUMNS:
            raise ValueError(f"{path}: not a questionnaire CSV (columns {reader.fieldnames})")
        return list(reader)


def write_rows(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Write every row atomically, header first."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=QUESTIONNAIRE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row[k] for k in QUESTIONNAIRE_COLUMNS})
    write_text(path, buf.getvalue())
