"""The docs stay true: CLI reference (against click's own parameters), config defaults, log
format."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from sbc_cli.cli import main
from sbc_cli.config import Config, config_from_dict, tomllib
from sbc_cli.logs.schema import APPROACH_SCHEMA, SESSION_KEYS, STEP_SCHEMA

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _invocation(line: str) -> click.Context:
    """Parse an `sbc ...` line of the docs with the real command, without running it."""
    name, *args = shlex.split(line)[1:]
    return main.commands[name].make_context(name, args)


def test_readme_starts_with_setup_test_and_main_job():
    blocks = re.findall(r"^    (\S.*)$", README.split("## ")[0], flags=re.M)
    assert blocks[:2] == ["bash .ci/install", "bash .ci/test"]
    assert blocks[2] == ".venv/bin/sbc reproduce --out runs/paper"
    ctx = _invocation(blocks[2])
    assert ctx.params["out"] == Path("runs/paper") and ctx.params["sets"] is None
    ci = (ROOT / ".ci" / "run").read_text()
    assert "bash .ci/install" in ci and "bash .ci/test" in ci
    # the two variants the paragraph names are options of that command
    for variant in ("--quick", "--keep-steps none"):
        assert f"`{variant}`" in README.split("## ")[0]
        _invocation(f"{blocks[2]} {variant}")


def _section(name: str) -> str:
    match = re.search(rf"^### `sbc {name}`\n(.*?)(?=^##)", README, flags=re.M | re.S)
    assert match is not None, f"README has no CLI reference section for {name}"
    return match.group(1)


def _synopsis(name: str) -> str:
    """The indented `sbc NAME ...` lines of the command's README section, joined."""
    lines, inside = [], False
    for line in _section(name).splitlines():
        if line.startswith(f"    sbc {name}"):
            inside = True
        elif not line.startswith("     "):
            inside = False
        if inside:
            lines.append(line.strip())
    return " ".join(lines)


@pytest.mark.parametrize("name", sorted(main.commands))
def test_every_command_has_help_with_example_and_is_in_readme(name):
    result = CliRunner().invoke(main, [name, "--help"])
    assert result.exit_code == 0, result.output
    assert "Example" in result.output
    assert _section(name)


