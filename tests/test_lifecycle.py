"""The one output-folder lifecycle (sbc_cli.files.lifecycle) and the clean experiment sequence.

What an existing output folder means for every kind (a run, a session, a
study): refused without --force, --force removing exactly sbc's own files
and never another file, --resume; the folders sbc must refuse even with
--force; the atomic placement of a file; the executor's indexed map; every
process pool and every output manifest going through their one home; a
table at the top of a folder of runs standing for their logs; and the
sequence of issue 17 item 9 (two sessions without a questionnaire, then
check, compare --experiment, metrics, check) exiting 0 at every step.
"""

from __future__ import annotations

import ast
import json
import os
import time
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from sbc_cli.cli import main
from sbc_cli.errors import ConfigError, OutputError, OutputExistsError
from sbc_cli.files.atomic import place_file
from sbc_cli.files.lifecycle import (
    DERIVED_OUTPUTS,
    RUN,
    SESSION,
    STUDY,
    STUDY_OUTPUTS,
    existing_manifest,
    prepare_output,
    resumable_manifest,
)
from sbc_cli.files.manifest import MANIFEST_FORMAT, SESSION_FORMAT, log_entry, write_manifest

ROOT = Path(__file__).resolve().parents[1] / "sbc_cli"


def _run(folder: Path, logs: tuple[str, ...] = ("logs/i0_a0/set0000_bell.mcap",),
         written: int | None = None, fmt: str = MANIFEST_FORMAT) -> Path:
    """A run folder with a manifest that plans `logs` and records the first `written`."""
    plan_key, done_key = ("planned", "written") if fmt == MANIFEST_FORMAT else ("order", "done")
    for rel in logs:
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_bytes(b"\x89MCAP0\r\n" + rel.encode())
    n = len(logs) if written is None else written
    write_manifest(folder / "manifest.json", {
        "format": fmt, plan_key: [{"path": r} for r in logs],
        done_key: [log_entry(folder, r) for r in logs[:n]]})
    return folder


def _files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}


# ---- prepare_output: the decision ---------------------------------------------------------

def test_a_new_or_foreign_only_folder_is_written_into(tmp_path: Path):
    out = prepare_output(tmp_path / "new", RUN)
    assert out.created and not out.path.exists() and out.manifest is None
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("the experimenter's\n")
    out = prepare_output(tmp_path / "mine", RUN)
    assert not out.created and (tmp_path / "mine" / "notes.txt").exists()
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputExistsError, match="exists and is not a folder"):
        prepare_output(tmp_path / "f", RUN, force=True)


def test_force_replaces_only_sbcs_own_files(tmp_path: Path):
    run = _run(tmp_path / "run", ("logs/i0_a0/set0000_bell.mcap", "logs/i0_a1/set0000_bell.mcap"),
               written=1)  # one planned log not recorded yet (an interrupted run)
    for name in ("metrics.csv", "findings.txt", "report.html", "scorecard.json"):
        (run / name).write_text("old\n")
    (run / "notes.txt").write_text("mine\n")
    (run / "logs" / "README").write_text("mine too\n")
    dead = run / "logs" / ".set0001_bell.mcap.999999999-0123abcd.tmp"
    dead.write_bytes(b"half")
    with pytest.raises(OutputExistsError) as e:
        prepare_output(run, RUN, resumable=True)
    msg = str(e.value)
    assert msg.startswith(f"{run}: holds a sweep already") and "--resume" in msg
    assert "--force" in msg and "2 log(s)" in msg and "metrics.csv" in msg
    assert "--resume" not in str(pytest.raises(OutputExistsError, prepare_output, run, RUN).value)
    prepare_output(run, RUN, force=True)
    assert _files(run) == {"notes.txt", "logs/README"}  # the empty logs/i0_a*/ are gone too


