"""The documented sample logs read with the documented commands."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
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


def test_phantom_sample(tmp_path):
    out = tmp_path / "p.csv"
    result = CliRunner().invoke(main, ["metrics", str(SAMPLES / "phantom_session.mcap"),
                                       "--mapping", str(SAMPLES / "phantom_mapping.toml"),
                                       "--out", str(out)])
    assert result.exit_code == 0, result.output
    table = pd.read_csv(out)
    assert len(table) == 2 and (table["participant"] == "P07").all()
