"""Distributed sweeps: a Dask LocalCluster and --shard/sbc merge give the --jobs 1 run's bytes.

One small plan is run once with --jobs 1 (the reference); the Dask run, and
the three shards merged with `sbc merge`, must have logs with the same
SHA-256 and the same manifest (but for the run time and the shards' names).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from sbc_cli.cli import main
from sbc_cli.files.manifest import read_manifest, sha256_file, verify_run

PLAN = ["--sets", "3", "--intent-levels", "0,5", "--autonomy-levels", "5"]
_TIMING = ("elapsed_s", "merged_from")


def invoke(*args: object):
    return CliRunner().invoke(main, [str(a) for a in args])


def _hashes(run: Path) -> dict[str, str]:
    return {f.relative_to(run).as_posix(): sha256_file(f) for f in sorted(run.rglob("*.mcap"))}


def _manifest(run: Path) -> dict:
    doc = json.loads((run / "manifest.json").read_text())
    header = {k: v for k, v in doc.items() if k not in _TIMING}
    return {"header": header, "record": (run / "manifest.jsonl").read_bytes()}


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run"
    r = invoke("simulate", "--out", out, "--jobs", "1", *PLAN)
    assert r.exit_code == 0, r.output
    return out


def test_shards_merged_are_the_unsharded_run(reference: Path, tmp_path: Path):
    parts = [tmp_path / f"part{i}" for i in range(3)]
    for i, part in enumerate(parts):
        r = invoke("simulate", "--out", part, "--jobs", "1", "--shard", f"{i}/3", *PLAN)
        assert r.exit_code == 0, r.output
    assert sum(len(_hashes(p)) for p in parts) == len(_hashes(reference))
    # a shard alone is a run of its own: complete and verified, but only its part
    check = verify_run(read_manifest(parts[1] / "manifest.json"))
    assert check.ok and len(check.usable) == len(_hashes(parts[1]))
    r = invoke("merge", *reversed(parts), "--out", tmp_path / "full", "--format", "json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["logs"] == len(_hashes(reference))
    assert _hashes(tmp_path / "full") == _hashes(reference)
    assert _manifest(tmp_path / "full") == _manifest(reference)
    r = invoke("check", tmp_path / "full")
    assert r.exit_code == 0, r.output


def test_merge_refuses_what_is_not_one_complete_plan(reference: Path, tmp_path: Path):
    parts = [tmp_path / f"part{i}" for i in range(2)]
    for i, part in enumerate(parts):
        assert invoke("simulate", "--out", part, "--jobs", "1", "--shard", f"{i}/2",
                      *PLAN).exit_code == 0
    r = invoke("merge", parts[0], "--out", tmp_path / "m")
    assert r.exit_code == 2 and "1/2 missing" in r.stderr
    r = invoke("merge", parts[0], parts[0], "--out", tmp_path / "m")
    assert r.exit_code == 2 and "also" in r.stderr
    r = invoke("merge", parts[0], reference, "--out", tmp_path / "m")
    assert r.exit_code == 2 and "not a shard" in r.stderr
    other = tmp_path / "other"
    assert invoke("simulate", "--out", other, "--jobs", "1", "--shard", "1/2", "--seed", "4",
                  *PLAN).exit_code == 0
    r = invoke("merge", parts[0], other, "--out", tmp_path / "m")
    assert r.exit_code == 2 and "not shards of the same plan" in r.stderr
    log = next(parts[1].rglob("*.mcap"))
    log.write_bytes(log.read_bytes()[:-1] + b"\0")
    r = invoke("merge", *parts, "--out", tmp_path / "m")
    assert r.exit_code == 2 and "SHA-256" in r.stderr
    assert not (tmp_path / "m").exists()
    shutil.copytree(reference, tmp_path / "taken")
    r = invoke("merge", *parts, "--out", tmp_path / "taken")
    assert r.exit_code == 2


@pytest.mark.slow
def test_dask_local_cluster_gives_the_jobs_1_bytes(reference: Path, tmp_path: Path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        r = invoke("simulate", "--out", tmp_path / "dask", "--executor", "dask",
                   "--scheduler", cluster.scheduler_address, *PLAN)
    assert r.exit_code == 0, r.output
    assert _hashes(tmp_path / "dask") == _hashes(reference)
    assert _manifest(tmp_path / "dask") == _manifest(reference)


def test_dask_needs_a_reachable_scheduler(tmp_path: Path):
    pytest.importorskip("distributed")
    r = invoke("simulate", "--out", tmp_path / "d", "--executor", "dask", *PLAN)
    assert r.exit_code == 2 and "--scheduler" in r.stderr


SCRIPT = """
from sbc_cli.config import load_config
from sbc_cli.sim.design import Condition
from sbc_cli.sim.sweep import simulate

result = simulate({out!r}, load_config(None), sets=2, jobs=2, conditions=[Condition(0, 0)],
                  policies={policies!r})
print("trials", result.summary()["trials"])
"""


def _script(tmp_path: Path, out: Path, policies: tuple[str, ...]):
    import subprocess
    import sys

    script = tmp_path / "snippet.py"  # no `if __name__ == "__main__":` guard, on purpose
    script.write_text(SCRIPT.format(out=str(out), policies=policies))
    env = {**__import__("os").environ,
           "PYTHONPATH": str(Path(__file__).parent)}  # for the failing test policy
    return subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path, env=env)


def test_the_library_needs_no_main_guard_under_spawn(tmp_path: Path):
    r = _script(tmp_path, tmp_path / "run", ("positive", "negative", "bell"))
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.count("trials") == 1 and "trials 6" in r.stdout  # workers did not re-run
    assert read_manifest(tmp_path / "run" / "manifest.json").complete


def test_a_failed_library_call_leaves_no_half_written_run(tmp_path: Path):
    r = _script(tmp_path, tmp_path / "run", ("bell", "test_resume:boom_policy"))
    assert r.returncode != 0
    assert "boom" in r.stderr and "BrokenProcessPool" not in r.stderr
    assert not (tmp_path / "run").exists()