def test_what_sbc_cannot_tell_is_its_own_refuses_even_force(tmp_path: Path):
    run = _run(tmp_path / "stray")
    (run / "logs" / "other.mcap").write_bytes(b"someone's")
    with pytest.raises(OutputExistsError, match="1 log.* no manifest records.*not even --force"):
        prepare_output(run, RUN, force=True)
    assert (run / "manifest.json").exists() and (run / "logs" / "other.mcap").exists()
    bare = _run(tmp_path / "bare")
    (bare / "manifest.json").unlink()
    with pytest.raises(OutputExistsError, match="no manifest records"):
        prepare_output(bare, RUN, force=True)
    other = tmp_path / "other"
    other.mkdir()
    (other / "manifest.json").write_text('{"format": "rosbag-index"}\n')
    with pytest.raises(OutputExistsError, match="another program's manifest"):
        prepare_output(other, RUN, force=True)
    (other / "manifest.json").write_text("{not json")
    with pytest.raises(OutputExistsError, match="cannot tell which files.*are its own"):
        prepare_output(other, RUN, force=True)
    assert (other / "manifest.json").read_text() == "{not json"


def test_a_folder_of_another_kind_is_never_replaced(tmp_path: Path):
    session = _run(tmp_path / "P1", ("logs/trial00_LL_bell.mcap",), fmt=SESSION_FORMAT)
    with pytest.raises(OutputExistsError, match="holds an experiment session .*not a sweep"):
        prepare_output(session, RUN, force=True)
    sweep = _run(tmp_path / "run")
    with pytest.raises(OutputExistsError, match="holds a sweep .*not an experiment session"):
        prepare_output(sweep, SESSION, force=True)
    with pytest.raises(OutputExistsError, match="holds a sweep .*not a sensitivity study"):
        prepare_output(sweep, STUDY, force=True)
    assert existing_manifest(session, SESSION) is not None
    assert existing_manifest(tmp_path / "nothing", SESSION) is None


def test_a_folder_of_shards_is_not_a_run_to_replace(tmp_path: Path):
    # `sbc merge runs/part* --out runs --force` once removed the shards with the folder
    runs = tmp_path / "runs"
    _run(runs / "part0")
    _run(runs / "part1", ("logs/i0_a1/set0000_bell.mcap",))
    with pytest.raises(OutputExistsError, match="2 log.* no manifest records"):
        prepare_output(runs, RUN, force=True)
    assert len(list(runs.rglob("*.mcap"))) == 2


def test_session_force_removes_its_logs_and_questionnaire(tmp_path: Path):
    session = _run(tmp_path / "P1", ("logs/trial00_LL_bell.mcap", "logs/trial01_HH_bell.mcap"),
                   written=1, fmt=SESSION_FORMAT)
    (session / "questionnaire.csv").write_text("participant,condition,policy,trial,"
                                               "statement,agreement\n")
    (session / "consent.pdf").write_bytes(b"%PDF")
    with pytest.raises(OutputExistsError, match="holds an experiment session already"):
        prepare_output(session, SESSION)
    prepare_output(session, SESSION, force=True)
    assert _files(session) == {"consent.pdf"}
    # a questionnaire without its manifest is still a session's answers: not overwritten
    (session / "questionnaire.csv").write_text("participant\n")
    with pytest.raises(OutputExistsError, match="questionnaire.csv.*--force"):
        prepare_output(session, SESSION)


def test_study_force_removes_its_tables_and_variant_runs(tmp_path: Path):
    study = tmp_path / "study"
    for name in STUDY_OUTPUTS:
        (study / name).parent.mkdir(parents=True, exist_ok=True)
        (study / name).write_text("{}\n")
    _run(study / "variants" / "baseline")
    (study / "variants" / "baseline" / "findings.json").write_text("{}\n")
    _run(study / "variants" / "D-25pct")
    (study / "variants" / "D-25pct" / "notes.txt").write_text("mine\n")
    with pytest.raises(OutputExistsError, match=f"{study}: holds sbc's outputs of a "
                                                "sensitivity study.*--force"):
        prepare_output(study, STUDY)
    prepare_output(study, STUDY, force=True)
    assert _files(study) == {"variants/D-25pct/notes.txt"}
    assert not (study / "variants" / "baseline").exists()


