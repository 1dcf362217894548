"""Throughput of `compute_metrics` against bare MCAP iteration (the floor).

Generates N sbc logs (default 50 trials x 6 approaches x 250 steps) with
`SessionLogWriter` in a temporary folder, then times, best of R runs each:

  (a) the floor: `mcap.reader.make_reader(f, validate_crcs=True).iter_messages()`
      over every file, `json.loads` of every message;
  (b) `compute_metrics` on the same files (read, segment, H/F, per-approach table);

and prints b/a. Run:

    .venv/bin/python benchmarks/bench_metrics.py [--trials 50] [--approaches 6]
        [--steps 250] [--repeat 3] [--profile]

The floor validates CRCs because the reader must; `--no-crc-floor` shows the
ratio against iteration without CRC checks too. sbc's reader iterates in
write order (`log_time_order=False`, the format's own order), so the
benchmark also prints the ratio against a floor that does the same (a'),
which is the like-for-like comparison.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np
from _timing import best
from mcap.reader import make_reader

from sbc_cli.config import Config
from sbc_cli.logs.writer import SessionLogWriter, vec
from sbc_cli.metrics.compute import compute_metrics


def generate(folder: Path, trials: int, approaches: int, steps: int, seed: int = 0) -> list[Path]:
    """Write `trials` logs shaped like the simulator's (20 Hz steps, start/end events)."""
    rng = np.random.default_rng(seed)
    bolts = rng.uniform(-0.3, 0.3, size=(approaches, 3))
    paths = []
    for k in range(trials):
        path = folder / f"i{k % 6}_a{k // 6 % 6}" / f"set{k:04d}_bell.mcap"
        meta = {"source": "bench", "policy": ("positive", "negative", "bell")[k % 3],
                "intent_level": k % 6, "autonomy_level": k // 6 % 6, "intent_tau_s": 2.0,
                "autonomy_offset_m": 0.02, "set": k, "seed": 0, "success_radius": 0.01,
                "config_digest": "0123456789ab"}
        ns = 0
        with SessionLogWriter(path, meta) as w:
            for a in range(approaches):
                true = bolts[a]
                w.approach_event(ns, {"approach": a, "event": "start", "bolt": a, "t": 0.0,
                                      "true": vec(true), "outcome": None, "duration": None})
                tip = np.zeros(3)
                for i in range(steps):
                    x, y = rng.normal(size=3) * 0.02, rng.normal(size=3) * 0.02
                    alpha = float(rng.uniform())
                    m = (1 - alpha) * x + alpha * y
                    w.step(ns, {"approach": a, "t": i / 20.0, "tip": vec(tip), "x": vec(x),
                                "y": vec(y), "m": vec(m), "alpha": alpha, "conf_in": alpha,
                                "conf_au": 1.0, "nominal_id": a, "nominal": vec(true),
                                "true_id": a, "true": vec(true)})
                    tip = tip + m / 20.0
                    ns += 50_000_000
                last = (steps - 1) / 20.0
                w.approach_event(ns - 50_000_000, {
                    "approach": a, "event": "end", "bolt": a, "t": last, "true": vec(true),
                    "outcome": "timeout", "duration": last})
        paths.append(path)
    return paths


def floor(paths: list[Path], validate_crcs: bool = True, log_time_order: bool = True) -> int:
    """Bare iteration over every message, json.loads of each; returns the count."""
    n = 0
    loads = json.loads
    for p in paths:
        with open(p, "rb") as f:
            for _schema, _channel, message in make_reader(
                    f, validate_crcs=validate_crcs).iter_messages(log_time_order=log_time_order):
                loads(message.data)
                n += 1
    return n




def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--approaches", type=int, default=6)
    ap.add_argument("--steps", type=int, default=250)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-crc-floor", action="store_true",
                    help="also time the floor without CRC validation")
    ap.add_argument("--profile", action="store_true", help="profile one compute_metrics run")
    args = ap.parse_args()
    config = Config()
    with tempfile.TemporaryDirectory(prefix="sbc-bench-") as tmp:
        folder = Path(tmp)
        t = time.perf_counter()
        paths = generate(folder, args.trials, args.approaches, args.steps)
        gen_s = time.perf_counter() - t
        n_msgs = floor(paths)
        print(f"{len(paths)} logs, {n_msgs} messages, "
              f"{sum(p.stat().st_size for p in paths) / 1e6:.1f} MB (generated in {gen_s:.1f} s)")

        a = best(lambda: floor(paths), args.repeat)
        res = compute_metrics([folder], config)
        assert len(res.approaches) == args.trials * args.approaches and not res.skipped
        b = best(lambda: compute_metrics([folder], config), args.repeat)
        print(f"(a) floor, iter_messages + json.loads (CRC on): {a:.3f} s  "
              f"{n_msgs / a / 1e3:.0f} k msg/s")
        print(f"(b) compute_metrics:                          {b:.3f} s  "
              f"{n_msgs / b / 1e3:.0f} k msg/s")
        print(f"ratio b/a = {b / a:.2f}  (aim < 1.5)")
        # sbc's reader iterates in write order (log_time_order=False); the strictest floor
        # does the same
        a1 = best(lambda: floor(paths, log_time_order=False), args.repeat)
        print(f"(a') floor in write order (log_time_order=False): {a1:.3f} s, "
              f"ratio b/a' = {b / a1:.2f}")
        if args.no_crc_floor:
            a0 = best(lambda: floor(paths, validate_crcs=False), args.repeat)
            print(f"floor without CRC checks: {a0:.3f} s, ratio b/a = {b / a0:.2f}")
        if args.profile:
            prof = cProfile.Profile()
            prof.enable()
            compute_metrics([folder], config)
            prof.disable()
            pstats.Stats(prof).sort_stats("cumulative").print_stats(20)


if __name__ == "__main__":
    main()
