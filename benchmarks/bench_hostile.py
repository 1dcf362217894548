"""Hostile ROS bags: each case alone (exit, line, wall, peak), then the batch against a floor.

Builds every case of tests/_hostile_bags.py (`--scale issue`: the bombs at
issue 27's sizes, a few kilobytes to tens of megabytes on disk that inflate
to 3-6 GB; `--scale test`: the suite's) and runs `sbc metrics` on each alone,
in its own process under a 4,000,000 KiB address space (as `ulimit -v
4000000`) and a 120 s timeout, printing the exit code, the one stderr line
that names the case, the wall time and the process's peak RSS. Then the
batch: every case and the valid bag in one command, against the floor of
the same run, the valid bag alone; the ratio batch / floor is the time the
hostile files add, checked against `GOAL` (each case costs sbc about what a
small bag does, so the batch stays within a small multiple of the floor
however large the bombs claim to be). `--pythonpath DIR` runs the cases
against another checkout of sbc (e.g. an older commit, for a before/after
table); the batch is skipped then unless `--batch`.

    .venv/bin/python benchmarks/bench_hostile.py [--scale issue|test] [--only NAME ...]
                                                 [--pythonpath DIR] [--batch] [--repeat 2]
                                                 [--scaling]

`--scaling` also times, in this process, reading an SQLite3 bag of 10,000 and
100,000 topics with definitions, a ROS 1 bag of 2,000 and 20,000 connections
on the mapped topic, and a metadata.yaml of 2,000 and 20,000 topics (with the
caps raised): the per-item cost must stay flat (1 linear, 10 quadratic).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import _hostile_bags as hostile  # noqa: E402

ADDRESS_GB = 4_000_000 / 2**20  # ulimit -v 4000000 (KiB)
TIMEOUT_S = 120.0
GOAL = 4.0
"""Batch / floor: the 30 hostile cases together may cost at most what three more valid bags
would (each is refused after reading a few kilobytes; measured: about 2)."""


def _line(run: hostile.Run, case: hostile.Case) -> str:
    mine = [ln for ln in run.stderr.splitlines() if f"{case.named}:" in ln]
    if run.code == -9:
        return "(killed at the timeout)"
    if not mine:
        last = [ln for ln in run.stderr.splitlines() if ln.strip()]
        return "(no line names it)" + (f" last: {last[-1][:160]}" if last else "")
    text = mine[0].replace(str(case.named), "BAG")
    return text[:200] + (f" (+{len(mine) - 1} more)" if len(mine) > 1 else "")


def _args(root: Path, mapping: Path, paths: list[Path], out: Path, config: bool = True
          ) -> list[str]:
    """The command; `config`: with the suite's bounds file (an older sbc refuses its keys)."""
    conf = ["--config", str(root / hostile.CONFIG_NAME)] if config else []
    return ["metrics", *map(str, paths), "--mapping", str(mapping), *conf, "--out", str(out),
            "--force"]


def _rows(out: Path, ref: Path | None) -> str:
    """For a case whose rows should come out: whether they are the undamaged bag's."""
    import pandas as pd

    if ref is None or not out.exists() or not ref.exists():
        return " [no rows written]" if ref is not None else ""
    got, want = (pd.read_csv(f).drop(columns=["source"]) for f in (out, ref))
    if got.shape == want.shape and got.equals(want):
        return " [rows = the undamaged bag's]"
    return (f" [ROWS DIFFER: {len(got)} approaches, success {got['success'].tolist()}; the "
            f"undamaged bag: {len(want)}, {want['success'].tolist()}]")


def _cases(root: Path, valid: Path, mapping: Path, cases: list[hostile.Case],
           pythonpath: str | None) -> None:
    refs = {}
    for name, bag in (("valid", valid), ("ros1", root / "valid.bag")):
        refs[name] = root / f"ref_{name}.csv"
        hostile.run_sbc(_args(root, mapping, [bag], refs[name], pythonpath is None), root,
                        address_gb=ADDRESS_GB, timeout=TIMEOUT_S, pythonpath=pythonpath)
    print(f"{'case':18s} {'exit':>4s} {'wall s':>7s} {'peak MB':>8s}  line")
    for case in cases:
        out = root / f"{case.name}.csv"
        run = hostile.run_sbc(_args(root, mapping, case.paths, out, pythonpath is None), root,
                              address_gb=ADDRESS_GB, timeout=TIMEOUT_S, pythonpath=pythonpath)
        ref = (refs["ros1"] if case.name == "bad_index_data" else refs["valid"]) \
            if case.rows else None
        print(f"{case.name:18s} {run.code:4d} {run.wall:7.1f} {run.peak_mb:8.0f}  "
              f"{_line(run, case)}{_rows(out, ref)}", flush=True)


