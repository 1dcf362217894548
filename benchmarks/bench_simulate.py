"""Benchmark: time per control step of the simulator against bare PyBullet IK.

The floor is one bare `calculateInverseKinematics` call for the MICO's tool
tip with the scene's own solver settings (measured in this run, on this
machine): no simulator can step faster than its IK. We then time
  (a) `MicoScene.move_tip_to` alone (IK + limits + set joints + FK),
  (b) the full control step of a sweep unit: inputs, policy, blending,
      outcome checks, `move_tip_to` and the MCAP step record,
and print each as a ratio to the floor, plus the log size per approach.

    .venv/bin/python benchmarks/bench_simulate.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb
from _timing import best

from sbc_cli.config import Config
from sbc_cli.sim.design import Condition
from sbc_cli.sim.unit import WorkUnit, run_unit, scene_for


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    cfg = Config()
    scene = scene_for(cfg)
    target = scene.bolts[0]
    n_ik = 2000
    scene.reset_home()
    q = scene.joint_positions().tolist()
    quat = scene.tool_quaternion.tolist()
    kwargs = dict(scene._ik_kwargs)

    def bare_ik() -> None:
        for _ in range(n_ik):
            pb.calculateInverseKinematics(scene.robot, scene.tip_link, target.tolist(), quat,
                                          currentPositions=q, **kwargs)

    floor = best(bare_ik, args.repeat) / n_ik

    def moves() -> None:
        scene.reset_home()
        tip = scene.home_tip
        step = (target - tip) / n_ik
        for i in range(n_ik):
            scene.move_tip_to(tip + (i + 1) * step)

    move = best(moves, args.repeat) / n_ik

    cal = {"reading": "distance", "sigma_n": [0.0, 0.05, 0.08, 0.09, 0.11, 0.12],
           "sigma_a": list(cfg.trial.autonomy_levels_m), "sets": 10}
    with tempfile.TemporaryDirectory() as tmp:
        unit = WorkUnit(Condition(2, 2), 0, ("positive", "negative", "bell"), cfg.to_json(), 0,
                        tmp, cal, False, "injected")
        records: list = []

        def sweep_unit() -> None:
            records[:] = run_unit(unit)

        elapsed = best(sweep_unit, args.repeat)
        steps = sum(r.n_steps for r in records)
        sizes = [r.size / len(r.outcomes) for r in records]
        per_step = elapsed / steps
        size_kib = float(np.mean(sizes)) / 1024
        files = list(Path(tmp).rglob("*.mcap"))
    print(f"floor: bare calculateInverseKinematics  {floor * 1e6:8.1f} us")
    print(f"move_tip_to (IK, limits, set, FK)       {move * 1e6:8.1f} us  "
          f"ratio {move / floor:5.2f}")
    print(f"full control step incl. MCAP record     {per_step * 1e6:8.1f} us  "
          f"ratio {per_step / floor:5.2f}  ({steps} steps, {len(files)} logs)")
    print(f"log size per approach                   {size_kib:8.1f} KiB "
          f"({size_kib * 1024 / (steps / (6 * len(records))):.0f} B/step)")


if __name__ == "__main__":
    main()
