"""The exit-code contract, per command and per case (docs/robustness.md).

0 ok, 1 failure, 2 usage (bad option, config value or policy spec: naming
the file and key), 3 finished with inputs skipped or data missing. Every
error is one stderr line and never an "internal error".
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from test_metrics import A0, A1, write_log
from test_report import make_run, make_table, small_config

from sbc_cli.cli import main
from sbc_cli.errors import ConfigError

SBC = str(Path(sys.executable).parent / "sbc")
SMALL = ["--sets", "1", "--intent-levels", "0", "--autonomy-levels", "0", "--jobs", "1"]


def invoke(*args: object):
    return CliRunner().invoke(main, [str(a) for a in args])


def _one_error(r, code: int, *words: str) -> str:
    assert r.exit_code == code, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) >= 1 and lines[-1].startswith("sbc: error: "), r.stderr
    assert "internal error" not in r.stderr and "Traceback" not in r.output
    for w in words:
        assert w in lines[-1], (w, lines[-1])
    return lines[-1]


BAD_CONFIGS = {
    "text_in_list": ("[trial]\nintent_levels_s = [0.0, \"a\"]\n", "intent_levels_s"),
    "nested_list": ("[trial]\nintent_levels_s = [[0.0], 1.0]\n", "intent_levels_s"),
    "inf_level": ("[trial]\nautonomy_levels_m = [0.0, inf]\n", "autonomy_levels_m"),
    "negative_level": ("[trial]\nautonomy_levels_m = [-0.02, 0.02]\n", "autonomy_levels_m"),
    "negative_zero_speed": ("[metrics]\nzero_speed = -1.0\n", "zero_speed"),
    "no_calibration_sets": ("[estimate]\ncalibration_sets = 0\n", "calibration_sets"),
    "bool_number": ("[model]\nD = true\n", "D"),
    "huge_int": ("[model]\nD = 1" + "0" * 400 + "\n", "D"),
    "unknown_key": ("[model]\nDD = 1.0\n", "DD"),
    "not_toml": ("[model\n", "TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIGS))
@pytest.mark.parametrize("command", ["simulate", "metrics", "compare", "report", "check"])
def test_a_bad_config_value_is_a_usage_error_naming_file_and_key(tmp_path, case, command):
    text, key = BAD_CONFIGS[case]
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text, encoding="utf-8")
    log = write_log(tmp_path / "a.mcap", [A0, A1])
    args = {"simulate": ["simulate", "--out", tmp_path / "run", *SMALL],
            "metrics": ["metrics", log, "--out", tmp_path / "m.csv"],
            "compare": ["compare", log], "check": ["check", log],
            "report": ["report", log, "--out", tmp_path / "r.html"]}[command]
    _one_error(invoke(*args, "--config", cfg), 2, str(cfg), key)


def test_a_non_utf8_config_is_a_usage_error(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_bytes(b"\xff\xfe[model]\nD = 0.2\n")
    _one_error(invoke("simulate", "--out", tmp_path / "run", *SMALL, "--config", cfg), 2,
               str(cfg), "UTF-8")


def test_an_inadmissible_E_names_the_config_file(tmp_path):
    cfg = tmp_path / "e.toml"
    cfg.write_text("[model]\nE = 0.0001\n[estimate]\ncalibration_sets = 1\n")
    line = _one_error(invoke("simulate", "--out", tmp_path / "run", *SMALL, "--config", cfg),
                      2, str(cfg), "model.E")
    assert "CIIU7" in line
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("spec", ["nosuch", "nosuch_module_xyz:fn", "json:no_such_attr"])
def test_a_bad_policy_spec_is_a_usage_error(tmp_path, spec):
    _one_error(invoke("simulate", "--out", tmp_path / "run", *SMALL, "--policy", spec), 2,
               spec)


def test_bad_options_are_usage_errors(tmp_path):
    log = write_log(tmp_path / "a.mcap", [A0, A1])
    for args in (["simulate", "--out", tmp_path / "r", "--seed", "-5"],
                 ["simulate", "--out", tmp_path / "r", "--shard", "3/2"],
                 ["simulate", "--out", tmp_path / "r", "--scheduler", "tcp://x:1"],
                 ["simulate", "--out", tmp_path / "r", "--keep-steps", "some"],
                 ["simulate", "--out", tmp_path / "r", "--intent-levels", "9"],
                 ["compare", log, "--thresholds", "0.5,0.1"]):
        r = invoke(*args)
        assert r.exit_code == 2, (args, r.output)
        assert "internal error" not in r.stderr
    table = tmp_path / "t.csv"
    make_table([(0, 0, p, True, 10.0, 0.5, 0.9) for p in ("bell", "positive")] * 3
               ).to_csv(table, index=False)
    _one_error(invoke("compare", table, "--reference", "nosuch"), 2, "--reference", "nosuch")


def test_an_incomplete_run_is_exit_3_in_every_command(tmp_path):
    run = make_run(tmp_path / "run", small_config(), sets=2, conditions=((0, 0),))
    doc = json.loads((run / "manifest.json").read_text())
    gone = doc["written"].pop()
    (run / gone["path"]).unlink()
    doc["complete"] = False
    (run / "manifest.json").write_text(json.dumps(doc))
    for cmd in (["check", run], ["compare", run], ["metrics", run, "--out", tmp_path / "m.csv"],
                ["report", run, "--out", tmp_path / "r.html"]):
        r = invoke(*cmd)
        assert r.exit_code == 3, (cmd, r.output)
        assert "incomplete run" in r.stderr and "--resume" in r.stderr, (cmd, r.stderr)


@pytest.mark.parametrize("command", ["metrics", "compare", "check", "report"])
def test_a_write_failure_names_the_output(tmp_path, command):
    log = write_log(tmp_path / "a.mcap", [A0, A1])
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    out = blocker / {"metrics": "m.csv", "compare": "c.json", "check": "f.json",
                     "report": "r.html"}[command]
    _one_error(invoke(command, log, "--out", out), 1, str(out), "cannot write")


def test_stderr_carries_only_sbc_lines(tmp_path):
    table = tmp_path / "t.csv"
    make_table([(0, 0, p, True, 10.0, 0.5, 0.9) for p in ("bell", "positive")] * 3
               ).to_csv(table, index=False)
    r = subprocess.run([SBC, "report", str(table), "--out", str(tmp_path / "r.html")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert all(ln.startswith("sbc: ") for ln in r.stderr.splitlines()), r.stderr
    assert "pybullet" not in r.stderr + r.stdout


SEEDED = sorted(n for n, c in main.commands.items() if any(p.name == "seed" for p in c.params))


def test_every_seed_is_the_shared_option():
    from sbc_cli.cli.options import SEED

    assert {"simulate", "reproduce", "evaluate", "sensitivity", "teleop",
            "experiment"} <= set(SEEDED)
    for name in SEEDED:
        (seed,) = [p for p in main.commands[name].params if p.name == "seed"]
        assert seed.type is SEED and seed.default == 0, name


@pytest.mark.parametrize("name", SEEDED)
@pytest.mark.parametrize("value", ["-1", str(2**63), "x"])
def test_a_bad_seed_is_a_one_line_usage_error(tmp_path, name, value):
    """Before the shared option, `--seed -1` reached numpy's SeedSequence: an internal error."""
    required = {"evaluate": ["positive"], "experiment": ["--participant", "P01"]}
    r = invoke(name, *required.get(name, []), "--seed", value, "--out", tmp_path / "x.mcap")
    line = _one_error(r, 2, "--seed", f"{name} --help")
    assert r.stderr.strip() == line and r.stdout == ""
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.parametrize("args", [["--bogus"], ["nosuch"], ["compare"],
                                  ["simulate", "--out", "r", "--mode", "fast"]])
