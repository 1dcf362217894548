"""Regenerate the sample logs of this folder (see README.md here).

    .venv/bin/python sample_logs/make_samples.py
"""

from __future__ import annotations

import importlib.util
import shutil
import tempfile
from pathlib import Path

from sbc_cli.config import config_from_dict
from sbc_cli.sim.design import Condition
from sbc_cli.sim.sweep import simulate

HERE = Path(__file__).resolve().parent


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cfg = config_from_dict({"estimate": {"calibration_sets": 10}})
        res = simulate(Path(tmp) / "run", cfg, sets=1, seed=0, conditions=[Condition(2, 2)],
                       policies=("positive", "bell"))
        for trial in res.trials:
            shutil.copy(res.out / trial.path, HERE / f"sbc_i2_a2_set0_{trial.policy}.mcap")
    spec = importlib.util.spec_from_file_location("bag", HERE.parent / "tests" /
                                                  "test_ros2_mapping.py")
    assert spec is not None and spec.loader is not None
    bag = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bag)
    bag.write_bag(HERE / "phantom_session.mcap")


if __name__ == "__main__":
    main()
