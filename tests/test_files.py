"""`sbc_cli.files`: finding inputs, verifying a run folder, table currency, outputs.

Run folders are built by code (`make_run` of test_report: synthetic logs and
a manifest with every log's SHA-256); each test damages one thing and checks
that every command names it the same way and exits with the documented code.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from test_report import make_run, small_config

from sbc_cli.cli import main
from sbc_cli.errors import ConfigError, NoInputError, OutputError, OutputExistsError
from sbc_cli.files.atomic import AtomicFile, check_outputs, clean_temp_files, temp_path, write_text
from sbc_cli.files.discover import discover
from sbc_cli.files.formats import output_format
from sbc_cli.files.manifest import ManifestError, read_manifest, verify_run
from sbc_cli.metrics.compute import compute_metrics
from sbc_cli.metrics.gather import gather


@pytest.fixture(scope="module")
def run_one(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One condition, two sets, three policies: six logs."""
    return make_run(tmp_path_factory.mktemp("run1"), small_config(), sets=2,
                    conditions=((0, 0),))


def _copy(run: Path, tmp_path: Path) -> Path:
    folder = tmp_path / "run"
    shutil.copytree(run, folder)
    return folder


def invoke(*args: str):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_checking_a_run_keeps_only_the_compact_index_of_its_logs(tmp_path: Path):
    """verify_run and the table check read the record's entries once into the index
    (size, SHA-256, outcome count), never the whole entries (issue 18: a 1,000-set
    record would take ~700 MB as Python objects)."""
    from sbc_cli.sim.design import Condition
    from sbc_cli.sim.sweep import simulate

    simulate(tmp_path / "run", small_config(), sets=1, conditions=[Condition(0, 0)], jobs=1)
    m = read_manifest(tmp_path / "run" / "manifest.json")
    assert m.record is not None  # a version-2 sweep manifest and its record
    check = verify_run(m)
    assert check.ok and len(check.usable) == 3
    assert m._written is None  # the full entries were never materialised
    full = {e["path"]: e for e in m.iter_written()}
    assert set(m.written_index) == set(full)
    for rel, entry in full.items():
        small = m.written_index[rel]
        assert (small.size, small.sha256, small.outcomes) == \
            (entry["size"], entry["sha256"], len(entry["outcomes"]))


def test_read_columns_gives_read_tables_values_across_chunks(tmp_path: Path):
    """The compact column reader (compare, check and the report of a sweep) against the
    table reader, on simulated and experiment rows, with chunks smaller than the table."""
    import numpy as np

    from sbc_cli.files.tables import TEXT_COLUMNS, read_columns, read_table

    root = Path(__file__).resolve().parents[1] / "sample_logs"
    res = invoke("metrics", root, "--out", tmp_path / "m.csv")
    assert res.exit_code in (0, 3), res.output
    full = read_table(tmp_path / "m.csv")
    assert len(full) > 100 and set(full["session_kind"]) > {""}
    for chunk_rows in (7, 16_384):
        compact = read_columns(tmp_path / "m.csv", chunk_rows=chunk_rows)
        assert len(compact) == len(full) and len(compact.columns) >= 20
        for c in compact.columns:
            if c in TEXT_COLUMNS:
                assert compact[c].dtype == "category", c
                assert compact[c].astype(str).tolist() == full[c].astype(str).tolist(), c
            else:
                assert np.array_equal(np.asarray(compact[c], dtype=float),
                                      np.asarray(full[c], dtype=float), equal_nan=True), c