def test_click_usage_errors_are_one_line(args):
    r = invoke(*args)
    line = _one_error(r, 2)
    assert r.stderr.strip() == line and "Usage:" not in r.output


def test_shared_options_mean_the_same_on_every_command():
    from sbc_cli.cli.options import FORCE_HELP

    seen = {"--force": 0, "--jobs": 0, "--config": 0, "--format": 0, "--out": 0}
    for name, command in main.commands.items():
        for p in command.params:
            opt = p.opts[0]
            if opt not in seen:
                continue
            seen[opt] += 1
            if opt == "--force":
                assert p.help == FORCE_HELP, name
            elif opt == "--jobs":
                assert p.opts == ["--jobs", "-j"] and p.type.min == 1 and p.default is None
            elif opt == "--config":
                assert p.name == "config_path" and p.default is None, name
            elif opt == "--format":
                assert p.name == "fmt" and p.default == p.type.choices[0] == "text", name
            else:
                assert p.name == "out", name
    assert seen["--force"] == len(main.commands) and min(seen.values()) >= 4, seen


# --------------------------------------------------------------------------- the one rule

CLI = Path(__file__).resolve().parents[1] / "sbc_cli" / "cli"
_HELPER = "common.py"
"""The one module that ends a command with a code: `finish` (the rule of `Status.exit_code`)
and `handle_errors` (the code each error class carries)."""
_EXEMPT = {_HELPER: "the helper itself",
           "__init__.py": "the group's eager --version ends (exit 0) before any command runs"}


