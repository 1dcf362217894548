"""Questionnaire CSV import and scoring, with sums worked out by hand."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from sbc_cli.config import ExperimentConfig, config_from_dict
from sbc_cli.errors import ConfigError
from sbc_cli.files.questionnaire import (
    find_questionnaires,
    join_scores,
    load_questionnaires,
)

HEADER = "participant,condition,policy,trial,statement,agreement\n"


def write(path, rows):
    path.write_text(HEADER + "".join(",".join(map(str, r)) + "\n" for r in rows),
                    encoding="utf-8")
    return path


def answers(who, agreements):
    return [(*who, k + 1, a) for k, a in enumerate(agreements)]


def test_portions_sum_positive_and_reverse_scored_negative(tmp_path):
    f = write(tmp_path / "questionnaire.csv",
              answers(("P1", "LL", "bell", 0), [5, 4, 3, 2, 1, 2, 5, 3])
              + answers(("P1", "LL", "positive", 1), [1, 1, 1, 1, 5, 5, 5, 5]))
    q = load_questionnaires([f], ExperimentConfig())
    assert not q.partial and q.warnings == []
    s = q.scores.set_index("policy")
    # positive 1-4: 5+4+3+2; negative 5-8 reversed on 1..5: (6-1)+(6-2)+(6-5)+(6-3)
    assert s.loc["bell", "positive_score"] == 14 and s.loc["bell", "negative_score"] == 13
    assert s.loc["positive", "positive_score"] == 4 and s.loc["positive", "negative_score"] == 4
    other = ExperimentConfig(positive_statements=(1, 3, 5, 7), likert_min=0, likert_max=6)
    s2 = load_questionnaires([f], other).scores.set_index("policy")
    # positive 1,3,5,7: 5+3+1+5; negative 2,4,6,8 reversed on 0..6: (6-4)+(6-2)+(6-2)+(6-3)
    assert s2.loc["bell", "positive_score"] == 14 and s2.loc["bell", "negative_score"] == 13


def test_bad_rows_dropped_with_line_numbers_and_short_portions_unscored(tmp_path):
    rows = answers(("P1", "HH", "bell", 3), [4, 4, 4, 4, 2, 2, 2, 2])
    rows[5] = ("P1", "HH", "bell", 3, 6, 7)        # agreement off the 1..5 scale
    rows.append(("P1", "HH", "bell", 3, 9, 3))     # there is no statement 9
    rows.append(("P1", "HH", "bell", "x", 1, 3))   # trial is not an integer
    q = load_questionnaires([write(tmp_path / "q.csv", rows)], ExperimentConfig())
    assert q.partial
    reasons = [r for _, r in q.dropped]
    assert reasons[0].startswith("line 7: agreement 7 is outside the scale 1..5")
    assert reasons[1].startswith("line 10: statement 9 is not in 1..8")
    assert reasons[2].startswith("line 11: trial 'x' is not an integer")
    row = q.scores.iloc[0]
    assert row["positive_score"] == 16 and math.isnan(row["negative_score"])
    assert any("lacks statement(s) 6" in w for w in q.warnings)


def test_conflicting_answers_dropped_equal_repeats_kept(tmp_path):
    rows = answers(("P2", "LH", "negative", 0), [3] * 8)
    rows += [("P2", "LH", "negative", 0, 1, 3), ("P2", "LH", "negative", 0, 2, 5)]
    q = load_questionnaires([write(tmp_path / "q.csv", rows)], ExperimentConfig())
    assert any("repeated; counted once" in w for w in q.warnings)
    assert any("conflicting answers to statement 2" in r for _, r in q.dropped)
    assert math.isnan(q.scores.iloc[0]["positive_score"])
    assert q.scores.iloc[0]["negative_score"] == 12


def test_unusable_files_skipped(tmp_path):
    (tmp_path / "a.csv").write_text("participant,policy,statement\nP1,bell,1\n")
    (tmp_path / "b.csv").write_bytes(b"\xff\xfe\x00bad")
    (tmp_path / "c.csv").write_text(HEADER)
    q = load_questionnaires([tmp_path / n for n in ("a.csv", "b.csv", "c.csv", "d.csv")],
                            ExperimentConfig())
    reasons = [r for _, r in q.skipped]
    assert "no column(s) condition, trial, agreement" in reasons[0]
    assert reasons[1] == "not UTF-8 text" and reasons[2] == "no such file" and q.scores.empty
    # a header without answers loses nothing (a session recorded without a questionnaire):
    # a note, not a skipped input
    assert len(reasons) == 3 and not q.dropped
    assert f"{tmp_path / 'c.csv'}: no answers (only a header)" in q.warnings


def test_found_in_folders_and_joined_to_trials(tmp_path):
    (tmp_path / "exp" / "P1").mkdir(parents=True)
    write(tmp_path / "exp" / "P1" / "questionnaire.csv",
          answers(("P1", "LL", "bell", 0), [5] * 8) + answers(("P1", "LL", "bell", 4), [1] * 8))
    (tmp_path / "exp" / "metrics.csv").write_text("policy\nbell\n")
    found = find_questionnaires([tmp_path / "exp"])
    assert [p.name for p in found] == ["questionnaire.csv"]
    q = load_questionnaires(found, ExperimentConfig())
    trials = pd.DataFrame({"participant": ["P1", "P1"], "condition": ["LL", "LL"],
                           "policy": ["bell", "bell"], "trial": [4, 9]})
    joined, notes = join_scores(trials, q.scores)
    assert joined["positive_score"].tolist()[0] == 4 and math.isnan(joined["positive_score"][1])
    assert any("1 questionnaire(s) match no recorded trial" in n for n in notes)


@pytest.mark.parametrize("section, message", [
    ({"positive_statements": [1, 9]}, "positive_statements"),
    ({"positive_statements": [1, 2, 3, 4, 5, 6, 7, 8]}, "leaving at least one negative"),
    ({"likert_min": 5, "likert_max": 5}, "likert_min"),
    ({"conditions": ["LL", "LL", "HL", "HH"]}, "distinct"),
    ({"condition_intent_s": [5.0]}, "one value per condition"),
])
def test_bad_experiment_config_rejected(section, message):
    with pytest.raises(ConfigError, match=message):
        config_from_dict({"experiment": section})