def test_verify_names_changed_unplanned_and_missing_logs(run_one: Path, tmp_path: Path):
    run = _copy(run_one, tmp_path)
    logs = sorted(run.rglob("*.mcap"))
    changed, gone = logs[0], logs[1]
    data = bytearray(changed.read_bytes())
    data[len(data) // 2] ^= 0x01
    changed.write_bytes(bytes(data))
    gone.unlink()
    stray = run / "logs" / "i0_a0" / "set0009_bell.mcap"
    shutil.copy(logs[2], stray)
    check = verify_run(read_manifest(run / "manifest.json"))
    reasons = {p.name: r for p, r in check.problems}
    assert "SHA-256 differs" in reasons[changed.name]
    assert "not on disk" in reasons[gone.name]
    assert "not planned" in reasons[stray.name]
    assert len(check.usable) == 4 and not check.ok
    for cmd in (["metrics", run, "--out", tmp_path / "m.csv"],
                ["compare", run],
                ["report", run, "--out", tmp_path / "r.html"],
                ["check", run]):
        r = invoke(*cmd)
        assert r.exit_code == 3, (cmd, r.output)
        for name in (changed.name, gone.name, stray.name):
            assert name in r.stderr, (cmd, name, r.stderr)
        assert "internal error" not in r.stderr


def test_a_stale_table_is_not_used_for_a_different_run(run_one: Path, tmp_path: Path):
    run = _copy(run_one, tmp_path)
    table = compute_metrics([run]).approaches
    table.to_csv(run / "metrics.csv", index=False)
    assert gather([run]).used[0][1] == "metrics table in the run folder"
    # the run is replaced by a one-set run with another seed (the old metrics.csv stays)
    shutil.rmtree(run / "logs")
    (run / "manifest.json").unlink()
    make_run(run, small_config(), seed=99, sets=1, conditions=((0, 0),))
    got = gather([run])
    assert "metrics computed" in got.used[0][1]
    assert set(got.table["seed"].astype(int)) == {99} and len(got.table) == 6
    assert any("metrics.csv: not used" in w for w in got.warnings)


def test_unreadable_manifest_skips_the_folder_with_a_way_out(run_one: Path, tmp_path: Path):
    run = _copy(run_one, tmp_path)
    (run / "manifest.json").write_text("[" * 200_000, encoding="utf-8")
    with pytest.raises(ManifestError, match="nested too deeply"):
        read_manifest(run / "manifest.json")
    got = gather([run, run_one])
    assert [p for p, _ in got.skipped] == [run]
    assert "logs/ folder" in got.skipped[0][1]
    assert len(got.table) == 12  # the good run still counts


def test_missing_inputs_exit_3_with_others_and_2_alone(run_one: Path, tmp_path: Path):
    dangling = tmp_path / "dangling.mcap"
    dangling.symlink_to(tmp_path / "nowhere.mcap")
    good = next(run_one.rglob("*bell.mcap"))
    for cmd in (["metrics", "--out", tmp_path / "m.csv"], ["compare"],
                ["report", "--out", tmp_path / "r.html"], ["check"]):
        r = invoke(*cmd[:1], good, dangling, tmp_path / "nope.csv", *cmd[1:])
        assert r.exit_code == 3, (cmd, r.output)
        assert "dangling symbolic link" in r.stderr and "nope.csv" in r.stderr
        r = invoke(*cmd[:1], dangling, tmp_path / "nope.csv", *cmd[1:], "--force")
        assert r.exit_code == 2, (cmd, r.output)
        assert "no input exists" in r.stderr
    with pytest.raises(NoInputError):
        gather([tmp_path / "nope"])
    # inside a folder, a dangling link is named too
    folder = tmp_path / "logs"
    folder.mkdir()
    shutil.copy(good, folder / "a.mcap")
    (folder / "b.mcap").symlink_to(tmp_path / "gone.mcap")
    found = discover([folder])
    assert [f.name for f in found.logs] == ["a.mcap"]
    assert [(p.name, r) for p, r in found.skipped] == [("b.mcap", "dangling symbolic link")]


def test_the_same_trial_twice_is_counted_once(run_one: Path, tmp_path: Path):
    log = next(run_one.rglob("*bell.mcap"))
    copies = []
    for k in range(3):
        copies.append(tmp_path / f"copy{k}.mcap")
        shutil.copy(log, copies[-1])
    others = [p for p in run_one.rglob("*.mcap") if "bell" not in p.name]
    r = invoke("compare", *copies, *others, "--format", "json")
    assert r.exit_code == 3, r.output
    doc = json.loads(r.stdout)
    n_bell = {t["n_reference"] for t in doc["tests"] if t["measure"] == "helpfulness"}
    assert n_bell == {2}  # one log of two approaches, not three copies
    assert r.stderr.count("the same trial as") == 2
    r = invoke("check", *copies, *others)
    assert r.exit_code == 3 and r.stderr.count("the same trial as") == 2


def test_out_is_never_an_input_and_honours_its_extension(run_one: Path, tmp_path: Path):
    log = tmp_path / "in.mcap"
    shutil.copy(next(run_one.rglob("*.mcap")), log)
    before = log.read_bytes()
    r = invoke("metrics", log, "--out", log, "--force")
    assert r.exit_code == 2 and log.read_bytes() == before
    with pytest.raises(OutputExistsError, match="names one of the inputs"):
        check_outputs([tmp_path / "x.mcap"], True, [tmp_path])
    with pytest.raises(OutputExistsError, match="names one of the inputs"):
        check_outputs([log], True, [log])
    table = tmp_path / "m.csv"
    assert invoke("metrics", run_one, "--out", table).exit_code == 0
    r = invoke("compare", table, "--out", tmp_path / "c.json")
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "c.json").read_text())["schema"] == "sbc.compare/1"
    r = invoke("compare", table, "--out", tmp_path / "c.csv")
    assert list(pd.read_csv(tmp_path / "c.csv").columns)[:2] == ["intent_level",
                                                                 "autonomy_level"]
    r = invoke("compare", table, "--format", "csv", "--out", tmp_path / "c2.json")
    assert r.exit_code == 2 and "ends in .json" in r.stderr
    r = invoke("check", table, "--out", tmp_path / "f.json")
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "f.json").read_text())["schema"] == "sbc.findings/2"
    r = invoke("report", table, "--out", tmp_path / "r.json")
    assert r.exit_code == 2 and "does not write" in r.stderr


