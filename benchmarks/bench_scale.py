"""Benchmarks of scale: parallel efficiency, peak memory against sets, the 100-set reproduce.

    .venv/bin/python benchmarks/bench_scale.py parallel [--sets 2]
        `simulate` of all 36 conditions with --jobs 1 and --jobs 2 (wall time, best of
        --repeat); prints the speed-up (goal >= 1.8x) and checks the logs are identical.
    .venv/bin/python benchmarks/bench_scale.py memory [--sets 1 2 4]
        peak RSS of a fresh process running `simulate` (2 conditions, --jobs 1) per
        number of sets; prints each against the smallest (goal: flat).
    .venv/bin/python benchmarks/bench_scale.py reproduce [--jobs 2]
        wall time of the whole 100-set `sbc reproduce` with full step logs (goal
        <= 60 s on 2 cores, issue 18), against the same run with --keep-steps none.

The machine is shared, so figures are noisy: repeat and read ratios.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = """
import json, resource, sys
from sbc_cli.config import config_from_dict
from sbc_cli.sim.design import Condition
from sbc_cli.sim.sweep import simulate
out, sets = sys.argv[1], int(sys.argv[2])
simulate(out, config_from_dict({}), sets=sets, seed=0,
         conditions=[Condition(2, 2), Condition(4, 4)], jobs=1)
print(json.dumps({"maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def _spin(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i
    return total


def capacity(n: int = 10_000_000) -> float:
    """The machine's parallel capacity right now: 2 x (one spin) / (two spins in parallel).

    The floor of the parallel benchmark: on a shared 2-core machine another
    user's job can leave us one core, and no sweep can beat this.
    """
    import multiprocessing as mp

    t = time.perf_counter()
    _spin(n)
    one = time.perf_counter() - t
    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_spin, [1, 1])  # start the workers first
        t = time.perf_counter()
        pool.map(_spin, [n, n])
        two = time.perf_counter() - t
    return 2 * one / two


def parallel(sets: int, repeat: int) -> None:
    from sbc_cli.config import config_from_dict
    from sbc_cli.sim.sweep import simulate

    cfg = config_from_dict({})
    walls: dict[int, float] = {}
    hashes = {}
    for jobs in (1, 2):
        best = float("inf")
        for _ in range(repeat):
            with tempfile.TemporaryDirectory(prefix="sbc-par-") as tmp:
                t = time.perf_counter()
                res = simulate(Path(tmp) / "run", cfg, sets=sets, seed=0, jobs=jobs)
                best = min(best, time.perf_counter() - t)
                hashes[jobs] = {x.path: x.sha256 for x in res.trials}
        walls[jobs] = best
        print(f"--jobs {jobs}: {best:.1f} s ({len(hashes[jobs])} logs)")
    cap = capacity()
    print(f"speed-up --jobs 2 / --jobs 1: {walls[1] / walls[2]:.2f}x (goal >= 1.8x); "
          f"logs identical: {hashes[1] == hashes[2]}")
    print(f"floor: the machine's parallel capacity now (two CPU spins): {cap:.2f}x; "
          f"the sweep reaches {walls[1] / walls[2] / cap:.2f} of it")


def memory(sets_list: list[int]) -> None:
    peaks = {}
    for sets in sets_list:
        with tempfile.TemporaryDirectory(prefix="sbc-mem-") as tmp:
            out = subprocess.run([sys.executable, "-c", CHILD, str(Path(tmp) / "run"), str(sets)],
                                 check=True, capture_output=True, text=True).stdout
        peaks[sets] = json.loads(out.strip().splitlines()[-1])["maxrss_kib"] / 1024
    base = peaks[sets_list[0]]
    for sets, mib in peaks.items():
        print(f"sets {sets:3d}: peak RSS {mib:7.1f} MiB  ratio {mib / base:.2f} (goal: flat)")


def _reproduce_once(jobs: int, keep_steps: str) -> tuple[float, dict[str, float]]:
    from sbc_cli.pipelines.reproduce import reproduce as run

    with tempfile.TemporaryDirectory(prefix="sbc-rep-") as tmp:
        t = time.perf_counter()
        res = run(Path(tmp) / "run", jobs=jobs, keep_steps=keep_steps)
        return time.perf_counter() - t, {k: round(v, 1) for k, v in res.timings.items()}


def reproduce(jobs: int) -> None:
    """The 100-set reproduce with full step logs (goal, issue 18: <= 60 s on 2 cores).

    Its floor, measured in the same run: the same reproduce with
    `--keep-steps none` (the engine, metrics, check and report without a
    step record), and the machine's parallel capacity now.
    """
    floor, floor_stages = _reproduce_once(jobs, "none")
    wall, stages = _reproduce_once(jobs, "all")
    cap = capacity()
    print(f"100-set reproduce, all steps: {wall:.1f} s wall (goal <= 60 s: "
          f"{'met' if wall <= 60 else 'missed'}); stages {stages}")
    print(f"floor: --keep-steps none {floor:.1f} s (stages {floor_stages}); "
          f"ratio {wall / floor:.2f}x; parallel capacity now {cap:.2f}x of 2")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    p = sub.add_parser("parallel")
    p.add_argument("--sets", type=int, default=2)
    p.add_argument("--repeat", type=int, default=1)
    m = sub.add_parser("memory")
    m.add_argument("--sets", type=int, nargs="+", default=[1, 2, 4])
    r = sub.add_parser("reproduce")
    r.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    if args.what == "parallel":
        parallel(args.sets, args.repeat)
    elif args.what == "memory":
        memory(args.sets)
    else:
        reproduce(args.jobs)


if __name__ == "__main__":
    main()
