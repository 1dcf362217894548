"""The docs stay true: CLI reference, config defaults, log format."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from sbc_cli.cli import main
from sbc_cli.config import Config, config_from_dict, tomllib
from sbc_cli.logs.schema import APPROACH_SCHEMA, SESSION_KEYS, STEP_SCHEMA

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_readme_starts_with_setup_test_and_main_job():
    blocks = re.findall(r"^    (\S.*)$", README.split("## ")[0], flags=re.M)
    assert blocks[:3] == ["bash .ci/install", "bash .ci/test", blocks[2]]
    assert blocks[2].startswith(".venv/bin/sbc ")
    ci = (ROOT / ".ci" / "run").read_text()
    assert "bash .ci/install" in ci and "bash .ci/test" in ci


@pytest.mark.parametrize("name", sorted(main.commands))
def test_every_command_has_help_with_example_and_is_in_readme(name):
    result = CliRunner().invoke(main, [name, "--help"])
    assert result.exit_code == 0, result.output
    assert "Example" in result.output
    assert f"### `sbc {name}`" in README, f"README has no CLI reference section for {name}"


def test_group_help_and_version():
    runner = CliRunner()
    assert "Exit codes" in runner.invoke(main, ["--help"]).output
    version = runner.invoke(main, ["--version"])
    assert version.exit_code == 0 and version.output.startswith("sbc, version ")


def test_config_doc_block_is_the_defaults():
    text = (ROOT / "docs" / "config.md").read_text()
    block = re.search(r"```toml\n(.*?)```", text, flags=re.S)
    assert block is not None
    data = tomllib.loads(block.group(1))
    assert config_from_dict(data) == Config()
    defaults = Config().to_dict()
    assert {s: set(v) for s, v in data.items()} == {s: set(v) for s, v in defaults.items()}


def test_log_format_doc_lists_every_field():
    text = (ROOT / "docs" / "log-format.md").read_text()
    for key in SESSION_KEYS:
        assert f"| `{key}` |" in text, key
    for field in list(STEP_SCHEMA["properties"]) + list(APPROACH_SCHEMA["properties"]):
        assert f"| `{field}` |" in text, field
