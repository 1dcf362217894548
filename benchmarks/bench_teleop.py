"""Benchmark: can a live session keep the 20 Hz control rate?

Runs one scripted trial (condition LH, three bolts) unpaced, twice: bare
(no window, no stream, no Foxglove channels: the floor, measured in this run)
and full (live window on SDL's dummy driver, Foxglove WebSocket server on a
free localhost port, Foxglove channels in the log). Prints the time per
step of each, the ratio full/floor, and the full step's share of the
control period; a share well below 1 means the paced loop keeps the rate.

    SDL_VIDEODRIVER=dummy .venv/bin/python benchmarks/bench_teleop.py
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from sbc_cli.config import config_from_dict
from sbc_cli.teleop.protocol import run_teleop
from sbc_cli.teleop.session import LiveSession


def _per_step(out: Path, full: bool) -> float:
    cfg = config_from_dict({"estimate": {"calibration_sets": 2},
                            "teleop": {"device": "scripted", "pause_s": 0.0}})
    spent: dict[str, float] = {}

    class Timed(LiveSession):
        def run_trial(self, spec, path):  # type: ignore[no-untyped-def]
            t = time.perf_counter()
            res = LiveSession.run_trial(self, spec, path)
            spent["s"] = time.perf_counter() - t
            return res

    def factory() -> LiveSession:
        return Timed(cfg, view=full, live_port=0 if full else None, foxglove_log=full,
                     realtime=False)

    res = run_teleop(out, cfg, factory, condition="LH", force=True)
    return spent["s"] / res.n_steps


def main() -> None:
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    with tempfile.TemporaryDirectory() as tmp:
        floor = _per_step(Path(tmp) / "bare.mcap", False)
        full = _per_step(Path(tmp) / "full.mcap", True)
    period = 1 / 20.0
    print(f"bare step : {1e3 * floor:6.2f} ms (floor)")
    print(f"live step : {1e3 * full:6.2f} ms, ratio {full / floor:.2f}, "
          f"{full / period:.2f} of the 50 ms control period")


if __name__ == "__main__":
    main()
