"""Paired tests of a policy against the reference over shared sets (sbc_cli.stats.paired)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.stats import wilcoxon

from sbc_cli.stats.compare import holm
from sbc_cli.stats.paired import (
    min_attainable_p,
    paired_tests,
    per_set,
    tally,
    wilcoxon_method,
)


def _table(rng: np.random.Generator, shift: dict[str, float], sets: int = 12) -> pd.DataFrame:
    rows = []
    for i, a in ((0, 0), (0, 1), (1, 0)):
        for s in range(sets):
            base = rng.normal(0.6, 0.1)  # the set's shared initial condition
            for policy in ("bell", "mine"):
                for bolt in range(6):
                    f = base + shift.get(f"i{i}_a{a}", 0.0) * (policy == "mine") + \
                        rng.normal(0, 0.02)
                    ok = bool(rng.random() < 0.8)
                    rows.append(dict(intent_level=i, autonomy_level=a, set=s, policy=policy,
                                     bolt=bolt, friendliness=f, helpfulness=f / 2, success=ok,
                                     completion_time=8 + f if ok else np.nan))
    return pd.DataFrame(rows)


def test_per_set_summaries():
    rng = np.random.default_rng(0)
    t = _table(rng, {})
    s = per_set(t, "friendliness")
    one = t[(t.intent_level == 0) & (t.autonomy_level == 1) & (t.set == 3) & (t.policy == "mine")]
    got = s[(s.intent_level == 0) & (s.autonomy_level == 1) & (s.set == 3) & (s.policy == "mine")]
    assert float(got["friendliness"].iloc[0]) == pytest.approx(one["friendliness"].mean())
    ct = per_set(t, "completion_time")
    got = ct[(ct.intent_level == 0) & (ct.autonomy_level == 1) & (ct.set == 3)
             & (ct.policy == "mine")]
    assert float(got["completion_time"].iloc[0]) == pytest.approx(
        one.loc[one.success, "completion_time"].median())


def test_paired_tests_match_scipy_on_the_same_pairs():
    rng = np.random.default_rng(1)
    t = _table(rng, {"i0_a1": 0.05, "i1_a0": -0.05})
    tests = paired_tests(t, "bell", ["mine"], ["friendliness"])
    assert [x.condition for x in tests] == ["i0_a0", "i0_a1", "i1_a0"]
    s = per_set(t, "friendliness")
    ps = []
    for x in tests:
        i, a = int(x.condition[1]), int(x.condition[4])
        c = s[(s.intent_level == i) & (s.autonomy_level == a)].pivot(
            index="set", columns="policy", values="friendliness")
        method = wilcoxon_method((c["mine"] - c["bell"]).to_numpy())
        ref = wilcoxon(c["mine"], c["bell"], alternative="two-sided", method=method)
        assert x.p == pytest.approx(ref.pvalue) and x.statistic == pytest.approx(ref.statistic)
        assert x.n_pairs == 12
        ps.append(ref.pvalue)
    assert [x.p_adjusted for x in tests] == pytest.approx(list(holm(np.array(ps))))
    counts = tally(tests)[("mine", "friendliness")]
    # 12 sets of matched pairs: the 0.05 shifts are found, in their directions, after Holm
    assert counts["wins"] == ["i0_a1"] and counts["losses"] == ["i1_a0"]
    assert counts["ties"] == ["i0_a0"]


def test_pairing_finds_what_the_unpaired_test_misses():
    """A small shift under a large set-to-set spread: paired p << Mann-Whitney p."""
    from scipy.stats import mannwhitneyu

    rng = np.random.default_rng(2)
    t = _table(rng, {"i0_a0": 0.02, "i0_a1": 0.02, "i1_a0": 0.02}, sets=20)
    x = paired_tests(t, "bell", ["mine"], ["friendliness"])[0]
    s = per_set(t, "friendliness")
    c = s[(s.intent_level == 0) & (s.autonomy_level == 0)]
    mw = mannwhitneyu(c[c.policy == "mine"].friendliness, c[c.policy == "bell"].friendliness)
    assert x.p < 0.001 < mw.pvalue


def test_helpfulness_has_no_better_direction_and_zero_differences_tie():
    rng = np.random.default_rng(3)
    t = _table(rng, {"i0_a1": 0.1})
    tests = paired_tests(t, "bell", ["mine"], ["helpfulness"])
    assert tally(tests)[("mine", "helpfulness")]["wins"] == ["i0_a1"]  # "above"
    same = t.copy()
    same.loc[same.policy == "mine", "friendliness"] = same.loc[same.policy == "bell",
                                                               "friendliness"].to_numpy()
    for x in paired_tests(same, "bell", ["mine"], ["friendliness"]):
        assert x.p == 1.0 and x.direction == 0
    # 8 pairs: the exact test's 2 / 2^8 without ties; with every magnitude tied the normal
    # approximation (the method then) reaches 2 Phi(-sqrt(8)) = 0.0047, the smaller
    assert min_attainable_p(8) == pytest.approx(0.0046777, abs=1e-6)
    assert min_attainable_p(8) < 2 / 256
    assert min_attainable_p(20) == pytest.approx(2 / 2 ** 20)


def test_method_is_exact_without_ties_and_approx_with_them():
    assert wilcoxon_method(np.array([0.1, -0.2, 0.3, 0.0])) == "exact"
    assert wilcoxon_method(np.array([1 / 6, -1 / 6, 2 / 6])) == "approx"  # tied magnitudes
    assert wilcoxon_method(np.arange(1, 60, dtype=float)) == "approx"  # more than 50
