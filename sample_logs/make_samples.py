"""Regenerate the sample logs of this folder (see README.md here).

    .venv/bin/python sample_logs/make_samples.py              # everything
    .venv/bin/python sample_logs/make_samples.py experiment   # the synthetic experiment only

Deterministic: the same code and seed give the same numbers.
"""

from __future__ import annotations

import csv
import importlib.util
import shutil
import sys
import tempfile
from pathlib import Path

from sbc_cli.config import Config, config_from_dict
from sbc_cli.recordings.bag_writer import rounded, write_trial_bag
from sbc_cli.sim.design import Condition
from sbc_cli.sim.sweep import simulate
from sbc_cli.teleop.participant import ParticipantModel, plan_experiment, run_trial

HERE = Path(__file__).resolve().parent
EXPERIMENT = HERE / "experiment"
PARTICIPANTS = 4
"""Several participants, few enough to keep the sample small (~2.4 MB of bags)."""
SEED = 0


def write_sbc_trials(folder: Path = HERE) -> list[Path]:
    """The two sbc trial logs (bell and positive, condition i2_a2, set 0, seed 0)."""
    written = []
    with tempfile.TemporaryDirectory() as tmp:
        cfg = config_from_dict({"estimate": {"calibration_sets": 10}})
        res = simulate(Path(tmp) / "run", cfg, sets=1, seed=0, conditions=[Condition(2, 2)],
                       policies=("positive", "bell"))
        for trial in res.trials:
            written.append(Path(shutil.copy(res.out / trial.path,
                                            folder / f"sbc_i2_a2_set0_{trial.policy}.mcap")))
    return written


def write_sbc_samples() -> None:
    write_sbc_trials()
    spec = importlib.util.spec_from_file_location("bag", HERE.parent / "tests" /
                                                  "test_ros2_mapping.py")
    assert spec is not None and spec.loader is not None
    bag = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bag)
    bag.write_bag(HERE / "phantom_session.mcap")


def bag_name(participant: str, order: int, condition: str, policy: str) -> str:
    """Bags are named by participant, position in the run order, condition and policy."""
    return f"{participant}/{order:02d}_{condition}_{policy}.mcap"


def write_experiment(folder: Path = EXPERIMENT, participants: int = PARTICIPANTS,
                     seed: int = SEED, only: str | None = None) -> list[Path]:
    """The synthetic experiment's bags and questionnaire CSV (SYNTHETIC data).

    `only` limits it to one participant (for the test that the committed bags are
    what this code makes); then the questionnaire holds that participant's rows.
    """
    config, model = Config(), ParticipantModel()
    exp = plan_experiment(config, participants, seed)
    rows: list[list[object]] = []
    written = []
    for index, (participant, condition, policy, trial, order) in enumerate(exp.trials):
        if only is not None and participant != only:
            continue
        st = run_trial(config, exp, model, seed, index)
        path = folder / bag_name(participant, order, condition, policy)
        written.append(write_trial_bag(path, rounded(st.record), metadata={
            "synthetic": {"generator": "sample_logs/make_samples.py",
                          "model": "sbc_cli.teleop.participant.ParticipantModel",
                          "seed": str(seed), "note": "SYNTHETIC participant, not a recording"}}))
        rows.extend([participant, condition, policy, trial, s, a]
                    for s, a in sorted(st.answers.items()))
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "questionnaire.csv", "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["participant", "condition", "policy", "trial", "statement", "agreement"])
        w.writerows(rows)
    return written


def main(argv: list[str]) -> None:
    if not argv or "sbc" in argv:
        write_sbc_samples()
    if not argv or "experiment" in argv:
        for old in EXPERIMENT.glob("S*/*.mcap"):
            old.unlink()
        write_experiment()


if __name__ == "__main__":
    main(sys.argv[1:])