def test_output_format_rules():
    assert output_format(Path("a.json"), ("text", "json")) == "json"
    assert output_format(Path("a.out"), ("text", "json"), default="text") == "text"
    assert output_format(Path("a.out"), ("text", "json"), given="json") == "json"
    with pytest.raises(ConfigError, match="ends in .txt"):
        output_format(Path("a.txt"), ("text", "json"), given="json")
    with pytest.raises(ConfigError, match="cannot tell"):
        output_format(Path("a.xlsx"), ("csv",))


def test_atomic_writer_leaves_nothing_half_written(tmp_path: Path):
    out = tmp_path / "a.txt"
    write_text(out, "first")
    with pytest.raises(RuntimeError), AtomicFile(out, "w") as f:
        f.write("partial")
        raise RuntimeError("boom")
    assert out.read_text() == "first" and not list(tmp_path.glob(".*.tmp"))
    with pytest.raises(OutputExistsError):
        check_outputs([out], force=False)
    with pytest.raises(ConfigError, match="same file"):
        check_outputs([tmp_path / "b.csv", tmp_path / "b.csv"], force=True)
    with pytest.raises(OutputError, match=r"x\.txt: cannot write"):
        write_text(out / "x.txt", "x")  # its folder is a file
    # a temporary file of a process that is gone is cleaned up; this process's is kept
    dead = tmp_path / ".x.mcap.999999999-0123abcd.tmp"
    dead.write_text("")
    mine = temp_path(tmp_path / "y.mcap")
    mine.write_text("")
    assert clean_temp_files(tmp_path) == [dead] and mine.exists()


def test_an_output_never_replaces_a_table_that_was_read(run_one: Path, tmp_path: Path):
    run = _copy(run_one, tmp_path)
    compute_metrics([run]).approaches.to_json(run / "metrics.json", orient="records")
    before = (run / "metrics.json").read_bytes()
    for cmd in (["check", run, "--out", run / "metrics.json", "--force"],
                ["compare", run, "--out", run / "metrics.json", "--force"]):
        r = invoke(*cmd)
        assert r.exit_code == 2 and "names one of the inputs" in r.stderr, (cmd, r.output)
    assert (run / "metrics.json").read_bytes() == before


def test_a_folder_of_run_folders_is_read_without_a_skip_of_its_own(run_one: Path,
                                                                    tmp_path: Path):
    """An experiment's folder of participant sessions, or a folder of runs: no exit 3."""
    parent = tmp_path / "all"
    shutil.copytree(run_one, parent / "A")
    empty = tmp_path / "empty"
    empty.mkdir()
    r = invoke("check", parent)
    assert r.exit_code == 0 and "no metrics table" not in r.stderr, r.output
    found = discover([parent, empty])
    assert [s.path for s in found.sources] == [parent / "A", empty]
    r = invoke("check", empty)  # a folder with nothing in it is still named
    assert r.exit_code != 0 and "no metrics table or .mcap log" in r.stderr
