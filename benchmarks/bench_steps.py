"""Benchmark: marginal CPU per approach-step of the sweep with full step logs, against the engine.

The floor is the engine's own cost, measured in this run: the same batches of
approaches through `Engine.run` with no step sink (no records kept or
written). Then, in this process, the sweep's own work on `--sets` sets of every
`--every`-th condition (three policies; units grouped into the sweep's batches
of at most 216 approaches by `chunk_units`, as a 100-set sweep groups them):
  (a) the engine alone (the floor);
  (b) `run_units` with `--keep-steps none`, the metrics computed in process
      (as `sbc reproduce` runs it): engine, metrics, tracking, the logs' events;
  (c) the same with every step record written (`--keep-steps all`);
each the least CPU time of `--repeat` runs (the modes interleaved, so a noisy
neighbour inflates all of them alike), per approach-step, and (b) and (c) as
ratios to (a). Goal (issue 18): (c) <= 2x (a).

`--parts` also prints where (c)'s time goes, part by part (CPU of the calls
of each part, from one extra run with timers around them; "rest" is the
remainder). `--whole` also runs `sbc simulate --jobs 1 --sets N` of all 36
conditions in fresh processes at two set counts, with full logs and with
`--keep-steps none`, and prints the whole process's marginal CPU per
approach-step (the difference of the two runs' CPU over the difference of
their steps: imports, scene and calibration cancel out; the manifest, the
metrics and every log stay in).

    .venv/bin/python benchmarks/bench_steps.py [--sets 12] [--every 3] [--repeat 3]
        [--parts] [--whole 1 3]

Run it against another checkout's code with PYTHONPATH=that/checkout (it uses
only what `main` had before the per-step work).
"""

from __future__ import annotations

import argparse
import collections
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sbc_cli.config import Config, config_from_dict
from sbc_cli.model.policies import resolve_policy
from sbc_cli.sim.calibration import Calibration, calibrate
from sbc_cli.sim.design import STREAM_SET, Condition, draw_set, stream
from sbc_cli.sim.engine import ApproachSpec, Engine
from sbc_cli.sim.unit import WorkUnit, chunk_units, kinematics_for, run_units, scene_for

POLICIES = ("positive", "negative", "bell")


def plan(config: Config, sets: int, every: int, out: str, keep: str
         ) -> list[list[WorkUnit]]:
    """The sweep's batches of units for `sets` sets of every `every`-th condition."""
    scene = scene_for(config)
    bolts, home = np.asarray(scene.bolts, dtype=float), np.asarray(scene.home_tip, dtype=float)
    cal = _CAL.get(0) or _CAL.setdefault(0, calibrate(config, bolts, home, 0).to_dict())
    conds = [Condition(i, a) for i in range(6) for a in range(6)][::every]
    units = [WorkUnit(c, s, POLICIES, config.to_json(), 0, out, cal, False, "injected",
                      metrics=True, keep_steps=keep) for c in conds for s in range(sets)]
    return chunk_units(units, parts=8)  # 4 x the --jobs 2 workers, as `simulate` asks


_CAL: dict[int, dict[str, Any]] = {}


def engine_batches(config: Config, chunks: list[list[WorkUnit]]) -> list[list[ApproachSpec]]:
    """The approaches of each batch, as `run_units` builds them."""
    bolts = np.asarray(scene_for(config).bolts, dtype=float)
    out = []
    for chunk in chunks:
        specs = []
        for u in chunk:
            c = u.condition
            draw = draw_set(stream(u.seed, STREAM_SET, c.intent_level, c.autonomy_level,
                                   u.set_index), config, bolts, c.tau(config), c.offset(config))
            cal = Calibration(reading=u.calibration["reading"],
                              sigma_n=tuple(u.calibration["sigma_n"]),
                              sigma_a=tuple(u.calibration["sigma_a"]), sets=u.calibration["sets"])
            est = cal.estimates(c)
            specs += [ApproachSpec(p, resolve_policy(n), est, n) for n in u.policies
                      for p in draw.plans]
        out.append(specs)
    return out