@pytest.mark.parametrize("name", sorted(main.commands))
def test_readme_synopsis_names_every_option(name):
    """Every visible option of the command is in its README synopsis, nothing else is, and a
    choice written out (`--format text|json`) is the command's list of choices."""
    command = main.commands[name]
    text = _synopsis(name)
    assert text, f"README gives no `sbc {name} ...` synopsis"
    written = set(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", text))
    options = {p.opts[0] if p.opts[0].startswith("--") else p.opts[-1]: p
               for p in command.params
               if isinstance(p, click.Option) and not p.hidden}
    assert set(options) - written == set(), f"sbc {name}: options missing from the README"
    allowed = set(options) | {o for p in options.values() for o in p.secondary_opts}
    assert written - allowed == set(), f"sbc {name}: README names options it does not have"
    for opt, param in options.items():
        if isinstance(param.type, click.Choice):
            shown = re.search(rf"{opt} ([\w:|-]+\|[\w:|-]+)", text)
            if shown:
                assert shown.group(1).split("|") == list(param.type.choices), opt
    for arg in (p for p in command.params if isinstance(p, click.Argument)):
        plural = (arg.name or "").upper()  # INPUTS, RUNS, POLICIES; README may say RUN...
        singular = {plural, plural.removesuffix("S"), plural.removesuffix("IES") + "Y"}
        assert any(f" {n}..." in text for n in singular), (name, plural)
    _invocation(_example(name, command))


def test_readme_synopsis_defaults_are_the_commands():
    """A default written into a synopsis (`[--sets 100]`) is the option's default."""
    checked = 0
    for name, command in main.commands.items():
        text = _synopsis(name)
        for param in command.params:
            if not isinstance(param, click.Option) or param.is_flag or param.multiple:
                continue
            shown = re.search(rf"\[{param.opts[0]} ([a-z0-9.]+)\]", text)
            if shown and param.default is not None:
                assert shown.group(1) == str(param.default), (name, param.opts[0])
                checked += 1
    assert checked >= 5


def test_readme_lists_the_files_reproduce_writes():
    from sbc_cli.pipelines.reproduce import OUTPUT_FILES

    section = _section("reproduce")
    for name in ("logs/", *OUTPUT_FILES):
        assert f"`{name}`" in section, name


def _example(name: str, command: click.Command) -> str:
    """The first `sbc NAME` example of the command's --help: it must parse."""
    doc = command.help or ""
    line = next(ln.strip() for ln in doc.splitlines() if ln.strip().startswith(f"sbc {name}"))
    return line.rstrip("\\ ").strip()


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


def _mm(v: float) -> str:
    return f"{1000 * v:g} mm"


def _cm(v: float) -> str:
    return f"{100 * v:g} cm"


def _s(v: float) -> str:
    return f"{v:g} s"


def _doc_numbers() -> list[tuple[str, str]]:
    """(where, phrase) for each number the docs and help text state about a config value,
    each phrase written from the config's default."""
    c = Config()
    t, ex = c.trial, c.experiment
    return [
        ("docs/experiments.md", f"tip within {_cm(t.success_radius)} of the true bolt"),
        ("docs/experiments.md", f"the tip stays within {_mm(t.stuck_radius)} of one point"),
        ("docs/experiments.md", f"≤ {_mm(c.metrics.zero_speed)}/s restarts the window"),
        ("docs/experiments.md", f"within {_cm(t.stuck_nominal_radius)} of the robot's nominal"),
        ("docs/experiments.md", f"for **{_s(ex.stuck_window)}**"),
        ("docs/experiments.md", f"half the simulations' W = {_s(t.stuck_window)}"),
        ("docs/experiments.md", f"| timeout | **{_s(ex.time_limit)}** |"),
        ("docs/experiments.md", f"(the simulations' is {_s(t.time_limit)})"),
        ("docs/teleop.md", f"`trial.success_radius`, {_cm(t.success_radius)}, of the true"),
        ("docs/teleop.md", f"`trial.stuck_radius`, {_mm(t.stuck_radius)}, of one point"),
        ("docs/teleop.md", f"`trial.stuck_nominal_radius`, {_cm(t.stuck_nominal_radius)},"),
        ("docs/teleop.md", f"`experiment.stuck_window` = {_s(ex.stuck_window)}"),
        ("docs/teleop.md", f"`experiment.time_limit` = {_s(ex.time_limit)}"),
        ("docs/teleop.md", f"{_s(ex.stuck_window)} is our choice (half the simulations' "
                           f"{_s(t.stuck_window)}), {_s(ex.time_limit)} too"),
        ("docs/world.md", f"`trial.stuck_radius` = **{_mm(t.stuck_radius)}**"),
        ("docs/world.md", f"`trial.stuck_progress` = {_mm(t.stuck_progress)}"),
        ("docs/world.md", f"`[experiment] stuck_window` = {_s(ex.stuck_window)}"),
        ("docs/world.md", f"`[experiment] time_limit` = {_s(ex.time_limit)}"),
        ("docs/world.md", f"**Time limit** {_s(t.time_limit)} (unchanged)"),
        ("sbc experiment --help", f"{_s(ex.stuck_window)} and {_s(ex.time_limit)} by default"),
    ]


@pytest.mark.parametrize("where, phrase", _doc_numbers())
def test_numbers_in_docs_are_the_configs(where, phrase):
    """A number the docs state about a config value is that value: a changed default
    fails here until the text says the new one."""
    if where.startswith("sbc "):
        text = CliRunner().invoke(main, [*where.split()[1:]]).output
    else:
        text = (ROOT / where).read_text(encoding="utf-8")
    assert phrase in " ".join(text.split()), (where, phrase)
