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
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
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


def _cases(root: Path, mapping: Path, cases: list[hostile.Case], pythonpath: str | None
           ) -> None:
    print(f"{'case':18s} {'exit':>4s} {'wall s':>7s} {'peak MB':>8s}  line")
    for case in cases:
        run = hostile.run_sbc(_args(root, mapping, case.paths, root / f"{case.name}.csv",
                                    pythonpath is None), root,
                              address_gb=ADDRESS_GB, timeout=TIMEOUT_S, pythonpath=pythonpath)
        print(f"{case.name:18s} {run.code:4d} {run.wall:7.1f} {run.peak_mb:8.0f}  "
              f"{_line(run, case)}", flush=True)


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", choices=("issue", "test"), default="issue")
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--pythonpath", default=None)
    ap.add_argument("--batch", action="store_true")
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="sbc-hostile-"))
    try:
        valid, mapping, cases = hostile.build(root, a.scale)
        chosen = [c for c in cases if not a.only or c.name in a.only]
        _cases(root, mapping, chosen, a.pythonpath)
        if a.pythonpath is None or a.batch:
            _batch(root, valid, mapping, chosen, a.repeat, a.pythonpath)
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
