"""The exit-code contract, per command and per case (docs/robustness.md).

0 ok, 1 failure, 2 usage (bad option, config value or policy spec: naming
the file and key), 3 finished with inputs skipped or data missing. Every
error is one stderr line and never an "internal error".
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from test_metrics import A0, A1, write_log
from test_report import make_run, make_table, small_config

from sbc_cli.cli import main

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
