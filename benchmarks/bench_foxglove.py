"""Benchmark: what the Foxglove 3D channels cost per trial, in bytes and time.

The floor is the same trial (one set, condition i1_a1, every default policy)
written without Foxglove channels, in this run; the ratio is the log with
`--foxglove` (tf tree every step, arm geometry once, targets on change)
against it. docs/teleop.md quotes the numbers.

    .venv/bin/python benchmarks/bench_foxglove.py [--repeat 2]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from sbc_cli.config import Config
from sbc_cli.sim.design import Condition
from sbc_cli.sim.sweep import simulate


def _run(out: Path, foxglove: bool) -> tuple[list[int], int, float]:
    t = time.perf_counter()
    res = simulate(out, Config(), sets=1, seed=0, conditions=[Condition(1, 1)],
                   foxglove=foxglove, force=True)
    return [r.size for r in res.trials], res.n_steps, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        best: dict[bool, tuple[list[int], int, float]] = {}
        for _ in range(args.repeat):
            for fox in (False, True):
                run = _run(Path(tmp) / str(fox), fox)
                if fox not in best or run[2] < best[fox][2]:
                    best[fox] = run
    (plain, steps, t0), (fox, _, t1) = best[False], best[True]
    print(f"trials: {len(plain)}, steps: {steps}")
    print(f"plain log   : {sum(plain) / len(plain) / 1e3:8.1f} kB per trial (floor)")
    print(f"--foxglove  : {sum(fox) / len(fox) / 1e3:8.1f} kB per trial, "
          f"ratio {sum(fox) / sum(plain):.2f}")
    print(f"sweep time  : ratio {t1 / t0:.2f} ({t0:.2f} s -> {t1:.2f} s)")


if __name__ == "__main__":
    main()
