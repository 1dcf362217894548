"""A report for a lab's own study: its labels, not the paper's, and only the sections it needs.

Conditions and captions come from the data's labels; the paper's meaning of
a label (5 s wrong target, 1 cm offset) only when the data carries those
parameters; the model, the MICO scene and the policy illustration only with
simulated data (the model also when the experiment carries the paper's
parameters); the page says which test ran.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sbc_cli.report.render import render_report


def study(tmp_path: Path, labels: list[str], params: dict[str, tuple[float, float]] | None = None
          ) -> Path:
    rng = np.random.default_rng(len(labels))
    rows = []
    for c in labels:
        for p in range(4):
            for pol, shift in (("positive", 0.1), ("negative", -0.05), ("bell", 0.0)):
                for a in range(2):
                    row = {"source": f"{c}_P{p}_{pol}.mcap", "participant": f"P{p}",
                           "condition": c, "policy": pol, "session_kind": "experiment",
                           "approach": a, "success": True,
                           "completion_time": 8 + rng.random() + 10 * shift,
                           "helpfulness": 0.3 + shift + 0.02 * rng.normal(),
                           "friendliness": 0.8 - shift + 0.02 * rng.normal()}
                    if params and c in params:
                        row["intent_tau_s"], row["autonomy_offset_m"] = params[c]
                    rows.append(row)
    path = tmp_path / "m.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


def _ids(res) -> set[str]:
    return {s.id for s in res.sections}


def test_a_labs_own_conditions_give_its_captions_and_no_paper_sections(tmp_path):
    res = render_report([study(tmp_path, ["easy", "hard"])], tmp_path / "r.html")
    fig11 = next(f for f in res.figures if f.number == "Fig. 11")
    assert "One panel per condition: easy, hard;" in fig11.caption
    assert "wrong target" not in fig11.caption and "()" not in fig11.caption
    assert "participant as the unit" in fig11.caption and "Wilcoxon" in fig11.caption
    assert not any("LL" in m or "Experiment conditions without data" in m for m in res.missing)
    assert {"model", "scene", "illustration"} & _ids(res) == set()
    assert [f.number for f in res.figures] == ["Fig. 11", "Fig. 12", "Fig. 13"]
    note = next(s for s in res.sections if s.id == "missing").notes[0]
    assert "Figs. 6, 7a and 15" in note and "Figs. 1\u20134" in note and "Figs. 8\u201310" in note
    html = (tmp_path / "r.html").read_text()
    assert "wilcoxon" in html and "No simulation data" not in html


def test_a_paper_label_without_the_papers_parameters_has_no_papers_meaning(tmp_path):
    res = render_report([study(tmp_path, ["LL"])], tmp_path / "r.html")
    fig11 = next(f for f in res.figures if f.number == "Fig. 11")
    assert "One panel: condition LL;" in fig11.caption
    assert "wrong target" not in fig11.caption
    assert any(m == "Experiment conditions without data: LH, HL, HH" for m in res.missing)


def test_the_papers_parameters_in_the_data_give_the_meaning_and_the_model(tmp_path):
    res = render_report([study(tmp_path, ["LL", "HH"], {"LL": (5.0, 0.01), "HH": (10.0, 0.03)})],
                        tmp_path / "r.html")
    fig11 = next(f for f in res.figures if f.number == "Fig. 11")
    assert "LL (5 s wrong target, 1 cm offset), HH (10 s wrong target, 3 cm offset)" \
        in fig11.caption
    assert "model" in _ids(res) and {"scene", "illustration"} & _ids(res) == set()
    assert [f.number for f in res.figures][:4] == ["Fig. 1", "Fig. 2", "Fig. 3", "Fig. 4"]


@pytest.mark.parametrize("n", [1, 4, 7])
def test_every_figure_is_drawn_with_one_four_and_seven_conditions(tmp_path, n):
    labels = ["a", "b", "c", "d", "e", "f", "g"][:n]
    res = render_report([study(tmp_path, labels)], tmp_path / "r.html")
    widths = {f.number: f.width for f in res.figures}
    assert set(widths) == {"Fig. 11", "Fig. 12", "Fig. 13"}
    assert not any("could not be drawn" in m for m in res.missing)
    assert widths["Fig. 11"] >= 520  # one panel is still wide enough for the legend
