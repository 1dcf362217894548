"""Interrupted sweeps: kill -9 and Ctrl-C, no worker left behind, --resume gives the same bytes.

The sweep runs as a real `sbc simulate --jobs 2` process; the test waits
for its first logs, stops it, checks that no process of it is left and that
the manifest says exactly what is on disk, resumes it, and compares every
log's SHA-256 with an uninterrupted `--jobs 1` run of the same plan.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from sbc_cli.cli import main
from sbc_cli.files.manifest import read_manifest, sha256_file, verify_run

SBC = str(Path(sys.executable).parent / "sbc")
# bell, with a pause per call: every batch takes seconds on any machine, so a
# kill after the first recorded batch always finds work left (the engine alone
# runs this plan in about a second).
PLAN = ["--sets", "12", "--intent-levels", "0,5", "--autonomy-levels", "0,5",
        "--policy", "positive", "--policy", "negative", "--policy", "test_resume:slow_bell"]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(
    [str(Path(__file__).parent), *filter(None, [os.environ.get("PYTHONPATH")])])}


def slow_bell(d, est, model):
    """The bell-shaped policy, 4 ms slower per call (the interrupted sweeps' policy)."""
    from sbc_cli.model.policies import bell

    time.sleep(0.004)
    return bell(d, est, model)


def _descendants(pid: int) -> set[int]:
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            kids = Path(f"/proc/{p}/task/{p}/children").read_text().split()
        except OSError:
            continue
        for k in map(int, kids):
            out.add(k)
            todo.append(k)
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def _left(pids: list[int], within: float) -> list[int]:
    """The processes still alive after waiting up to `within` seconds for them to end."""
    deadline = time.monotonic() + within
    while any(_alive(k) for k in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return [k for k in pids if _alive(k)]


def _hashes(run: Path) -> dict[str, str]:
    return {f.relative_to(run).as_posix(): sha256_file(f) for f in sorted(run.rglob("*.mcap"))}


def _default_sigint() -> None:
    # A shell's background job (`cmd &`, nohup) starts with SIGINT ignored, and a
    # Python started so keeps ignoring it, rightly; the sweep under test must be a
    # foreground one whoever runs the suite.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(out: Path) -> subprocess.Popen:
    return subprocess.Popen([SBC, "simulate", "--out", str(out), "--jobs", "2", *PLAN],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=ENV, preexec_fn=_default_sigint)


def _recorded(out: Path) -> int:
    """Logs the manifest's record holds as written (appended as each batch finishes)."""
    try:
        with open(out / "manifest.jsonl", "rb") as f:
            return sum(1 for line in f if line.startswith(b'{"written":'))
    except OSError:
        return 0


def _wait_for_logs(out: Path, proc: subprocess.Popen, recorded: bool = False,
                   timeout: float = 120) -> list[int]:
    t0 = time.monotonic()
    kids: set[int] = set()
    while time.monotonic() - t0 < timeout:
        kids |= _descendants(proc.pid)
        if (_recorded(out) if recorded else any(out.rglob("*.mcap"))):
            return sorted(kids | _descendants(proc.pid))
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("no log appeared")


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    out = tmp_path_factory.mktemp("ref") / "run"
    r = subprocess.run([SBC, "simulate", "--out", str(out), "--jobs", "1", *PLAN],
                       capture_output=True, text=True, timeout=600, env=ENV)
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith("simulate:")  # nothing but progress
    return _hashes(out)


def _consistent(out: Path) -> int:
    m = read_manifest(out / "manifest.json")
    check = verify_run(m)
    unrecorded = [p for p, why in check.problems if "not recorded" in why]
    assert all("not recorded" in why for _p, why in check.problems), check.problems
    assert len(check.usable) == len(m.written)
    assert not list(out.rglob("*.tmp"))
    return len(m.written) + len(unrecorded)


@pytest.mark.slow
def test_kill_9_leaves_no_worker_and_resume_gives_identical_logs(reference, tmp_path):
    out = tmp_path / "run"
    proc = _start(out)
    kids = _wait_for_logs(out, proc, recorded=True)
    assert kids, "the sweep runs in worker processes"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    assert not _left(kids, 10), "a worker outlived its killed parent"
    before = len(_hashes(out))
    assert 0 < before < len(reference)
    r = CliRunner().invoke(main, ["simulate", "--out", str(out), "--resume", "--jobs", "2",
                                  "--format", "json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["trials"] == len(reference) and summary["resumed"] > 0
    assert _hashes(out) == reference
    assert read_manifest(out / "manifest.json").complete
    assert not list(out.rglob("*.tmp"))


@pytest.mark.slow
def test_ctrl_c_stops_in_seconds_keeps_finished_logs_and_names_the_resume(reference, tmp_path):
    out = tmp_path / "run"
    proc = _start(out)
    kids = _wait_for_logs(out, proc)
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C goes to the whole group
    _stdout, stderr = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 10
    assert proc.returncode == 1, stderr
    lines = [ln for ln in stderr.splitlines() if ln.startswith("sbc:")]
    assert len(lines) == 1 and f"sbc simulate --resume --out {out}" in lines[0], stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    assert not _left(kids, 5)
    assert _consistent(out) == len(_hashes(out))
    r = CliRunner().invoke(main, ["simulate", "--out", str(out), "--resume", "--jobs", "1"])
    assert r.exit_code == 0, r.output
    assert _hashes(out) == reference


def boom_policy(d, est, model):
    """A user policy that fails (for the error-message test)."""
    raise ValueError("boom")


SMALL = ["--intent-levels", "0", "--autonomy-levels", "0", "--jobs", "1"]


def test_force_replaces_the_old_run_and_nothing_stale_is_read(tmp_path):
    out = tmp_path / "run"
    assert CliRunner().invoke(main, ["simulate", "--out", str(out), "--sets", "3",
                                     *SMALL]).exit_code == 0
    assert CliRunner().invoke(main, ["metrics", str(out), "--out",
                                     str(out / "metrics.csv")]).exit_code == 0
    r = CliRunner().invoke(main, ["simulate", "--out", str(out), "--sets", "1", "--seed", "99",
                                  *SMALL, "--force"])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.rglob("*.mcap")) == [
        "set0000_bell.mcap", "set0000_negative.mcap", "set0000_positive.mcap"]
    assert not (out / "metrics.csv").exists()
    r = CliRunner().invoke(main, ["check", str(out), "--format", "json"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)["data"]
    assert data["seed"] == "99" and data["approaches"] == 18


def test_logs_without_a_manifest_are_not_overwritten(tmp_path):
    out = tmp_path / "run"
    assert CliRunner().invoke(main, ["simulate", "--out", str(out), "--sets", "1",
                                     *SMALL]).exit_code == 0
    (out / "manifest.json").unlink()
    before = _hashes(out)
    r = CliRunner().invoke(main, ["simulate", "--out", str(out), "--sets", "1", *SMALL])
    assert r.exit_code == 2 and "no manifest" in r.stderr and "--force" in r.stderr
    assert _hashes(out) == before
    r = CliRunner().invoke(main, ["simulate", "--out", str(out), "--resume"])
    assert r.exit_code == 2 and "nothing to resume" in r.stderr


def test_a_raising_policy_is_named_and_leaves_no_run(tmp_path):
    out = tmp_path / "run"
    r = CliRunner().invoke(main, ["simulate", "--out", str(out), "--sets", "1", *SMALL,
                                  "--policy", "test_resume:boom_policy"])
    assert r.exit_code == 1, r.output
    line = r.stderr.strip().splitlines()[-1]
    assert "'test_resume:boom_policy' raised ValueError: boom" in line
    assert "condition i0_a0, set 0" in line and "internal error" not in line
    assert not out.exists()


def test_reproduce_metrics_after_resume_read_back_the_kept_logs(tmp_path):
    from sbc_cli.config import Config
    from sbc_cli.metrics.compute import compute_metrics
    from sbc_cli.pipelines.reproduce import sweep_metrics
    from sbc_cli.sim.design import Condition
    from sbc_cli.sim.sweep import simulate

    out, cfg = tmp_path / "run", Config()
    conds = [Condition(0, 0), Condition(5, 5)]
    simulate(out, cfg, sets=2, conditions=conds, metrics=True, jobs=1)
    record = (out / "manifest.jsonl").read_text().splitlines(keepends=True)
    planned = [line for line in record if line.startswith('{"planned":')]
    written = [line for line in record if line.startswith('{"written":')]
    # as if killed after two units: the record as appended so far, the header not updated
    (out / "manifest.jsonl").write_text("".join(planned + written[:6]))
    resumed = simulate(out, cfg, sets=2, conditions=conds, metrics=True, resume=True, jobs=1)
    assert resumed.resumed == 6 and len(resumed.trials) == 12
    table = sweep_metrics(resumed, cfg)
    expected = compute_metrics([out / "logs"], cfg).approaches
    assert table.drop(columns=["source"]).equals(expected.drop(columns=["source"]))
