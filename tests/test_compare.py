"""`compare`, `gather` and `sbc compare` on tables and logs built in tmp_path.

Statistics are checked against scipy on constructed samples and against
values worked out by hand (rank-biserial, Holm, markers at the thresholds);
the CLI through CliRunner for each format, the exit codes and --force; and
the JSON keys against the schema table of docs/compare.md.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from scipy.stats import binomtest, mannwhitneyu

from sbc_cli.cli import main
from sbc_cli.errors import ConfigError, SbcError
from sbc_cli.logs.writer import SessionLogWriter, vec
from sbc_cli.metrics.gather import gather
from sbc_cli.stats.compare import (
    SUCCESS_COLUMNS,
    TEST_COLUMNS,
    CompareError,
    compare,
    holm,
    marker,
    rank_biserial,
)

ROOT = Path(__file__).resolve().parents[1]


def make_table(n: int = 12, seed: int = 0,
               conditions: tuple[tuple[int, int], ...] = ((0, 0), (1, 2)),
               policies: tuple[str, ...] = ("bell", "positive", "negative")) -> pd.DataFrame:
    """A per-approach table with shifted policies, some failures, three participants."""
    rng = np.random.default_rng(seed)
    rows: list[dict[str, Any]] = []
    shift = {"bell": 0.0, "positive": 2.0, "negative": -0.5}
    for il, al in conditions:
        for pol in policies:
            for i in range(n):
                ok = bool(rng.random() < 0.75)
                rows.append({
                    "policy": pol, "intent_level": il, "autonomy_level": al,
                    "participant": f"p{i % 3}", "success": ok,
                    "completion_time": float(rng.normal(10 + shift.get(pol, 1.0), 1)) if ok
                    else math.nan,
                    "helpfulness": float(rng.normal(0.3 + 0.1 * shift.get(pol, 0.0), 0.1)),
                    "friendliness": float(rng.uniform(-1, 1)),
                })
    df = pd.DataFrame(rows)
    df["intent_level"] = df["intent_level"].astype("Int64")
    df["autonomy_level"] = df["autonomy_level"].astype("Int64")
    return df


def _sel(df: pd.DataFrame, **eq: Any) -> pd.DataFrame:
    mask = np.ones(len(df), dtype=bool)
    for k, v in eq.items():
        mask &= (df[k] == v).to_numpy()
    return df[mask]


# ---- the statistics ---------------------------------------------------------------------

def test_agrees_with_scipy_mannwhitneyu():
    table = make_table(n=15)
    res = compare(table)
    assert list(res.tests.columns) == ["intent_level", "autonomy_level", *TEST_COLUMNS]
    # 2 conditions x 3 measures x 2 policies
    assert len(res.tests) == 12
    assert list(res.policies) == ["positive", "negative"]
    for row in res.tests.itertuples(index=False):
        g = _sel(table, intent_level=row.intent_level, autonomy_level=row.autonomy_level)
        x = _sel(g, policy=row.policy)
        y = _sel(g, policy="bell")
        if row.measure == "completion_time":
            x, y = x[x["success"]], y[y["success"]]
        xv = x[row.measure].dropna().to_numpy()
        yv = y[row.measure].dropna().to_numpy()
        ref = mannwhitneyu(xv, yv, alternative="two-sided")
        assert (row.n_policy, row.n_reference) == (len(xv), len(yv))
        assert ref.statistic == row.U
        assert row.p == ref.pvalue
        assert row.p_adjusted == row.p
        assert row.median_policy == np.median(xv)
        assert row.median_reference == np.median(yv)
        assert row.effect_size == pytest.approx(1 - 2 * ref.statistic / (len(xv) * len(yv)))
        assert row.marker == marker(ref.pvalue, (0.001, 0.01))


def test_completion_time_uses_successes_only():
    table = pd.DataFrame({
        "policy": ["bell"] * 4 + ["positive"] * 4,
        "success": [True, True, False, True, True, False, False, True],
        # a failure carrying a time must still be left out
        "completion_time": [1.0, 2.0, 99.0, 3.0, 4.0, 98.0, math.nan, 5.0],
        "helpfulness": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8],
    })
    res = compare(table, measures=("completion_time", "helpfulness"), group_by=())
    ct = res.tests.iloc[0]
    assert (ct["n_policy"], ct["n_reference"]) == (2, 3)
    ref = mannwhitneyu([4.0, 5.0], [1.0, 2.0, 3.0], alternative="two-sided")
    assert (ct["U"], ct["p"]) == (ref.statistic, ref.pvalue)
    h = res.tests.iloc[1]
    assert (h["n_policy"], h["n_reference"]) == (4, 4)


def test_rank_biserial_by_hand():
    # policy (1, 4) vs reference (2, 3): pairs where the policy is larger:
    # 1>2 no, 1>3 no, 4>2 yes, 4>3 yes -> U = 2; r = 1 - 2*2/4 = 0
    table = pd.DataFrame({"policy": ["positive", "positive", "bell", "bell"],
                          "helpfulness": [1.0, 4.0, 2.0, 3.0]})
    row = compare(table, measures=("helpfulness",), group_by=()).tests.iloc[0]
    assert (row["U"], row["effect_size"]) == (2.0, 0.0)
    # policy (1, 2) vs reference (3, 4, 5): the policy is never larger -> U = 0, r = +1
    # (positive r: the policy's values are smaller)
    table = pd.DataFrame({"policy": ["positive"] * 2 + ["bell"] * 3,
                          "helpfulness": [1.0, 2.0, 3.0, 4.0, 5.0]})
    row = compare(table, measures=("helpfulness",), group_by=()).tests.iloc[0]
    assert (row["U"], row["effect_size"]) == (0.0, 1.0)
    # one tie counts one half: policy (2,) vs reference (2, 1): U = 0.5 + 1 = 1.5, r = -0.5
    table = pd.DataFrame({"policy": ["positive", "bell", "bell"], "helpfulness": [2.0, 2.0, 1.0]})
    row = compare(table, measures=("helpfulness",), group_by=()).tests.iloc[0]
    assert (row["U"], row["effect_size"]) == (1.5, -0.5)
    assert rank_biserial(6.0, 2, 3) == -1.0


def test_holm_by_hand():
    # sorted: 0.01*4 = 0.04, 0.02*3 = 0.06, 0.03*2 = 0.06, 0.04*1 = 0.04 -> running max
    p = [0.03, 0.01, 0.04, 0.02]
    assert holm(p).tolist() == pytest.approx([0.06, 0.04, 0.06, 0.06])
    # NaN kept out of m: 0.4*2 = 0.8, then max(0.8, 0.5*1) = 0.8
    out = holm([0.5, math.nan, 0.4])
    assert out[0] == pytest.approx(0.8) and math.isnan(out[1]) and out[2] == pytest.approx(0.8)
    # capped at 1: 0.6*2 = 1.2 -> 1, then max(1, 0.7) = 1
    assert holm([0.7, 0.6]).tolist() == [1.0, 1.0]
    assert holm([]).size == 0


def test_holm_across_the_whole_table():
    table = make_table(n=15)
    plain = compare(table)
    adj = compare(table, correction="holm")
    assert adj.correction == "holm"
    assert adj.tests["p"].tolist() == plain.tests["p"].tolist()
    assert adj.tests["p_adjusted"].tolist() == pytest.approx(holm(plain.tests["p"]).tolist())
    assert (adj.tests["p_adjusted"] >= adj.tests["p"]).all()
    assert adj.tests["marker"].tolist() == [marker(p, (0.001, 0.01))
                                            for p in adj.tests["p_adjusted"]]


def test_markers_at_the_thresholds():
    t = (0.001, 0.01)
    assert marker(0.0009999, t) == "dot"
    assert marker(0.001, t) == "circle"  # strictly below p1 for a dot
    assert marker(0.0099999, t) == "circle"
    assert marker(0.01, t) == "cross"
    assert marker(0.5, t) == "cross"
    assert marker(math.nan, t) == "none"
    assert marker(0.02, (0.01, 0.05)) == "circle"


def test_thresholds_reach_the_markers():
    table = make_table(n=15)
    p = compare(table).tests["p"]
    exp = compare(table, thresholds=(0.01, 0.05)).tests["marker"]
    assert exp.tolist() == [marker(v, (0.01, 0.05)) for v in p]


def test_success_ci_against_binomtest():
    table = make_table(n=13)
    res = compare(table)
    assert list(res.success.columns) == ["intent_level", "autonomy_level", *SUCCESS_COLUMNS]
    assert len(res.success) == 6
    for row in res.success.itertuples(index=False):
        g = _sel(table, intent_level=row.intent_level, autonomy_level=row.autonomy_level,
                 policy=row.policy)
        k = int(g["success"].sum())
        ci = binomtest(k, len(g)).proportion_ci(confidence_level=0.95, method="wilson")
        assert (row.n, row.successes) == (len(g), k)
        assert row.rate == k / len(g)
        assert (row.ci_low, row.ci_high) == (ci.low, ci.high)
    assert res.success["policy"].tolist()[:3] == ["positive", "negative", "bell"]


def test_group_by_an_arbitrary_column():
    table = make_table(n=12)
    res = compare(table, group_by=("participant",), measures=("helpfulness",))
    assert list(res.tests.columns) == ["participant", *TEST_COLUMNS]
    assert sorted(set(res.tests["participant"])) == ["p0", "p1", "p2"]
    t = res.tests
    row = t[(t["participant"] == "p1") & (t["policy"] == "negative")].iloc[0]
    g = table[table["participant"] == "p1"]
    ref = mannwhitneyu(g.loc[g["policy"] == "negative", "helpfulness"],
                       g.loc[g["policy"] == "bell", "helpfulness"], alternative="two-sided")
    assert (row["U"], row["p"]) == (ref.statistic, ref.pvalue)
    assert set(res.success["participant"]) == {"p0", "p1", "p2"}
    # no grouping at all: one group
    whole = compare(table, group_by=())
    assert list(whole.tests.columns) == list(TEST_COLUMNS) and len(whole.tests) == 6


def test_missing_reference_in_a_group_and_absent_policy():
    table = make_table(n=10)
    table = table[~((table["intent_level"] == 1) & (table["policy"] == "bell"))]
    table = table[~((table["intent_level"] == 0) & (table["policy"] == "negative"))]
    res = compare(table)
    assert set(res.tests["intent_level"]) == {0}
    assert any("intent_level=1, autonomy_level=2" in w and "'bell'" in w for w in res.warnings)
    neg = res.tests[res.tests["policy"] == "negative"]
    assert len(neg) == 3 and (neg["marker"] == "none").all()
    assert (neg["n_policy"] == 0).all() and neg["p"].isna().all() and neg["U"].isna().all()
    # success rates are still given for the group without the reference
    assert set(res.success.loc[res.success["intent_level"] == 1, "policy"]) == \
        {"positive", "negative"}


def test_reference_absent_everywhere_is_a_warning():
    res = compare(make_table(policies=("positive", "negative")))
    assert len(res.tests) == 0 and list(res.tests.columns)[-3] == "marker"
    assert any("not in the table" in w for w in res.warnings)
    assert len(res.success) == 4
    json.dumps(res.to_json(), allow_nan=False)


def test_empty_sample_gives_none():
    table = pd.DataFrame({"policy": ["bell", "bell", "positive"],
                          "success": [True, True, False],
                          "completion_time": [1.0, 2.0, math.nan],
                          "helpfulness": [0.1, 0.2, 0.3], "friendliness": [0.1, 0.2, 0.3]})
    res = compare(table, group_by=())
    ct = res.tests[res.tests["measure"] == "completion_time"].iloc[0]
    assert ct["marker"] == "none" and (ct["n_policy"], ct["n_reference"]) == (0, 2)
    assert math.isnan(ct["median_policy"]) and ct["median_reference"] == 1.5
    doc = res.to_json()
    assert doc["tests"][0]["U"] is None and doc["tests"][0]["group"] == {}


def test_other_reference_and_plugin_policies():
    table = make_table(policies=("bell", "positive", "mine"))
    res = compare(table, reference="positive", measures=("helpfulness",))
    assert list(res.policies) == ["bell", "mine"]
    assert set(res.tests["reference"]) == {"positive"}


@pytest.mark.parametrize("kwargs, match", [
    ({"group_by": ("nope",)}, "unknown group-by column"),
    ({"measures": ("nope",)}, "unknown measure column"),
    ({"group_by": ("policy",)}, "cannot group by"),
    ({"group_by": ("helpfulness",)}, "cannot group by"),
    ({"measures": ("participant",)}, "not numeric"),
    ({"thresholds": (0.05, 0.01)}, "thresholds"),
    ({"thresholds": (0.0, 0.01)}, "thresholds"),
    ({"correction": "bonferroni"}, "correction"),
    ({"measures": ()}, "no measure"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(CompareError, match=match) as e:
        compare(make_table(n=3), **kwargs)
    assert isinstance(e.value, SbcError) and isinstance(e.value, ConfigError)


def test_compare_does_not_modify_the_table():
    table = make_table(n=5)
    before = table.copy()
    compare(table, correction="holm")
    pd.testing.assert_frame_equal(table, before)


# ---- inputs --------------------------------------------------------------------------------

def test_load_tables_csv_parquet_json(tmp_path):
    table = make_table(n=4)
    table.to_csv(tmp_path / "a.csv", index=False)
    table.to_parquet(tmp_path / "b.parquet", index=False)
    (tmp_path / "c.json").write_text(table.to_json(orient="records"), encoding="utf-8")
    for name in ("a.csv", "b.parquet", "c.json"):
        loaded = gather([tmp_path / name])
        got = loaded.table
        assert len(got) == len(table) and loaded.skipped == []
        assert got["completion_time"].dtype == float  # not parsed as a date from JSON
        res = compare(got)
        pd.testing.assert_series_equal(res.tests["p"], compare(table).tests["p"])
    # the same file twice is read once; the same trials in another file count once too
    both = gather([tmp_path / "a.csv", tmp_path / "c.json", tmp_path / "a.csv"])
    assert len(both.table) == len(table)
    assert [(p.name, "same trial" in r) for p, r in both.skipped] == [("c.json", True)]


def test_load_tables_skips_unusable_files(tmp_path):
    make_table(n=2).to_csv(tmp_path / "ok.csv", index=False)
    (tmp_path / "bad.json").write_text("{not json", encoding="utf-8")
    pd.DataFrame({"x": [1]}).to_csv(tmp_path / "steps.csv", index=False)
    (tmp_path / "notes.txt").write_text("hello", encoding="utf-8")
    (tmp_path / "empty").mkdir()
    loaded = gather([tmp_path / n for n in ("ok.csv", "bad.json", "steps.csv",
                                            "notes.txt", "empty")])
    reasons = {p.name: r for p, r in loaded.skipped}
    assert set(reasons) == {"bad.json", "steps.csv", "notes.txt", "empty"}
    assert "policy" in reasons["steps.csv"] and "extension" in reasons["notes.txt"]
    assert "no metrics table or .mcap" in reasons["empty"]
    assert len(loaded.table) == 12 and loaded.given == 5


def write_log(path: Path, policy: str, times: list[float | None]) -> Path:
    """An sbc log with one straight approach per entry; None never reaches the target."""
    meta = {"source": "test", "policy": policy, "intent_level": 1, "autonomy_level": 2,
            "set": 0, "seed": 0, "success_radius": 0.01, "config_digest": "x"}
    ns = 0
    with SessionLogWriter(path, meta) as w:
        for a, t in enumerate(times):
            true = (0.1, 0.0, 0.0)
            w.approach_event(ns, {"approach": a, "event": "start", "bolt": a, "t": 0.0,
                                  "true": vec(true), "outcome": None, "duration": None})
            n = 4 if t is None else round(t * 20) + 1
            for i in range(n):
                x = 0.1 if t is not None and i == n - 1 else 0.0  # arrives at exactly t
                rec = {"approach": a, "t": i / 20, "tip": vec((x, 0, 0)), "x": vec((1, 0, 0)),
                       "y": vec((1, 0, 0)), "m": vec((1, 0, 0)), "alpha": 0.5,
                       "conf_in": 1.0, "conf_au": 0.5, "nominal_id": a, "nominal": vec(true),
                       "true_id": a, "true": vec(true)}
                w.step(ns, rec)
                ns += 50_000_000
            w.approach_event(ns - 50_000_000, {"approach": a, "event": "end", "bolt": a,
                                               "t": (n - 1) / 20, "true": vec(true),
                                               "outcome": "stuck" if t is None else "success",
                                               "duration": (n - 1) / 20})
    return path


def test_logs_are_measured_on_the_way(tmp_path):
    runs = tmp_path / "run"
    runs.mkdir()
    write_log(runs / "bell.mcap", "bell", [0.5, 0.6, None])
    write_log(runs / "positive.mcap", "positive", [1.0, 1.5])
    res = compare(gather([runs]).table, measures=("completion_time",))
    row = res.tests.iloc[0]
    assert (row["intent_level"], row["autonomy_level"], row["policy"]) == (1, 2, "positive")
    assert (row["n_policy"], row["n_reference"]) == (2, 2)
    assert (row["median_policy"], row["median_reference"]) == \
        pytest.approx((1.25, 0.55))
    assert row["U"] == 4.0 and row["effect_size"] == -1.0
    bell = res.success[res.success["policy"] == "bell"].iloc[0]
    assert (bell["n"], bell["successes"]) == (3, 2)


# ---- the CLI --------------------------------------------------------------------------------

def run(*args: str):
    return CliRunner().invoke(main, ["compare", *args])


@pytest.fixture
def table_csv(tmp_path) -> Path:
    p = tmp_path / "metrics.csv"
    make_table(n=12).to_csv(p, index=False)
    return p


def test_cli_text(table_csv):
    r = run(str(table_csv))
    assert r.exit_code == 0, r.output
    assert "Mann-Whitney" in r.stdout and "Success rate with Wilson 95 % interval" in r.stdout
    assert "completion_time" in r.stdout and "p_adjusted" not in r.stdout
    assert "p_adjusted" in run(str(table_csv), "--holm").stdout
    whole = run(str(table_csv), "--by", "")
    assert whole.exit_code == 0, whole.output
    assert "intent_level" not in whole.stdout.splitlines()[2]


def test_cli_csv(table_csv):
    r = run(str(table_csv), "--format", "csv", "--by", "participant",
            "--measure", "helpfulness", "--measure", "friendliness")
    assert r.exit_code == 0, r.output
    from io import StringIO
    df = pd.read_csv(StringIO(r.stdout))
    assert list(df.columns) == ["participant", *TEST_COLUMNS]
    assert len(df) == 3 * 2 * 2
    lib = compare(make_table(n=12), group_by=("participant",),
                  measures=("helpfulness", "friendliness"))
    assert df["p"].tolist() == pytest.approx(lib.tests["p"].tolist(), rel=1e-12)
    s = run(str(table_csv), "--format", "csv", "--table", "success")
    assert pd.read_csv(StringIO(s.stdout)).columns.tolist() == \
        ["intent_level", "autonomy_level", *SUCCESS_COLUMNS]


def test_cli_json_and_thresholds(table_csv):
    r = run(str(table_csv), "--format", "json", "--thresholds", "exp", "--holm")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["thresholds"] == [0.01, 0.05] and doc["correction"] == "holm"
    assert doc["exit_code"] == 0 and doc["skipped_files"] == []
    assert doc["tests"][0]["group"] == {"intent_level": 0, "autonomy_level": 0}
    r = run(str(table_csv), "--format", "json", "--thresholds", "0.02,0.2")
    assert json.loads(r.stdout)["thresholds"] == [0.02, 0.2]


def test_cli_thresholds_from_config(table_csv, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[stats]\nsim_thresholds = [0.005, 0.05]\n", encoding="utf-8")
    r = run(str(table_csv), "--format", "json", "--config", str(cfg))
    assert json.loads(r.stdout)["thresholds"] == [0.005, 0.05]


@pytest.mark.parametrize("args, needle", [
    (["--by", "bogus"], "unknown group-by column(s) 'bogus'"),
    (["--measure", "nope"], "unknown measure column"),
    (["--thresholds", "0.5"], "--thresholds"),
    (["--thresholds", "0.05,0.01"], "--thresholds"),
    (["--format", "xml"], "xml"),
])
def test_cli_usage_errors_exit_2(table_csv, args, needle):
    r = run(str(table_csv), *args)
    assert r.exit_code == 2, r.output
    assert needle in r.stderr
    assert "Traceback" not in r.output


def test_cli_exit_3_when_inputs_skipped(table_csv, tmp_path):
    bad = tmp_path / "broken.mcap"
    bad.write_bytes(b"not an mcap file")
    r = run(str(table_csv), str(bad), "--format", "json")
    assert r.exit_code == 3, r.output
    assert f"skipped {bad}" in r.stderr
    doc = json.loads(r.stdout)
    assert doc["exit_code"] == 3 and doc["skipped_files"][0]["file"] == str(bad)
    assert len(doc["tests"]) == 12


def test_cli_exit_1_when_nothing_read(tmp_path):
    bad = tmp_path / "broken.csv"
    bad.write_text("a,b\n1,2\n", encoding="utf-8")
    r = run(str(bad))
    assert r.exit_code == 1, r.output
    assert "no approaches to compare" in r.stderr and r.stdout == ""


def test_cli_warnings_on_stderr(tmp_path):
    t = make_table(n=6)
    p = tmp_path / "m.csv"
    t[~((t["intent_level"] == 1) & (t["policy"] == "bell"))].to_csv(p, index=False)
    r = run(str(p))
    assert r.exit_code == 0, r.output
    assert "no 'bell' approaches" in r.stderr and "no 'bell'" not in r.stdout


def test_cli_out_and_force(table_csv, tmp_path):
    out = tmp_path / "compare.json"
    r = run(str(table_csv), "--format", "json", "--out", str(out))
    assert r.exit_code == 0, r.output
    assert r.stdout == "" and f"wrote {out}" in r.stderr
    first = json.loads(out.read_text(encoding="utf-8"))
    out.write_text("keep me", encoding="utf-8")
    r = run(str(table_csv), "--format", "json", "--out", str(out))
    assert r.exit_code == 2 and "--force" in r.stderr
    assert out.read_text(encoding="utf-8") == "keep me"
    r = run(str(table_csv), "--format", "json", "--out", str(out), "--force")
    assert r.exit_code == 0, r.output
    assert json.loads(out.read_text(encoding="utf-8")) == first
    assert not list(tmp_path.glob(".*.tmp"))
    r = run(str(table_csv), "--out", str(table_csv), "--force")
    assert r.exit_code == 2 and "inputs" in r.stderr


def test_cli_reads_logs(tmp_path):
    write_log(tmp_path / "bell.mcap", "bell", [0.5, 0.6])
    write_log(tmp_path / "positive.mcap", "positive", [1.0, 1.5])
    r = run(str(tmp_path), "--format", "json", "--measure", "completion_time")
    assert r.exit_code == 0, r.output
    row = json.loads(r.stdout)["tests"][0]
    assert (row["U"], row["n_policy"], row["n_reference"]) == (4.0, 2, 2)


def test_cli_help_has_an_example():
    r = CliRunner().invoke(main, ["compare", "--help"])
    assert r.exit_code == 0
    assert "sbc compare runs/smoke" in r.output and "Exit codes" in r.output
    assert "compare" in CliRunner().invoke(main, ["--help"]).output


# ---- the documented JSON schema ---------------------------------------------------------

def _documented_keys() -> set[str]:
    text = (ROOT / "docs" / "compare.md").read_text(encoding="utf-8")
    section = text.split("## JSON output", 1)[1].split("\n## ", 1)[0]
    return set(re.findall(r"^\| `([^`]+)` \|", section, flags=re.M))


def _keys(value: Any, prefix: str = "") -> set[str]:
    keys: set[str] = set()
    if isinstance(value, dict):
        for k, v in value.items():
            name = f"{prefix}.{k}" if prefix else k
            keys.add(name)
            if k != "group":  # its keys are the group_by columns
                keys |= _keys(v, name)
    elif isinstance(value, list):
        for item in value:
            keys |= _keys(item, f"{prefix}[]")
    return keys


def test_json_keys_match_docs(table_csv, tmp_path):
    bad = tmp_path / "broken.mcap"
    bad.write_bytes(b"junk")
    r = run(str(table_csv), str(bad), "--format", "json")
    assert r.exit_code == 3, r.output
    assert _keys(json.loads(r.stdout)) == _documented_keys()
    lib = compare(make_table(n=3)).to_json()
    assert _keys(lib) == _documented_keys() - {"data", "inputs", "skipped_files",
                                               "skipped_files[].file",
                                               "skipped_files[].reason", "exit_code"}
