"""The cost of resampling the verdicts: the share of `sbc reproduce` it adds.

Runs `reproduce` into a temporary folder (default `--quick`: all 36
conditions, 8 sets; `--sets 100` for the paper's run) with the default
resamples, and prints the stages' times from its reproduce.json: the
resampling's own seconds, the rest of the pipeline's (the floor, measured in
the same run), and the ratio resample / rest, i.e. the share of the
pipeline's time the resampling adds. `--run DIR` instead reads an existing
run folder (a reproduce run's reproduce.json) and times `check` on it with
and without the resampling, best of R runs each:

    .venv/bin/python benchmarks/bench_resample.py [--sets 8] [--jobs 2] [--resamples 100]
    .venv/bin/python benchmarks/bench_resample.py --run runs/full [--repeat 1]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from _timing import best

from sbc_cli.check import check
from sbc_cli.check.resample import RESAMPLES
from sbc_cli.pipelines.reproduce import reproduce


def _fresh(sets: int, jobs: int, resamples: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        res = reproduce(Path(tmp) / "run", sets=sets, jobs=jobs, keep_steps="none",
                        resamples=resamples)
        t = res.timings
    rest = sum(v for k, v in t.items() if k != "resample")
    print(f"reproduce, {sets} set(s), {jobs} job(s), {resamples} resamples: "
          + ", ".join(f"{k} {v:.1f} s" for k, v in t.items()))
    print(f"resample {t['resample']:.1f} s against the rest of the pipeline {rest:.1f} s: "
          f"ratio {t['resample'] / rest:.2f} (it adds {100 * t['resample'] / rest:.0f} % to "
          "sbc reproduce)")


def _existing(run: Path, jobs: int, resamples: int, repeat: int) -> None:
    summary = json.loads((run / "reproduce.json").read_text())
    recorded = sum(v for k, v in summary["timings_s"].items() if k != "resample")
    plain = best(lambda: check([run], jobs=jobs), repeat)
    with_r = best(lambda: check([run], resamples=resamples, jobs=jobs), repeat)
    added = with_r - plain
    print(f"check {run}: {plain:.1f} s; with {resamples} resamples on {jobs} job(s): "
          f"{with_r:.1f} s (ratio {with_r / plain:.1f})")
    print(f"the resampling adds {added:.1f} s, {100 * added / recorded:.0f} % of the run's "
          f"recorded sbc reproduce time without it ({recorded:.0f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--resamples", type=int, default=RESAMPLES)
    ap.add_argument("--run", type=Path, default=None)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    if args.run is not None:
        _existing(args.run, args.jobs, args.resamples, args.repeat)
    else:
        _fresh(args.sets, args.jobs, args.resamples)


if __name__ == "__main__":
    main()
