"""The documented sample logs read with the documented commands."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from sbc_cli.cli import main

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


def test_sbc_samples(tmp_path):
    out = tmp_path / "m.csv"
    logs = sorted(str(p) for p in SAMPLES.glob("sbc_*.mcap"))
    assert len(logs) == 2
    result = CliRunner().invoke(main, ["metrics", *logs, "--out", str(out)])
    assert result.exit_code == 0, result.output
    table = pd.read_csv(out)
    assert len(table) == 12 and table["outcome_agrees"].all()
    assert set(table["policy"]) == {"bell", "positive"}
    assert table[table.policy == "bell"]["success"].all()


def test_committed_sbc_samples_are_what_the_code_makes(tmp_path, make_samples):
    """A change of the world, the engine or the log format regenerates them (README here)."""
    made = make_samples.write_sbc_trials(tmp_path)
    assert len(made) == 2
    for path in made:
        assert path.read_bytes() == (SAMPLES / path.name).read_bytes(), (
            f"{path.name} is stale: run .venv/bin/python sample_logs/make_samples.py sbc")


@pytest.mark.slow
def test_committed_experiment_sample_is_what_the_code_makes(tmp_path, make_samples):
    """Participant S01's bags and questionnaire rows, byte for byte (regenerate:
    .venv/bin/python sample_logs/make_samples.py experiment)."""
    made = make_samples.write_experiment(tmp_path, participants=1, only="S01")
    committed = SAMPLES / "experiment"
    assert sorted(p.relative_to(tmp_path) for p in made) == sorted(
        p.relative_to(committed) for p in committed.glob("S01/*.mcap"))
    for path in made:
        assert path.read_bytes() == (committed / path.relative_to(tmp_path)).read_bytes(), (
            f"{path.name} is stale")
    rows = (tmp_path / "questionnaire.csv").read_text().splitlines()
    mine = [r for r in (committed / "questionnaire.csv").read_text().splitlines()
            if r.startswith("S01,")]
    assert rows[1:] == mine and len(mine) == 12 * 8


def test_phantom_sample(tmp_path):
    out = tmp_path / "p.csv"
    result = CliRunner().invoke(main, ["metrics", str(SAMPLES / "phantom_session.mcap"),
                                       "--mapping", str(SAMPLES / "phantom_mapping.toml"),
                                       "--out", str(out)])
    assert result.exit_code == 0, result.output
    table = pd.read_csv(out)
    assert len(table) == 2 and (table["participant"] == "P07").all()


@pytest.mark.slow
def test_report_of_the_sample_folder_draws_both_parts(tmp_path):
    """The documented `sbc report sample_logs --out r.html`: Figs. 11-14 with the rest."""
    out = tmp_path / "r.html"
    result = CliRunner().invoke(main, ["report", str(SAMPLES), "--out", str(out),
                                       "--findings"])
    assert result.exit_code == 0, result.output
    text = out.read_text(encoding="utf-8")
    # the findings' verdict counts as badges at the top, the table in full
    head = text.split('<nav class="toc"')[0]
    assert 'class="verdict verdict-yes"' in head and 'href="#findings"' in head
    assert 'class="table-wrap full" id="table-findings"' in text
    assert 'exp-bell-most-successful' in text
    for fid in ("fig8", "fig11", "fig12", "fig13", "fig14", "fig15"):
        assert f'<figure id="{fid}"' in text, fid
    assert "SYNTHETIC" in text and 'id="experiments"' in text
    assert "Figs. 11\u201314 (no experiment" not in text