def exit_decisions(source: str) -> list[str]:
    """Every place in a command module's source that decides an exit code itself: a call of
    an `exit` (sys.exit, ctx.exit, os._exit, exit_with), of `fail` (which exits), of an
    `exit_code` method, `SystemExit` or click's `Exit`/`ClickException` raised, an `EXIT_*`
    constant named, or an int returned."""
    found = []
    for node in ast.walk(ast.parse(source)):
        where = f"line {getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            if name in ("exit", "_exit", "exit_with", "fail", "exit_code"):
                found.append(f"{where}: {name}(...)")
        elif isinstance(node, ast.Raise) and node.exc is not None:
            exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            name = exc.attr if isinstance(exc, ast.Attribute) else getattr(exc, "id", "")
            if name in ("SystemExit", "Exit", "ClickException", "Abort"):
                found.append(f"{where}: raise {name}")
        elif isinstance(node, ast.Name) and node.id.startswith("EXIT_"):
            found.append(f"{where}: {node.id}")
        elif isinstance(node, ast.alias) and node.name.startswith("EXIT_"):
            found.append(f"import {node.name}")
        elif isinstance(node, ast.Return) and isinstance(node.value, ast.Constant) and \
                type(node.value.value) is int:
            found.append(f"{where}: return {node.value.value}")
    return found


def test_no_command_module_decides_an_exit_code_itself():
    """Every exit code of a command comes from `finish(result.status)` or an error class."""
    modules = sorted(p for p in CLI.glob("*.py") if p.name not in _EXEMPT)
    assert len(modules) >= 12, modules
    decided = {p.name: exit_decisions(p.read_text(encoding="utf-8")) for p in modules}
    assert {k: v for k, v in decided.items() if v} == {}
    uses = [p.name for p in modules if "finish(" in p.read_text(encoding="utf-8")]
    commands = [p.name for p in modules if "@click.command(" in p.read_text(encoding="utf-8")]
    assert sorted(uses) == sorted(commands), "every command ends through finish(...)"


@pytest.mark.parametrize("code", [
    "import sys\nsys.exit(3)", "def f(ctx):\n    ctx.exit(3)", "exit_with(EXIT_PARTIAL)",
    "fail('x', 1)", "raise SystemExit(1)", "raise click.ClickException('x')",
    "from sbc_cli.errors import EXIT_PARTIAL", "def f():\n    return 3",
    "import os\nos._exit(1)", "def f(r):\n    r.exit_code(True)"])
def test_the_walk_sees_each_way_of_deciding_an_exit_code(code):
    assert exit_decisions(code), code


def test_the_walk_passes_the_ways_that_are_the_rule():
    ok = ("finish(result.status)\nfinish(status, strict=True)\n"
          "raise ConfigError('bad')\nraise click.UsageError('x')\n"
          "def f():\n    return 'text'\n")
    assert exit_decisions(ok) == []


def test_the_one_rule():
    from sbc_cli.errors import Status

    assert Status().exit_code() == 0
    assert Status(warnings=["a note"]).exit_code() == 0
    assert Status(warnings=["a note"]).exit_code(strict=True) == 3
    assert Status(skipped=[("a.mcap", "gone")]).exit_code() == 3
    assert Status(incomplete=[("run", "3 of 9 not written")]).exit_code() == 3
    assert Status(skipped=[("a", "gone")], failed=["variant D-25% failed"]).exit_code() == 1
    assert (Status(skipped=[("a", "x")]) + Status(failed=["y"])).failed == ["y"]
    doc = Status(skipped=[(Path("a.mcap"), "gone")], warnings=["w"]).to_json(strict=True)
    assert doc == {"skipped_files": [{"file": "a.mcap", "reason": "gone"}], "incomplete": [],
                   "failed": [], "warnings": ["w"], "exit_code": 3}


