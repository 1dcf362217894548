"""Peak memory and wall time of `sbc reproduce --keep-steps none` against the number of sets.

    .venv/bin/python benchmarks/bench_memory.py [--sets 8 100 1000] [--jobs 2]
                                                [--executor local|dask] [--keep DIR]

Each run is a fresh process tree, sampled every 0.1 s through /proc: the
parent's peak resident set (its VmHWM, exact), the largest peak of any one
process (a worker's), and the peak of the whole tree's resident sets summed
(sampled). With `--executor dask` the sweep runs on a `distributed.LocalCluster`
of `--jobs` worker processes (one thread each) started by the parent, through
`reproduce(executor=DaskExecutor(client))`; the workers are the cluster's.
Two floors are measured in the same run, on the same machine and load: a
process that only imports `sbc_cli.sim.sweep`, and the bare sweep of one set
(`sbc simulate --sets 1 --keep-steps none`, all 36 conditions, the same jobs).
Goals (issue 18): the parent's peak at most 500 MB at 100 and at 1,000 sets,
flat in the number of sets. The machine is shared: repeat, and read ratios.
`--keep DIR` keeps each run folder (DIR/setsN) to compare outputs.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

GOAL_MB = 500.0

DASK = """
import sys
from distributed import Client, LocalCluster
from sbc_cli.pipelines.reproduce import reproduce
from sbc_cli.sim.executors import DaskExecutor
out, sets, jobs = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
with LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                  dashboard_address=None) as cluster, Client(cluster) as client:
    res = reproduce(out, sets=sets, jobs=jobs, keep_steps="none",
                    executor=DaskExecutor(client), log=lambda m: print(m, file=sys.stderr))
    print(res.check.counts_text())
"""


@dataclass
class Peak:
    wall_s: float
    parent_mb: float
    process_mb: float
    tree_mb: float
    code: int
    stages: list[str]
    """Each line the run printed (its stages), with the parent's resident set then."""


def _status(pid: int) -> tuple[float, float]:
    """(VmRSS, VmHWM) of a process in MB; zeros when it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            text = f.read()
    except OSError:
        return 0.0, 0.0
    fields = {line.split(":")[0]: line.split()[1] for line in text.splitlines()
              if line.startswith(("VmRSS", "VmHWM"))}
    return int(fields.get("VmRSS", 0)) / 1024, int(fields.get("VmHWM", 0)) / 1024


def _tree(root: int) -> list[int]:
    """The process and its descendants (from the ppid of every process in /proc)."""
    children: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(name))
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo.extend(children.get(pid, []))
    return out


def measure(cmd: list[str], log: Path) -> Peak:
    """Run `cmd`, sampling its process tree until it exits."""
    t0 = time.perf_counter()
    stages: list[str] = []
    with open(log, "w") as err, open(log) as seen:
        proc = subprocess.Popen(cmd, stdout=err, stderr=subprocess.STDOUT)
        hwm: dict[int, float] = {}
        tree = 0.0
        while proc.poll() is None:
            total = 0.0
            for pid in _tree(proc.pid):
                rss, peak = _status(pid)
                hwm[pid] = max(hwm.get(pid, 0.0), peak)
                total += rss
            tree = max(tree, total)
            parent = _status(proc.pid)
            stages.extend(f"{time.perf_counter() - t0:7.1f} s  parent {parent[0]:4.0f} MB "
                          f"(peak {parent[1]:4.0f})  {line.rstrip()}"
                          for line in seen.readlines() if "units," not in line)
            time.sleep(0.1)
    wall = time.perf_counter() - t0
    return Peak(wall, hwm.get(proc.pid, 0.0), max(hwm.values(), default=0.0), tree,
                proc.returncode, stages)


def sbc() -> str:
    return str(Path(sys.executable).with_name("sbc"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=int, nargs="+", default=[8, 100, 1000])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--executor", choices=("local", "dask"), default="local")
    ap.add_argument("--keep", type=Path, default=None)
    ap.add_argument("--stages", action="store_true",
                    help="also print the parent's resident set at each stage line")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="sbc-mem-") as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        floor_import = measure([sys.executable, "-c", "import sbc_cli.sim.sweep"],
                               root / "import.log")
        floor_sweep = measure([sbc(), "simulate", "--sets", "1", "--keep-steps", "none",
                               "--jobs", str(args.jobs), "--force", "--out",
                               str(root / "floor-sweep")], root / "floor-sweep.log")
        print(f"floor: import sbc_cli.sim.sweep: {floor_import.parent_mb:.0f} MB; bare sweep "
              f"of 1 set (--jobs {args.jobs}): parent {floor_sweep.parent_mb:.0f} MB, "
              f"{floor_sweep.wall_s:.1f} s")
        first: Peak | None = None
        for sets in args.sets:
            out = root / f"sets{sets}"
            if args.executor == "dask":
                cmd = [sys.executable, "-c", DASK, str(out), str(sets), str(args.jobs)]
            else:
                cmd = [sbc(), "reproduce", "--sets", str(sets), "--keep-steps", "none",
                       "--jobs", str(args.jobs), "--force", "--out", str(out)]
            p = measure(cmd, root / f"sets{sets}.log")
            first = first or p
            print(f"reproduce --sets {sets:5d} ({args.executor}): {p.wall_s:7.1f} s, exit "
                  f"{p.code}; parent peak {p.parent_mb:6.0f} MB (goal <= {GOAL_MB:.0f}: "
                  f"{'met' if p.parent_mb <= GOAL_MB else 'missed'}; "
                  f"{p.parent_mb / floor_import.parent_mb:.2f}x the import floor, "
                  f"{p.parent_mb / floor_sweep.parent_mb:.2f}x the 1-set sweep, "
                  f"{p.parent_mb / first.parent_mb:.2f}x the first row); largest process "
                  f"{p.process_mb:.0f} MB; whole tree {p.tree_mb:.0f} MB", flush=True)
            if args.stages:
                print("\n".join(f"    {line}" for line in p.stages), flush=True)


if __name__ == "__main__":
    main()