def test_resume_needs_the_kinds_manifest(tmp_path: Path):
    with pytest.raises(ConfigError, match="--resume continues a run and --force replaces it"):
        prepare_output(tmp_path, RUN, force=True, resume=True)
    with pytest.raises(ConfigError, match="nothing to resume"):
        prepare_output(tmp_path / "none", RUN, resume=True)
    run = _run(tmp_path / "run", written=0)
    out = prepare_output(run, RUN, resume=True)
    assert out.manifest is not None and out.manifest.planned == ["logs/i0_a0/set0000_bell.mcap"]
    assert (run / "logs" / "i0_a0" / "set0000_bell.mcap").exists()  # resume removes nothing
    session = _run(tmp_path / "P1", ("logs/t.mcap",), fmt=SESSION_FORMAT)
    with pytest.raises(ConfigError, match="not a sweep's manifest; cannot resume it"):
        resumable_manifest(session, RUN)


def test_the_kinds_own_every_file_their_commands_write():
    from sbc_cli.evaluate.run import OUTPUT_FILES as EVALUATE
    from sbc_cli.pipelines.reproduce import OUTPUT_FILES as REPRODUCE
    from sbc_cli.sim.sweep import RUN_OUTPUTS

    assert set(REPRODUCE) | set(EVALUATE) <= {"manifest.json", *RUN.outputs}
    assert RUN_OUTPUTS == DERIVED_OUTPUTS and "questionnaire.csv" in SESSION.outputs
    source = (ROOT / "pipelines" / "sensitivity.py").read_text()
    written = {n for n in STUDY_OUTPUTS if f'out / "{n}"' in source}
    assert written == set(STUDY_OUTPUTS)


# ---- the one atomic placement, the executor's indexed map ---------------------------------

def test_place_file_links_checks_and_leaves_nothing_half_done(tmp_path: Path):
    src = tmp_path / "a.mcap"
    src.write_bytes(b"log bytes")
    dst = tmp_path / "out" / "logs" / "a.mcap"
    assert place_file(src, dst) is True and dst.read_bytes() == b"log bytes"

    def refuse(tmp: Path) -> None:
        assert tmp.name.startswith(".a.mcap.") and tmp.read_bytes() == b"log bytes"
        raise ConfigError("changed while it was merged")

    dst.unlink()  # a hard link to src: write another file there
    dst.write_bytes(b"kept")
    with pytest.raises(ConfigError):
        place_file(src, dst, refuse)
    assert dst.read_bytes() == b"kept" and sorted(dst.parent.iterdir()) == [dst]
    with pytest.raises(OutputError, match="nope.mcap"):
        place_file(tmp_path / "missing.mcap", tmp_path / "nope.mcap")


def _square(x: int) -> int:
    return x * x


def test_enumerate_unordered_says_which_item_each_result_is_of():
    from sbc_cli.sim.executors import ProcessExecutor, SerialExecutor, enumerate_unordered

    for executor in (SerialExecutor(), ProcessExecutor(2)):
        got = dict(enumerate_unordered(executor, _square, [3, 1, 2]))
        assert got == {0: 9, 1: 1, 2: 4}


def _names(path: Path) -> tuple[set[str], set[str]]:
    """(names imported or used bare, attributes used) in a module."""
    bare, attrs = set(), set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Attribute):
            attrs.add(node.attr)
        elif isinstance(node, ast.Name):
            bare.add(node.id)
        elif isinstance(node, ast.ImportFrom):
            bare.update(a.name for a in node.names)
    return bare, attrs


def test_every_pool_and_output_manifest_has_one_home():
    # pools: only the executors start processes (their Ctrl-C and parent-death handling);
    # manifests of outputs: written only through OutputFolder.write_manifest
    homes = {"ProcessPoolExecutor": {"sim/executors.py"}, "Pool": set(),
             "_worker_init": {"sim/executors.py"}, "_stop": {"sim/executors.py"},
             "write_manifest": {"files/lifecycle.py"}}
    found: dict[str, set[str]] = {name: set() for name in homes}
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT).as_posix()
        bare, attrs = _names(path)
        for name in homes:
            if name in bare or (name in attrs and name != "write_manifest"):
                found[name].add(rel)
    assert found == homes


