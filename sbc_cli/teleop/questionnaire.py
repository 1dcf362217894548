"""Asking the post-trial questionnaire in the live window.

After each trial the participant marks their agreement with each statement
of `[protocol].statement_texts` on the Likert scale of `[experiment]`
(`likert_min` = strongly disagree .. `likert_max` = strongly agree): a
`Questioner` asks; `WindowQuestioner` asks in the live window (number
keys), the CLI's terminal questioner with click prompts. The answers are
written by `sbc_cli.files.questionnaire` (`write_answer_rows`), the one
home of the questionnaire CSV. This module asks; it does not write or score.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

__all__ = ["Questioner", "WindowQuestioner", "scale_help"]


class Questioner(Protocol):
    """Asks the statements after a trial; returns one agreement per statement."""

    def ask(self, statements: Sequence[str], low: int, high: int, title: str) -> list[int]: ...


def scale_help(low: int, high: int) -> str:
    return f"{low} = strongly disagree ... {high} = strongly agree"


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
                               statements[k], "", f"Press {low}-{high}: " + scale_help(low, high)])
            self.events.pump()
            if self.events.quit:
                from sbc_cli.teleop.session import SessionInterruptedError

                raise SessionInterruptedError("stopped during the questionnaire")
            for key in self.events.pressed:
                if key in keys and len(answers) < len(statements):
                    answers.append(keys[key])
            time.sleep(0.02)
        return answers