def cpu(fn: Callable[[], int]) -> tuple[float, int]:
    """CPU time of one call (process time: not inflated by other users' waiting) and its steps."""
    t = time.process_time()
    steps = fn()
    return time.process_time() - t, steps


def in_process(config: Config, sets: int, every: int, repeat: int
               ) -> dict[str, tuple[float, int]]:
    """Least CPU per mode over `repeat` interleaved rounds: {mode: (seconds, steps)}."""
    best: dict[str, tuple[float, int]] = {}
    with tempfile.TemporaryDirectory(prefix="sbc-steps-") as tmp:
        runs = {keep: plan(config, sets, every, str(Path(tmp) / keep), keep)
                for keep in ("none", "all")}
        batches = engine_batches(config, runs["all"])

        def engine() -> int:
            return sum(o.n_steps for specs in batches
                       for o in Engine(config, specs, kinematics_for(config, len(specs))).run())

        def units(keep: str) -> Callable[[], int]:
            return lambda: sum(r.n_steps for chunk in runs[keep] for r in run_units(chunk))

        run_units(runs["all"][0][:1])  # compile or load the kernels first
        modes = {"engine": engine, "none": units("none"), "all": units("all")}
        for _ in range(repeat):
            for name, fn in modes.items():
                got = cpu(fn)
                if name not in best or got[0] < best[name][0]:
                    best[name] = got
    return best


def _timed(owner: Any, name: str, part: str, spent: dict[str, float]) -> None:
    """Wrap owner.name so that its CPU time adds to spent[part] (skipped when absent)."""
    fn = owner.__dict__.get(name)
    if fn is None:
        return

    def timed(*args: Any, **kwargs: Any) -> Any:
        t = time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[part] += time.process_time() - t

    setattr(owner, name, timed)


def parts(config: Config, sets: int, every: int, keep: str = "all"
          ) -> tuple[dict[str, float], float, int]:
    """CPU of each part of a run (`keep`: its --keep-steps), the run's total and its steps.

    A part called inside another (`WRAPS`, indented) is also in that one's
    time; chunks are compressed where they close: in writing the steps, in
    an approach event, or in closing the file.
    """
    spent: dict[str, float] = collections.defaultdict(float)
    for owner, name, part in WRAPS:
        _timed(_owner(owner), name, part, spent)
    with tempfile.TemporaryDirectory(prefix="sbc-parts-") as tmp:
        chunks = plan(config, sets, every, tmp, keep)
        run_units(chunks[0][:1])
        spent.clear()
        total, steps = cpu(lambda: sum(r.n_steps for c in chunks for r in run_units(c)))
    return dict(spent), total, steps


def _owner(path: str) -> Any:
    """The module or class named "module" or "module:Class"."""
    import importlib

    module, _, cls = path.partition(":")
    got = importlib.import_module(module)
    return getattr(got, cls) if cls else got


# (owner, function, part): parts that nest are indented; a name a version lacks is skipped
_W, _E = "sbc_cli.logs.writer", "sbc_cli.sim.engine"
WRAPS = [(f"{_E}:Engine", "run", "engine (Engine.run, the step records' sink included)"),
         (f"{_E}:StepRecorder", "table", "step table (StepRecorder.table)"),
         (f"{_E}:Engine", "tracking", "tracking (Engine.tracking)"),
         ("sbc_cli.sim.unit", "_metrics_rows", "metrics in process (_metrics_rows)"),
         ("sbc_cli.metrics.compute", "session_metrics", "  of which session_metrics"),
         (f"{_W}:SessionLogWriter", "__init__", "log open (metadata, schemas)"),
         (f"{_W}:SessionLogWriter", "write_steps", "step records (write_steps)"),
         (f"{_W}:SessionLogWriter", "write_step_rows", "step records (write_steps)"),
         (f"{_W}:SessionLogWriter", "stage_steps", "step records (write_steps)"),
         (f"{_W}:SessionLogWriter", "write_staged", "step records (write_steps)"),
         (f"{_W}:SessionLogWriter", "write_approaches", "approach events and steps as a block"),
         (_W, "_step_records", "  of which record text"),
         (_W, "_step_messages", "  of which record text"),
         (_W, "_float_texts", "    of which orjson's digits"),
         (_W, "_decimal_text", "    of which orjson's digits"),
         (_W, "_append_messages", "  of which chunk append"),
         (f"{_W}:SessionLogWriter", "approach_event", "approach events (chunks they close incl.)"),
         (f"{_W}:SessionLogWriter", "close", "log close (last chunk, summary, rename)"),
         (f"{_W}:_Writer", "_Writer__finalize_chunk", "  chunks (zstd, CRC), wherever closed")]


