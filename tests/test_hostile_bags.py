"""Hostile and damaged ROS bags: one line each, bounded memory, the rest of a batch read.

Every case of tests/_hostile_bags.py runs in its own `sbc metrics` process
under a 3 GiB address-space limit and a timeout, so a regression fails a
test instead of taking the machine down; each asserts its exit code, the one
stderr line that names it (and its words), and the peak RSS the kernel
reports for that process. Then the whole batch and one valid bag in one
command (exit 3, the valid rows written), the memory a process holds after
each refused bomb, a split bag of more parts than the process may open
files, and the cases sbc now reads as the recorder wrote them (a
write-ahead log, a part listed twice, a type metadata.yaml gets wrong). The
time bound of the batch is benchmarks/bench_hostile.py's.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import _hostile_bags as hostile  # noqa: E402
import _rosbags_session as session  # noqa: E402

pytestmark = pytest.mark.slow  # thirty-odd sbc processes

PEAK_MB = 600
"""Peak RSS allowed to any case: the interpreter with pandas and scipy (~220 MB) and the
largest bound a case may fill (one message of inputs.max_message_bytes, 256 MiB). Reading
the bombs whole would take 1.3 GiB or more."""

CASES = [
    "fifo_db3", "fifo_beside", "fifo_part", "fifo_metadata", "fifo_mapping", "zero_mapping",
    "zero_link", "sparse", "link_loop", "bz2_bomb", "bz2_claim", "lz4_bomb",
    "many_connections", "bad_chunk_info", "bad_index_data", "huge_header", "message_bomb",
    "file_bomb", "file_bomb_db", "generated", "many_topics", "many_parts", "alias_distro",
    "alias_mode", "alias_count", "deep_yaml", "wal", "part_twice", "passwd", "type_mismatch",
]


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, Path, Path, dict[str, hostile.Case]]:
    root = tmp_path_factory.mktemp("hostile")
    valid, mapping, cases = hostile.build(root, "test")
    return root, valid, mapping, {c.name: c for c in cases}


def test_the_generator_builds_every_case(built):
    assert sorted(built[3]) == sorted(CASES)


def _metrics(root: Path, mapping: Path, paths: list[Path], out: Path, **kw) -> hostile.Run:
    return hostile.run_sbc(["metrics", *map(str, paths), "--mapping", str(mapping),
                            "--config", str(root / hostile.CONFIG_NAME), "--out", str(out)],
                           root, address_gb=3.0, **kw)


def _rows(out: Path) -> pd.DataFrame:
    return pd.read_csv(out).drop(columns=["source"])


@pytest.mark.parametrize("name", CASES)
def test_each_hostile_case_is_one_line_with_its_exit_code(built, name):
    root, valid, mapping, cases = built
    case = cases[name]
    out = root / f"{name}.csv"
    run = _metrics(root, mapping, case.paths, out)
    assert run.code == case.exit, run.stderr
    assert "Traceback" not in run.stderr and "internal error" not in run.stderr
    lines = [ln for ln in run.stderr.splitlines() if f"{case.named}:" in ln]
    if case.words:
        assert len(lines) == 1 and case.words in lines[0], run.stderr
    else:
        assert lines == [], run.stderr
    assert run.peak_mb < PEAK_MB, (name, run.peak_mb)
    if case.rows:
        ref = root / "valid.csv"
        if not ref.exists():
            assert _metrics(root, mapping, [valid], ref).code == 0
        got = _rows(out)
        if name == "bad_index_data":  # the ROS 1 bag it was made from, read in full
            ref = root / "valid_ros1.csv"
            assert _metrics(root, mapping, [root / "valid.bag"], ref).code == 0
        pd.testing.assert_frame_equal(got, _rows(ref))


def test_the_whole_batch_and_a_valid_bag_in_one_command(built):
    root, valid, mapping, cases = built
    inputs = [valid] + [p for c in cases.values() for p in c.paths]
    out = root / "batch.csv"
    run = _metrics(root, mapping, inputs, out)
    assert run.code == 3, run.stderr
    assert "Traceback" not in run.stderr
    for case in cases.values():
        lines = [ln for ln in run.stderr.splitlines() if f"{case.named}:" in ln]
        assert len(lines) == (1 if case.words else 0), (case.name, lines)
        if case.words:
            assert case.words in lines[0], (case.name, lines)
    sources = set(pd.read_csv(out)["source"])
    assert str(valid) in sources
    read = {str(c.named if c.name == "fifo_beside" else c.paths[0]) for c in cases.values()
            if c.rows}
    assert {s for s in sources if s != str(valid)} <= read | {
        str(cases["fifo_beside"].paths[0] / "valid_copy")}
    assert run.peak_mb < PEAK_MB


_RSS = """
import gc, json, sys
from pathlib import Path
from sbc_cli.config import load_config
from sbc_cli.metrics.compute import compute_metrics
from sbc_cli.recordings.mapping import load_mapping

def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20

config, mapping = load_config(sys.argv[1]), load_mapping(sys.argv[2])
out = []
for path in sys.argv[3:]:
    res = compute_metrics([Path(path)], config, mapping)
    out.append((path, len(res.skipped), rss_mb()))
print(json.dumps(out))
"""


def test_memory_is_returned_after_each_refused_bomb(built):
    root, valid, mapping, cases = built
    bombs = ["bz2_bomb", "lz4_bomb", "message_bomb", "file_bomb", "file_bomb_db", "generated",
             "many_topics", "alias_distro", "bz2_claim", "huge_header"]
    paths = [valid, valid] + [cases[b].paths[0] for b in bombs] + [valid]
    script = root / "rss.py"
    script.write_text(_RSS)
    res = subprocess.run([sys.executable, str(script), str(root / hostile.CONFIG_NAME),
                          str(mapping), *map(str, paths)], capture_output=True, text=True,
                         timeout=300, preexec_fn=hostile.limit_address(3.0))
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout)
    assert [skipped for _, skipped, _ in got] == [0, 0] + [1] * len(bombs) + [0]
    before = got[1][2]  # after the valid bag was read twice: imports and caches settled
    for path, _, rss in got[2:]:
        assert rss < before + 48, (path, rss, before)


def test_a_split_bag_of_more_parts_than_open_files_allowed_is_read(tmp_path):
    """Parts are opened one at a time: 40 parts under a limit of 32 open files."""
    mapping = tmp_path / hostile.MAPPING_NAME
    mapping.write_text(session.MAPPING)
    ref = tmp_path / "whole.csv"
    whole = session.write_ros2(tmp_path / "whole", "mcap", n_ticks=200)
    for storage in ("mcap", "sqlite3"):
        bag = hostile.split_bag(tmp_path / f"split_{storage}", storage, parts=40, n_ticks=200)
        out = tmp_path / f"{storage}.csv"
        run = hostile.run_sbc(["metrics", str(bag), "--mapping", str(mapping), "--out",
                               str(out)], tmp_path, nofile=32)
        assert run.code == 0, run.stderr
        if not ref.exists():
            assert hostile.run_sbc(["metrics", str(whole), "--mapping", str(mapping), "--out",
                                    str(ref)], tmp_path).code == 0
        pd.testing.assert_frame_equal(_rows(out), _rows(ref))