def _batch(root: Path, valid: Path, mapping: Path, cases: list[hostile.Case], repeat: int,
           pythonpath: str | None) -> None:
    inputs = [valid] + [p for c in cases for p in c.paths]
    floor, batch = float("inf"), float("inf")
    code, peak = 0, 0.0
    for _ in range(repeat):
        f = hostile.run_sbc(_args(root, mapping, [valid], root / "floor.csv", pythonpath is None),
                            root,
                            address_gb=ADDRESS_GB, timeout=TIMEOUT_S, pythonpath=pythonpath)
        b = hostile.run_sbc(_args(root, mapping, inputs, root / "batch.csv", pythonpath is None),
                            root,
                            address_gb=ADDRESS_GB, timeout=TIMEOUT_S, pythonpath=pythonpath)
        floor, batch = min(floor, f.wall), min(batch, b.wall)
        code, peak = b.code, max(peak, b.peak_mb)
    import pandas as pd

    rows = pd.read_csv(root / "batch.csv") if (root / "batch.csv").exists() else None
    valid_rows = 0 if rows is None else int((rows["source"] == str(valid)).sum())
    print(f"floor (the valid bag alone): {floor:.2f} s")
    print(f"batch ({len(cases)} cases + the valid bag): {batch:.2f} s, exit {code}, peak "
          f"{peak:.0f} MB, valid rows {valid_rows}")
    ratio = batch / floor
    print(f"ratio batch / floor = {ratio:.2f}  (goal < {GOAL:.0f}: "
          f"{'met' if ratio < GOAL else 'NOT MET'})")


def _sqlite_topics(root: Path, valid: Path, n: int) -> Path:
    """The valid bag with `n` more topics, each with a stored definition."""
    import sqlite3

    bag = root / f"topics_{n}"
    shutil.copytree(valid, bag)
    con = sqlite3.connect(next(bag.glob("*.db3")))
    first = con.execute("SELECT max(id) FROM topics").fetchone()[0] + 1
    con.executemany("INSERT INTO topics VALUES (?, ?, 'std_msgs/msg/String', 'cdr', '', '')",
                    [(first + i, f"/junk{i}") for i in range(n)])
    con.executemany("INSERT INTO message_definitions (topic_type, encoding, "
                    "encoded_message_definition, type_description_hash) VALUES "
                    "(?, 'ros2msg', 'string data', '')",
                    [(f"junk_msgs/msg/T{i}",) for i in range(n)])
    con.commit()
    con.close()
    return bag


def _scaling(root: Path, valid: Path, repeat: int) -> None:
    """Per-item cost at n and 10 n: about 1 when linear, about 10 when quadratic."""
    import yaml
    from _timing import best

    from sbc_cli.logs.container import Limits
    from sbc_cli.recordings.bags import open_recording
    from sbc_cli.recordings.yamltree import yaml_tree

    def sqlite(n: int) -> float:
        bag = _sqlite_topics(root, valid, n)
        lim = Limits(max_topics=n + 100)

        def read() -> None:
            with open_recording(bag, lim) as rec:
                for _ in rec.messages(["/arm/tool_pose"]):
                    pass
        return best(read, repeat)

    def ros1(n: int) -> float:
        bag = hostile.ros1_bag(root / f"conns_{n}.bag", b"", "none", 0, n_conns=n)
        lim = Limits(max_topics=n + 100)

        def read() -> None:
            with open_recording(bag, lim) as rec:
                for _ in rec.messages(["/arm/tool_pose"]):
                    pass
        return best(read, repeat)

    def metadata(n: int) -> float:
        text = yaml.safe_dump({"rosbag2_bagfile_information": {
            "version": 9, "topics_with_message_count": [
                {"topic_metadata": {"name": f"/t{i}", "type": "std_msgs/msg/String",
                                    "serialization_format": "cdr"}, "message_count": 3}
                for i in range(n)]}})
        return best(lambda: yaml_tree(text, 100, 64), repeat)

    print("linear in the number of topics, connections, metadata.yaml entries "
          "(per-item cost at 10 n / at n: 1 linear, 10 quadratic)")
    for what, fn, n in (("SQLite3 topics with definitions", sqlite, 10_000),
                        ("ROS 1 connections on one topic", ros1, 2_000),
                        ("metadata.yaml topics", metadata, 2_000)):
        small, large = fn(n), fn(10 * n)
        print(f"  {what:34s} {n:>7d}: {small:6.2f} s  {10 * n:>7d}: {large:6.2f} s  "
              f"per-item ratio {large / small / 10:.2f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", choices=("issue", "test"), default="issue")
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--pythonpath", default=None)
    ap.add_argument("--batch", action="store_true")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--scaling", action="store_true",
                    help="also time reading 10 times more topics and connections")
    a = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="sbc-hostile-"))
    try:
        valid, mapping, cases = hostile.build(root, a.scale)
        chosen = [c for c in cases if not a.only or c.name in a.only]
        _cases(root, valid, mapping, chosen, a.pythonpath)
        if a.pythonpath is None or a.batch:
            _batch(root, valid, mapping, chosen, a.repeat, a.pythonpath)
        if a.scaling:
            _scaling(root, valid, a.repeat)
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