CHILD = """
import json, resource, sys
from sbc_cli.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
u = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"cpu": u.ru_utime + u.ru_stime}))
"""


def whole(sets: tuple[int, int], keep: str) -> tuple[float, int]:
    """Marginal CPU of a whole `sbc simulate --jobs 1` process between two set counts."""
    got = []
    for n in sets:
        with tempfile.TemporaryDirectory(prefix="sbc-whole-") as tmp:
            out = Path(tmp) / "run"
            res = subprocess.run([sys.executable, "-c", CHILD, "simulate", "--sets", str(n),
                                  "--jobs", "1", "--keep-steps", keep, "--out", str(out)],
                                 check=True, capture_output=True, text=True)
            steps = sum(e["n_steps"] for e in
                        json.loads((out / "manifest.json").read_text())["written"])
            got.append((json.loads(res.stdout.strip().splitlines()[-1])["cpu"], steps))
    (c0, s0), (c1, s1) = got
    return (c1 - c0) / (s1 - s0), s1 - s0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=int, default=12)
    ap.add_argument("--every", type=int, default=3, help="every N-th of the 36 conditions")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--parts", nargs="?", const="all", choices=("all", "none"),
                    help="also time the parts of a full-log run (or of --keep-steps none)")
    ap.add_argument("--whole", type=int, nargs=2, metavar=("SETS_A", "SETS_B"))
    args = ap.parse_args()
    config = config_from_dict({})
    best = in_process(config, args.sets, args.every, args.repeat)
    us = {k: v[0] / v[1] * 1e6 for k, v in best.items()}
    floor = us["engine"]
    print(f"{best['all'][1]} approach-steps per run, best of {args.repeat} (CPU per approach-step)")
    print(f"floor: engine alone                         {floor:6.2f} us")
    print(f"run_units, --keep-steps none, metrics     {us['none']:6.2f} us  "
          f"= {us['none'] / floor:4.2f}x the engine")
    print(f"run_units, full step logs, metrics        {us['all']:6.2f} us  "
          f"= {us['all'] / floor:4.2f}x the engine (goal <= 2x)")
    print(f"the step logs' own share (all - none)     {us['all'] - us['none']:6.2f} us")
    if args.parts:
        spent, total, steps = parts(config, args.sets, args.every, args.parts)
        print(f"parts of one --keep-steps {args.parts} run ({total / steps * 1e6:.2f} us per "
              "approach-step):")
        top = 0.0
        for part in dict.fromkeys(p for _, _, p in WRAPS):
            if part in spent:
                print(f"  {part:56s} {spent[part] / steps * 1e6:6.2f} us")
                top += 0.0 if part.startswith(" ") else spent[part]
        print(f"  {'rest (file hashing and writes, the trials loop)':56s} "
              f"{(total - top) / steps * 1e6:6.2f} us")
    if args.whole:
        for keep in ("all", "none"):
            per, steps = whole(tuple(args.whole), keep)
            print(f"whole `sbc simulate --jobs 1`, --keep-steps {keep:4s}: marginal "
                  f"{per * 1e6:6.2f} us per approach-step ({steps} steps between --sets "
                  f"{args.whole[0]} and {args.whole[1]}) = {per * 1e6 / floor:4.2f}x the engine")


if __name__ == "__main__":
    main()
