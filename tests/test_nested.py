"""Participants in the statistics: approaches are nested in the people who made them.

For experiment data the default comparison aggregates per participant and
pairs them (Wilcoxon) when every participant saw both policies, else fits a
mixed model with a random intercept per participant (statsmodels MixedLM);
the `test` column and the output say which ran. The same trial read twice
under two mappings is caught by what the recording holds.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from scipy.stats import wilcoxon

sys.path.insert(0, str(Path(__file__).parent))
import _lab_bags as lab  # noqa: E402

from sbc_cli.cli import main  # noqa: E402
from sbc_cli.config import Config  # noqa: E402
from sbc_cli.metrics.gather import gather  # noqa: E402
from sbc_cli.stats.compare import CompareSpec  # noqa: E402
from sbc_cli.stats.experiment import experiment_analysis  # noqa: E402
from sbc_cli.stats.nested import nested_compare  # noqa: E402


def table(participants: int = 6, per: int = 5, drop: tuple[str, str] | None = None,
          seed: int = 0) -> pd.DataFrame:
    """Approaches of `participants` people x two policies x `per` approaches in one
    condition; each person has their own level (the nesting), the positive policy +0.05."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(participants):
        level = rng.normal(0.5, 0.2)
        for policy, shift in (("bell", 0.0), ("positive", 0.05)):
            if drop == (f"P{k}", policy):
                continue
            for _ in range(per):
                rows.append({"participant": f"P{k}", "condition": "C1", "policy": policy,
                             "success": True, "helpfulness": level + shift
                             + rng.normal(0, 0.01), "session_kind": "experiment"})
    return pd.DataFrame(rows)


def test_every_participant_saw_both_a_paired_test_of_their_means():
    t = table()
    res = nested_compare(t, measures=("helpfulness",))
    (row,) = res.tests.to_dict(orient="records")
    assert row["test"] == "wilcoxon" and row["n_policy"] == row["n_reference"] == 6
    means = t.groupby(["participant", "policy"])["helpfulness"].mean().unstack()
    ref = wilcoxon(means["positive"], means["bell"])
    assert row["p"] == pytest.approx(ref.pvalue) and row["statistic"] == ref.statistic
    assert row["median_policy"] == pytest.approx(float(np.median(means["positive"])))
    assert row["effect_size"] == -1.0  # every participant higher under the positive policy
    assert res.tests_used == ["wilcoxon"]


def test_a_participant_without_one_policy_a_mixed_model():
    from statsmodels.regression.mixed_linear_model import MixedLM

    t = table(drop=("P2", "positive"))
    res = nested_compare(t, measures=("helpfulness",))
    (row,) = res.tests.to_dict(orient="records")
    assert row["test"] == "mixedlm" and row["n_policy"] == 25 and row["n_reference"] == 30
    exog = np.column_stack([np.ones(len(t)), (t["policy"] == "positive").to_numpy(float)])
    fit = MixedLM(t["helpfulness"].to_numpy(), exog, t["participant"].to_numpy()).fit(reml=True)
    assert row["p"] == pytest.approx(float(fit.pvalues[1]))
    assert row["statistic"] == pytest.approx(float(fit.tvalues[1]))
    assert row["p"] < 0.01  # the within-person shift is found despite the people's levels


def test_more_approaches_per_person_are_no_more_people():
    """Every approach counted twice: the paper's Mann-Whitney over approaches finds far more
    evidence, the nested test (6 participants) exactly the same."""
    t = table(per=3)
    twice = pd.concat([t, t], ignore_index=True)
    once, doubled = experiment_analysis(t, Config()), experiment_analysis(twice, Config())

    def p(ed, which: str) -> float:
        res = getattr(ed, which).tests.set_index("measure")
        return float(res.loc["helpfulness", "p"])
    assert p(doubled, "compare") == p(once, "compare") == pytest.approx(0.03125)
    assert p(doubled, "paper_compare") < p(once, "paper_compare") / 2
    assert once.compare.tests.set_index("measure").loc["helpfulness", "test"] == "wilcoxon"
    assert once.paper_compare.tests.set_index("measure").loc["helpfulness", "test"] == \
        "mannwhitneyu"
    mw = experiment_analysis(t, Config(), spec=CompareSpec(test="mannwhitney"))
    assert mw.compare.tests.set_index("measure").loc["helpfulness", "test"] == "mannwhitneyu"


def test_one_participant_is_compared_over_approaches():
    res = nested_compare(table(participants=1), measures=("helpfulness",))
    assert res.tests["test"].tolist() == ["mannwhitneyu"]


def test_the_output_says_which_test_ran(tmp_path):
    t = table()
    t.insert(0, "source", [f"t{k // 10}.mcap" for k in range(len(t))])
    csv = tmp_path / "m.csv"
    t.to_csv(csv, index=False)
    r = CliRunner().invoke(main, ["compare", str(csv), "--measure", "helpfulness"])
    assert r.exit_code == 0, r.output
    assert "wilcoxon = Wilcoxon signed-rank of per-participant means" in r.stdout
    r = CliRunner().invoke(main, ["compare", str(csv), "--measure", "helpfulness", "--test",
                                  "mannwhitney"])
    assert r.stdout.splitlines()[1].startswith("Mann-Whitney U (two-sided)")


def test_the_same_trial_read_twice_under_two_mappings_is_caught_by_its_content(tmp_path):
    """Two folders hold the same bag, each with a session table naming another mapping
    (the second derives the command from the tip): their rows differ, the recording not."""
    bag = lab.write(tmp_path / "a" / "trial", "pose", "sqlite3")
    shutil.copytree(bag, tmp_path / "b" / "trial")
    (tmp_path / "a" / "m.toml").write_text(lab.POSE_MAPPING)
    (tmp_path / "b" / "m.toml").write_text(lab.POSE_MAPPING + '\n[derive]\ncommand = "tip"\n')
    for side in "ab":
        (tmp_path / side / "sessions.toml").write_text('[sessions]\nmapping = "m.toml"\n\n'
                                                       '[[session]]\nfile = "trial"\n')
    g = gather([tmp_path / "a", tmp_path / "b"], Config())
    assert g.table["source"].nunique() == 1 and len(g.table) == 3
    ((path, why),) = [(p, r) for p, r in g.skipped if "same recording" in r]
    assert path == tmp_path / "b" / "trial"
    assert "tip 1377 samples, 1700000000.000-1700000013.760 s, sha256 " in why