# --------------------------------------------------------------------------- options once


def shared_option_declarations(source: str) -> list[str]:
    """Every `click.option("--NAME", ...)` in a module's source whose NAME is one of the
    options `sbc_cli.cli.options` defines once."""
    from sbc_cli.cli.options import SHARED_OPTIONS

    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            names = [a.value for a in node.args if isinstance(a, ast.Constant)
                     and isinstance(a.value, str)]
            for opt in names:
                base = opt.split("/")[0]
                if name == "option" and base in SHARED_OPTIONS:
                    found.append(f"line {node.lineno}: {opt}")
    return found


def test_no_command_declares_a_shared_option_itself():
    modules = sorted(p for p in CLI.glob("*.py") if p.name != "options.py")
    declared = {p.name: shared_option_declarations(p.read_text(encoding="utf-8"))
                for p in modules}
    assert {k: v for k, v in declared.items() if v} == {}
    src = (CLI / "options.py").read_text(encoding="utf-8")
    from sbc_cli.cli.options import SHARED_OPTIONS

    assert all(f'"{opt}"' in src for opt in SHARED_OPTIONS)


def test_the_walk_sees_a_shared_option_declared_by_hand():
    assert shared_option_declarations('@click.option("--sets", type=int)\ndef f(): ...')
    assert shared_option_declarations('option("--resume", is_flag=True)')
    assert not shared_option_declarations('click.option("--holm", is_flag=True)')


def test_quick_sets_are_one_constant_and_the_help_says_it():
    from sbc_cli.sim.defaults import QUICK_SETS, STUDY_QUICK_SETS, STUDY_SETS

    for name, quick, default in (("reproduce", QUICK_SETS, 100), ("evaluate", QUICK_SETS, 100),
                                 ("sensitivity", STUDY_QUICK_SETS, STUDY_SETS)):
        params = {p.name: p for p in main.commands[name].params}
        assert params["sets"].default is None, name
        assert f"{default}" in params["sets"].help and \
            f"; {quick} with --quick" in params["sets"].help, (name, params["sets"].help)
        assert f"with {quick} set(s) each" in params["quick"].help, (name, params["quick"].help)
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    assert f"`--quick` ({QUICK_SETS} sets per\ncondition" in readme


def test_quick_runs_the_sets_its_help_names(tmp_path, monkeypatch):
    """The sets of --quick are the value the pipelines run, not a copy."""
    import sbc_cli.evaluate.run as run
    import sbc_cli.pipelines.reproduce as rep
    from sbc_cli.sim import defaults

    assert rep.QUICK_SETS is defaults.QUICK_SETS and run.QUICK_SETS is defaults.QUICK_SETS
    assert defaults.resolve_sets(None, None, True, defaults.QUICK_SETS,
                                 defaults.PAPER_SETS)[1] == 8
    with pytest.raises(ConfigError, match="--quick runs 8 set"):
        defaults.resolve_sets(None, 5, True, defaults.QUICK_SETS, defaults.PAPER_SETS)


def test_jobs_left_out_is_one_default_for_the_cli_and_the_library(monkeypatch):
    import inspect
    import os

    from sbc_cli.evaluate import evaluate
    from sbc_cli.pipelines.reproduce import reproduce
    from sbc_cli.pipelines.sensitivity import sensitivity
    from sbc_cli.sim.defaults import JOBS_DEFAULT, resolve_jobs
    from sbc_cli.sim.sweep import simulate

    monkeypatch.setattr(os, "cpu_count", lambda: 3)
    assert resolve_jobs(None) == 3 and resolve_jobs(2) == 2
    for bad in (0, -1, True, 1.5):
        with pytest.raises(ConfigError, match="--jobs"):
            resolve_jobs(bad)
    for call in (simulate, reproduce, evaluate, sensitivity):
        assert inspect.signature(call).parameters["jobs"].default is None, call.__name__
    for name, command in main.commands.items():
        for p in command.params:
            if p.name == "jobs":
                assert p.default is None and JOBS_DEFAULT in p.help, name