# ---- a table at the top of a folder of runs ------------------------------------------------

def test_a_folder_of_runs_table_stands_for_their_logs(tmp_path: Path):
    from sbc_cli.config import config_from_dict
    from sbc_cli.metrics.gather import gather
    from sbc_cli.sim.design import Condition
    from sbc_cli.sim.sweep import simulate

    cfg = config_from_dict({"estimate": {"calibration_sets": 2}})
    top = tmp_path / "DIR"
    for name, seed in (("A", 0), ("B", 1)):
        simulate(top / name, cfg, sets=1, seed=seed, conditions=[Condition(0, 0)],
                 policies=("bell",), keep_steps="none", jobs=1)
    r = CliRunner().invoke(main, ["metrics", str(top), "--out", str(top / "m.csv")])
    assert r.exit_code == 0, r.output
    g = gather([top])
    assert not g.skipped and not g.warnings, (g.skipped, g.warnings)
    assert [(u[0], u[1]) for u in g.used] == [
        (str(top / "m.csv"), "metrics table in the folder, for its 2 run folder(s)")]
    assert len(g.table) == 12 and g.composition() == {"simulated": 12, "recorded": 0,
                                                       "sweeps": 2, "sessions": 0}
    log = next((top / "B").rglob("*.mcap"))
    later = time.time() + 5
    os.utime(log, (later, later))  # a log newer than the table: the runs are read instead
    g = gather([top])
    assert not g.skipped and [u[0] for u in g.used] == [str(top / "A"), str(top / "B")]
    assert any("m.csv: not used (a log in the folder is newer than it)" in w
               for w in g.warnings)


# ---- issue 17 item 9: the experiment sequence exits 0 at every step -------------------------

@pytest.mark.slow
def test_sessions_without_a_questionnaire_check_compare_metrics_check_exit_0(tmp_path, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    top = tmp_path / "DIR"
    runner = CliRunner()

    def sbc(*args: object) -> Any:
        return runner.invoke(main, [str(a) for a in args])

    def session(participant: str, folder: str, *extra: str) -> Any:
        return sbc("experiment", "--participant", participant, "--out", top / folder,
                   "--device", "scripted", "--questionnaire", "none", "--no-live",
                   "--no-realtime", *extra)

    for p in ("P1", "P2"):
        r = session(p, p)
        assert r.exit_code == 0, r.output
        assert "12 trial(s) recorded, complete" in r.stdout
        assert not (top / p / "questionnaire.csv").exists()  # no questionnaire: no file
    for step in (("check", top), ("compare", "--experiment", top),
                 ("metrics", top, "--out", top / "m.csv"), ("check", top, "--format", "json")):
        r = sbc(*step)
        assert r.exit_code == 0, (step, r.stderr)
        assert "skipped" not in r.stderr and "already read" not in r.stderr, (step, r.stderr)
    assert json.loads(r.stdout)["skipped_files"] == []
    # the session folder's lifecycle: resumed, refused for another participant, replaced
    r = session("P1", "P1")
    assert r.exit_code == 0 and "resumed after 12 trial(s)" in r.stdout, r.output
    (top / "P1" / "consent.txt").write_text("kept\n")
    r = session("P9", "P1")
    assert r.exit_code == 2 and f"{top / 'P1' / 'manifest.json'}" in r.stderr
    assert "participant 'P1'" in r.stderr and "--force" in r.stderr
    r = session("P9", "P1", "--force")
    assert r.exit_code == 0, r.output
    manifest = json.loads((top / "P1" / "manifest.json").read_text())
    assert manifest["participant"] == "P9" and (top / "P1" / "consent.txt").exists()
    assert sorted(p.name for p in (top / "P1" / "logs").iterdir()) == sorted(
        Path(rec["path"]).name for rec in manifest["done"])
