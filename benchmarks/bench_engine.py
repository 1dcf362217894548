"""Benchmark: CPU per approach-step of each engine against its floor, measured in this run.

Floors (docs/engine.md):
  - the PyBullet engine's: one bare `calculateInverseKinematics` call for the MICO's
    tool tip with the scene's solver settings (no engine that calls it can step faster);
  - the batched engine's: the vectorised model arithmetic of one step (SS1-SS3 inputs,
    CIIU6-7, CAU12, the policy, FSA2 blending) on arrays of a batch's size, per row.
Then, for each engine, `run_units` on `--sets` sets of one condition (three policies,
six bolts each; the units share one lockstep batch as the sweep's chunks do):
  (a) the whole unit: engine and MCAP logs, CPU per approach-step;
  (b) the engine alone (no step records kept or written).
Prints each as a ratio to the IK floor and to the arithmetic floor, the log bytes per
approach, and the goals of the issue beside them. The machine is shared, so every
figure is the best of `--repeat` runs (CPU time of this process).

    .venv/bin/python benchmarks/bench_engine.py [--sets 12] [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable

import numpy as np
import pybullet as pb

from sbc_cli.config import config_from_dict
from sbc_cli.model.arbitration import blend, conf_au, conf_in
from sbc_cli.model.policies import Estimates, bell, resolve_policy
from sbc_cli.sim.design import STREAM_SET, Condition, draw_set, stream
from sbc_cli.sim.engine import ApproachSpec, Engine
from sbc_cli.sim.inputs import human_inputs, robot_inputs
from sbc_cli.sim.unit import WorkUnit, kinematics_for, run_units, scene_for

CAL = {"reading": "distance", "sigma_n": [0.0, 0.05, 0.08, 0.09, 0.11, 0.12],
       "sigma_a": [0.0, 0.02, 0.04, 0.06, 0.08, 0.10], "sets": 10}
COND = Condition(2, 2)
POLICIES = ("positive", "negative", "bell")


def cpu_best(fn: Callable[[], object], repeat: int) -> float:
    """Least CPU time of `repeat` calls (process time: not inflated by other users' load)."""
    out = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        out.append(time.process_time() - t)
    return min(out)


def ik_floor(repeat: int) -> float:
    cfg = config_from_dict({})
    scene = scene_for(cfg)
    scene.reset_home()
    q, quat = scene.joint_positions().tolist(), scene.tool_quaternion.tolist()
    target, kwargs, n = scene.bolts[0].tolist(), dict(scene._ik_kwargs), 2000

    def calls() -> None:
        for _ in range(n):
            pb.calculateInverseKinematics(scene.robot, scene.tip_link, target, quat,
                                          currentPositions=q, **kwargs)

    return cpu_best(calls, repeat) / n


def arithmetic_floor(batch: int, repeat: int) -> float:
    """The model's arithmetic of one step on `batch` rows, per row."""
    cfg = config_from_dict({})
    rng = np.random.default_rng(0)
    tip, true = rng.uniform(-0.3, 0.3, (batch, 3)), rng.uniform(-0.3, 0.3, (batch, 3))
    nominal, hint = true + 0.02, rng.normal(size=(batch, 3))
    Theta = np.full(batch, 0.3)
    sn, sa = np.full(batch, 0.05), np.full(batch, 0.04)
    m, n = cfg.model, 200

    def steps() -> None:
        for _ in range(n):
            x = human_inputs(tip, true, Theta, m.D, cfg.human.speed, hint)
            y = robot_inputs(tip, nominal, cfg.human.speed, cfg.trial.rate_hz)
            d = np.sqrt(((tip - nominal) ** 2).sum(axis=1))
            conf_in(d, sn, m.D, m.E)
            conf_au(d, sa, m.D, m.gamma)
            alpha = bell(d, Estimates(0.05, 0.04), m)
            blend(x, y, alpha)

    return cpu_best(steps, repeat) / n / batch


def units(config, out: str, sets: int) -> list[WorkUnit]:
    return [WorkUnit(COND, s, POLICIES, config.to_json(), 0, out, CAL, False, "injected")
            for s in range(sets)]


def engine_alone(config, sets: int) -> tuple[Callable[[], object], Callable[[], int]]:
    scene = scene_for(config)
    bolts = np.asarray(scene.bolts)
    est = Estimates(CAL["sigma_n"][COND.intent_level], CAL["sigma_a"][COND.autonomy_level])
    specs = []
    for s in range(sets):
        draw = draw_set(stream(0, STREAM_SET, COND.intent_level, COND.autonomy_level, s),
                        config, bolts, COND.tau(config), COND.offset(config))
        specs += [ApproachSpec(p, resolve_policy(n), est, n) for n in POLICIES
                  for p in draw.plans]
    result: list[int] = [0]

    def run() -> None:
        outs = Engine(config, specs, kinematics_for(config, len(specs))).run()
        result[0] = sum(o.n_steps for o in outs)

    return run, lambda: result[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=int, default=12)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    ik = ik_floor(args.repeat)
    batch = args.sets * 18
    arith = arithmetic_floor(batch, args.repeat)
    print(f"floor: bare PyBullet IK call                 {ik * 1e6:8.2f} us")
    print(f"floor: model arithmetic per row (batch {batch:4d}) {arith * 1e6:8.2f} us")
    rows = {}
    for name in ("pybullet", "numpy"):
        config = config_from_dict({"engine": {"kinematics": name}})
        with tempfile.TemporaryDirectory(prefix="sbc-bench-") as tmp:
            us = units(config, tmp, args.sets)
            recs: list = []
            full = cpu_best(lambda us=us, recs=recs: recs.__setitem__(slice(None),
                                                                       run_units(us)),
                            args.repeat)
            steps = sum(r.n_steps for r in recs)
            size = sum(r.size for r in recs) / sum(len(r.outcomes) for r in recs)
        run, count = engine_alone(config, args.sets)
        alone = cpu_best(run, args.repeat)
        rows[name] = (full / steps, alone / count(), size)
        print(f"{name:8s} unit+logs {full / steps * 1e6:7.2f} us/step = {full / steps / ik:5.2f} IK"
              f" = {full / steps / arith:6.1f} x arithmetic | engine alone "
              f"{alone / count() * 1e6:7.2f} us/step = {alone / count() / ik:5.2f} IK = "
              f"{alone / count() / arith:6.1f} x arithmetic | {size / 1024:6.1f} KiB/approach "
              f"({steps} steps)")
    print("goals: numpy engine <= 0.35 IK and <= 5.5 us (110 us / 20) per approach-step; "
          "PyBullet engine <= 1.5 IK")
    print(f"numpy vs pybullet engine (unit+logs): {rows['pybullet'][0] / rows['numpy'][0]:.2f}x "
          f"faster; engine alone {rows['pybullet'][1] / rows['numpy'][1]:.2f}x")


if __name__ == "__main__":
    main()
