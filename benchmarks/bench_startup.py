"""Benchmark: how fast `sbc` starts, and the fixed start-up of a sweep.

    .venv/bin/python benchmarks/bench_startup.py help [--repeat 7]
        wall time and peak RSS of `sbc --help` and of `sbc CMD --help` for every
        command, each beside the floor measured in this run: a bare
        `python -c "import click"` (goal: <= 0.3 s and <= 80 MB).
    .venv/bin/python benchmarks/bench_startup.py sweep [--repeat 3]
        the fixed start-up of `sbc simulate`: CPU seconds (the process and its
        workers) of the smallest sweep (one condition, one set, whose work is a
        small part), with --jobs 1 and 2, beside the import of the sweep alone;
        then the wall time of the 2-set sweep of all 36 conditions with --jobs 1
        and 2, its speed-up against the machine's parallel capacity right now
        (bench_scale.capacity, the floor).

Each figure is the best of --repeat fresh processes (the machine is shared,
so the least disturbed run is the truest); the ratios are against the floor
of the same run. Peak RSS comes from `os.wait4`, the child's own (this
process imports no sbc module, so that its size does not count in the child's).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
HELP_GOAL_S, HELP_GOAL_MB = 0.3, 80.0


def _run(argv: list[str]) -> tuple[float, float, float]:
    """(wall s, CPU s of the child and its waited-for workers, peak RSS MB) of one run."""
    t = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    err = proc.stderr.read().decode() if proc.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(argv)} failed: {err.strip()}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def _best(argv: list[str], repeat: int) -> tuple[float, float, float]:
    runs = [_run(argv) for _ in range(repeat)]
    return min(r[0] for r in runs), min(r[1] for r in runs), min(r[2] for r in runs)


def _commands() -> list[str]:
    # Asked of a child: this process must stay small, because a child's peak RSS starts
    # from its parent's at the fork (the kernel keeps the larger of the two).
    out = subprocess.run([sys.executable, "-c", "from sbc_cli.cli import main; "
                          "print(' '.join(sorted(main.commands)))"],
                         capture_output=True, text=True, check=True).stdout
    return out.split()


def help_times(repeat: int) -> None:
    floor_s, _, floor_mb = _best([sys.executable, "-c", "import click"], repeat)
    print(f"floor: python -c 'import click'   {floor_s:6.3f} s  {floor_mb:6.1f} MB")
    worst = (0.0, 0.0)
    for name in ["", *_commands()]:
        argv = [str(BIN / "sbc"), *([name] if name else []), "--help"]
        wall, _, mb = _best(argv, repeat)
        worst = (max(worst[0], wall), max(worst[1], mb))
        label = f"sbc {name + ' ' if name else ''}--help"
        print(f"{label:<32} {wall:6.3f} s  {mb:6.1f} MB  ratio {wall / floor_s:4.2f} "
              f"time, {mb / floor_mb:4.2f} memory")
    ok = worst[0] <= HELP_GOAL_S and worst[1] <= HELP_GOAL_MB
    print(f"slowest {worst[0]:.3f} s, largest {worst[1]:.1f} MB: "
          f"{'within' if ok else 'OVER'} the goal of {HELP_GOAL_S} s and {HELP_GOAL_MB:g} MB")


def _simulate(tmp: str, jobs: int, sets: int, *levels: str) -> list[str]:
    return [str(BIN / "sbc"), "simulate", "--out", f"{tmp}/run", "--sets", str(sets),
            "--jobs", str(jobs), "--keep-steps", "none", *levels]


def sweep_startup(repeat: int) -> None:
    from bench_scale import capacity

    def best(argv_for: object, what: int = 1) -> float:
        values = []
        for _ in range(repeat):
            with tempfile.TemporaryDirectory() as tmp:
                values.append(_run(argv_for(tmp))[what])  # type: ignore[operator]
        return min(values)

    imports = best(lambda _tmp: [sys.executable, "-c", "import sbc_cli.sim.sweep"])
    print(f"import sbc_cli.sim.sweep alone          {imports:5.2f} CPU-s")
    one = ("--intent-levels", "2", "--autonomy-levels", "2")
    for jobs in (1, 2):
        cpu = best(lambda tmp, j=jobs: _simulate(tmp, j, 1, *one))
        print(f"fixed start-up, --jobs {jobs} (1 condition, 1 set: start-up and little work) "
              f"{cpu:5.2f} CPU-s")
    walls = {jobs: best(lambda tmp, j=jobs: _simulate(tmp, j, 2), what=0) for jobs in (1, 2)}
    cap = capacity()
    print(f"2-set sweep of all conditions: --jobs 1 {walls[1]:.1f} s, --jobs 2 {walls[2]:.1f} s "
          f"wall: speed-up {walls[1] / walls[2]:.2f}x; floor: the machine's parallel capacity "
          f"now {cap:.2f}x (two CPU spins), the sweep reaches {walls[1] / walls[2] / cap:.2f} "
          "of it")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("help", "sweep"))
    ap.add_argument("--repeat", type=int, default=None)
    args = ap.parse_args()
    if args.what == "help":
        help_times(args.repeat or 7)
    else:
        sweep_startup(args.repeat or 3)


if __name__ == "__main__":
    main()
