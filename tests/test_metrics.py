"""`compute_metrics` and `sbc metrics` on sbc logs written in tmp_path by code.

Expected values are worked out by hand from the steps written; the bad-input
cases check that each broken file is one stderr line naming it while the
other files are still processed (exit 3).
"""

from __future__ import annotations

import gc
import json
import math
import re
import weakref
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from click.testing import CliRunner
from mcap.reader import make_reader
from mcap.writer import Writer

from sbc_cli.cli.metrics import metrics_command
from sbc_cli.config import Config, config_from_dict
from sbc_cli.errors import LogError
from sbc_cli.logs.reader import read_session
from sbc_cli.logs.schema import APPROACH_SCHEMA, APPROACH_TOPIC, SESSION_METADATA, schema_bytes
from sbc_cli.logs.writer import SessionLogWriter, vec
from sbc_cli.metrics import compute
from sbc_cli.metrics.compute import APPROACH_COLUMNS, STEP_COLUMNS, compute_metrics

ROOT = Path(__file__).resolve().parents[1]
RATE = 20.0
DT_NS = 50_000_000

META = {"source": "sbc simulate", "policy": "bell", "intent_level": 2, "autonomy_level": 4,
        "intent_tau_s": 4.0, "autonomy_offset_m": 0.08, "set": 7, "seed": 11,
        "success_radius": 0.01, "config_digest": "abc123def456"}

# Approach 0 (bolt 0, true target (0.1, 0, 0)):
#   step 0: v_cT = +x, y = +x, alpha 0.5      -> H = 0.5;  x = m = +x        -> F = 1
#   step 1: y = +y (perpendicular), alpha .25 -> H = 0;    x = m = +y        -> F = 1
#   step 2: tip 5 mm from the target (success, t = 0.1 s); y = -x, alpha 1 -> H = -1;
#           x = +x, m = -x -> F = -1
A0 = dict(bolt=0, true=(0.1, 0, 0), outcome="success", steps=[
    # tip, x, y, m, alpha
    ((0, 0, 0), (1, 0, 0), (1, 0, 0), (1, 0, 0), 0.5),
    ((0.05, 0, 0), (0, 1, 0), (0, 1, 0), (0, 1, 0), 0.25),
    ((0.095, 0, 0), (1, 0, 0), (-1, 0, 0), (-1, 0, 0), 1.0),
])
H_A0, F_A0 = (0.5 + 0 - 1) / 3, (1 + 1 - 1) / 3

# Approach 1 (bolt 3, true target (0, 0.2, 0)), never within 1 cm:
#   step 0: y = 0 -> H = 0; x = m = 0 -> F = 1
#   step 1: y = +y along v_cT, alpha .6 -> H = .6; x = 0, m != 0 -> F = -1
#   step 2: y = +y, alpha .5 -> H = .5; x = (1,1,0), m = (.5,1,0) -> F = 1.5/(sqrt2 sqrt1.25)
#   step 3: tip 5 cm away; y = 0 -> H = 0; x = +x, m = 0 -> F = -1
A1 = dict(bolt=3, true=(0, 0.2, 0), outcome="stuck", steps=[
    ((0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), 0.0),
    ((0, 0, 0), (0, 0, 0), (0, 1, 0), (0, 0.6, 0), 0.6),
    ((0, 0.1, 0), (1, 1, 0), (0, 1, 0), (0.5, 1, 0), 0.5),
    ((0, 0.15, 0), (1, 0, 0), (0, 0, 0), (0, 0, 0), 0.3),
])
H_A1 = (0 + 0.6 + 0.5 + 0) / 4
F_A1 = (1 - 1 + 1.5 / (math.sqrt(2) * math.sqrt(1.25)) - 1) / 4


def write_log(path: Path, approaches: list[dict[str, Any]], events: bool = True,
              meta: dict[str, Any] | None = None, step_patch: Any = None) -> Path:
    """One sbc log; step_patch(approach, step, record) may alter a step record."""
    ns = 0
    with SessionLogWriter(path, META if meta is None else meta) as w:
        for a, ap in enumerate(approaches):
            true = ap["true"]
            if events:
                w.approach_event(ns, {"approach": a, "event": "start", "bolt": ap["bolt"],
                                      "t": 0.0, "true": vec(true), "outcome": None,
                                      "duration": None})
            for i, (tip, x, y, m, alpha) in enumerate(ap["steps"]):
                rec = {"approach": a, "t": i / RATE, "tip": vec(tip), "x": vec(x), "y": vec(y),
                       "m": vec(m), "alpha": alpha, "conf_in": 1.0, "conf_au": alpha,
                       "nominal_id": ap["bolt"], "nominal": vec(true), "true_id": ap["bolt"],
                       "true": vec(true)}
                if step_patch is not None:
                    step_patch(a, i, rec)
                w.step(ns, rec)
                ns += DT_NS
            if events:
                last = (len(ap["steps"]) - 1) / RATE
                w.approach_event(ns - DT_NS, {"approach": a, "event": "end", "bolt": ap["bolt"],
                                              "t": last, "true": vec(true),
                                              "outcome": ap["outcome"], "duration": last})
    return path


def test_hand_computed_approaches(tmp_path):
    log = write_log(tmp_path / "trial.mcap", [A0, A1])
    res = compute_metrics([log], Config())
    df = res.approaches
    assert list(df.columns) == list(APPROACH_COLUMNS)
    assert list(df["approach"]) == [0, 1]
    assert list(df["bolt"]) == [0, 3]
    assert list(df["n_steps"]) == [3, 4]
    assert list(df["success"]) == [True, False]
    assert df["completion_time"][0] == pytest.approx(0.1)
    assert math.isnan(df["completion_time"][1])
    assert df["helpfulness"].tolist() == pytest.approx([H_A0, H_A1], abs=1e-12)
    assert df["friendliness"].tolist() == pytest.approx([F_A0, F_A1], abs=1e-12)
    assert list(df["sim_outcome"]) == ["success", "stuck"]
    assert list(df["outcome_agrees"]) == [True, True]
    row = df.iloc[0]
    assert (row["source"], row["policy"], row["intent_level"], row["autonomy_level"],
            row["set"], row["seed"], row["config_digest"]) == \
        (str(log), "bell", 2, 4, 7, 11, "abc123def456")
    assert (row["intent_tau_s"], row["autonomy_offset_m"]) == (4.0, 0.08)
    assert row["participant"] == "" and row["derived"] == ""
    s = res.summary
    assert (s["processed"], s["approaches"], s["steps"], s["successes"]) == (1, 2, 7, 1)
    assert (s["outcomes_compared"], s["outcomes_agree"]) == (2, 2)
    assert s["mean_completion_time"] == pytest.approx(0.1)


def test_success_radius_from_metadata_then_config(tmp_path):
    # a 6 cm radius: approach 0 succeeds already at step 1 (tip 5 cm away, t = 0.05 s);
    # approach 1 at step 3 (5 cm away, t = 0.15 s), which disagrees with the recorded 'stuck'
    log = write_log(tmp_path / "wide.mcap", [A0, A1], meta={**META, "success_radius": 0.06})
    df = compute_metrics([log], Config()).approaches
    assert list(df["success"]) == [True, True]
    assert df["completion_time"].tolist() == pytest.approx([0.05, 0.15])
    assert list(df["outcome_agrees"]) == [True, False]

    meta = {k: v for k, v in META.items() if k != "success_radius"}
    log2 = write_log(tmp_path / "noradius.mcap", [A0, A1], meta=meta)
    assert list(compute_metrics([log2], Config()).approaches["success"]) == [True, False]
    wide = config_from_dict({"trial": {"success_radius": 0.06}})
    assert list(compute_metrics([log2], wide).approaches["success"]) == [True, True]


def test_zero_speed_comes_from_config(tmp_path):
    # x = 2 mm/s: a vector with the default zero speed (1 mm/s; F = -1 against m = 0),
    # a zero vector with metrics.zero_speed = 5 mm/s (F = 1, both zero)
    ap = dict(bolt=1, true=(0.1, 0, 0), outcome="timeout",
              steps=[((0, 0, 0), (2e-3, 0, 0), (0, 0, 0), (0, 0, 0), 0.5)])
    log = write_log(tmp_path / "tiny.mcap", [ap])
    assert compute_metrics([log], Config()).approaches["friendliness"][0] == -1.0
    loose = config_from_dict({"metrics": {"zero_speed": 5e-3}})
    assert compute_metrics([log], loose).approaches["friendliness"][0] == 1.0
    res = compute_metrics([log], loose)
    assert res.summary["zero_speed"] == 5e-3 and res.summary["zero_distance"] == 1e-6


def test_segmentation_without_events_uses_true_target(tmp_path):
    log = write_log(tmp_path / "noev.mcap", [A0, A1], events=False)
    df = compute_metrics([log], Config()).approaches
    assert list(df["n_steps"]) == [3, 4]
    assert df["helpfulness"].tolist() == pytest.approx([H_A0, H_A1], abs=1e-12)
    assert list(df["bolt"]) == [0, 3]          # from the steps' true_id
    assert list(df["sim_outcome"]) == ["", ""]
    assert df["outcome_agrees"].isna().all()


def test_events_separate_approaches_to_the_same_target(tmp_path):
    # two approaches to the same bolt: the events split them, the true target cannot
    twice = [A0, dict(A0, outcome="success")]
    with_ev = compute_metrics([write_log(tmp_path / "ev.mcap", twice)], Config()).approaches
    assert list(with_ev["n_steps"]) == [3, 3]
    no_ev = compute_metrics([write_log(tmp_path / "noev.mcap", twice, events=False)],
                            Config()).approaches
    assert list(no_ev["n_steps"]) == [6]
    # completion time is measured from the approach's first step
    assert with_ev["completion_time"].tolist() == pytest.approx([0.1, 0.1])


def test_reader_arrays(tmp_path):
    s = read_session(write_log(tmp_path / "t.mcap", [A0, A1]))
    assert s.n_steps == 7 and s.has_events
    assert s.segment.tolist() == [0, 0, 0, 1, 1, 1, 1]
    assert s.m[6].tolist() == [0, 0, 0] and s.tip[2].tolist() == [0.095, 0, 0]
    assert s.metadata["policy"] == "bell"
    assert [a.outcome for a in s.approaches] == ["success", "stuck"]


# ---------------------------------------------------------------- bad inputs


def _good(tmp_path: Path, name: str) -> Path:
    return write_log(tmp_path / name, [A0, A1])


def _chunk_offset(path: Path) -> int:
    with open(path, "rb") as f:
        return make_reader(f).get_summary().chunk_indexes[0].chunk_start_offset


def make_not_mcap(p: Path) -> None:
    p.write_bytes(b"trial,alpha\n0,0.5\n")


def make_truncated(p: Path) -> None:
    data = _good(p.parent, p.name).read_bytes()
    p.write_bytes(data[: len(data) // 2])


def make_crc(p: Path) -> None:
    _good(p.parent, p.name)
    off = _chunk_offset(p) + 1 + 8 + 8 + 8 + 8  # opcode, length, start, end, size -> crc
    data = bytearray(p.read_bytes())
    data[off] ^= 0xFF
    p.write_bytes(bytes(data))


def make_missing_topic(p: Path) -> None:
    with open(p, "wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata(SESSION_METADATA, {"format": "sbc-log", "format_version": "1"})
        sid = w.register_schema("sbc.ApproachEvent", "jsonschema", schema_bytes(APPROACH_SCHEMA))
        ch = w.register_channel(APPROACH_TOPIC, "json", sid)
        w.add_message(ch, 0, json.dumps({"approach": 0, "event": "start"}).encode(), 0)
        w.finish()


def make_missing_field(p: Path) -> None:
    write_log(p, [A0, A1], step_patch=lambda a, i, r: r.pop("alpha") if (a, i) == (1, 2)
              else None)


def make_nan(p: Path) -> None:
    write_log(p, [A0, A1], step_patch=lambda a, i, r: r["x"].update(y=float("nan"))
              if (a, i) == (0, 1) else None)


BAD = {
    "not_mcap": (make_not_mcap, "not an MCAP file"),
    "truncated": (make_truncated, "truncated"),
    "crc": (make_crc, "CRC"),
    "missing_topic": (make_missing_topic, "missing topic /sbc/step"),
    "missing_field": (make_missing_field, "missing field 'alpha'"),
    "nan": (make_nan, "NaN"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_one_stderr_line_others_processed(tmp_path, case):
    make, reason = BAD[case]
    logs = tmp_path / "logs"
    logs.mkdir()
    _good(logs, "a_good.mcap")
    bad = logs / "b_bad.mcap"
    make(bad)
    _good(logs, "c_good.mcap")
    out = tmp_path / "m.csv"
    r = CliRunner().invoke(metrics_command, [str(logs), "--out", str(out)])
    assert r.exit_code == 3, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"sbc: skipped {bad}: ")
    assert reason in lines[0]
    assert "Traceback" not in r.output
    df = pd.read_csv(out)
    assert sorted(set(df["source"])) == [str(logs / "a_good.mcap"), str(logs / "c_good.mcap")]
    assert len(df) == 4


def test_corrupt_compressed_bytes_skipped(tmp_path):
    # a flipped byte inside the zstd payload fails decompression or the CRC; either way skipped
    p = _good(tmp_path, "x.mcap")
    off = _chunk_offset(p) + 1 + 8 + 8 + 8 + 8 + 4 + 4 + len("zstd") + 8 + 40
    data = bytearray(p.read_bytes())
    data[off] ^= 0x55
    p.write_bytes(bytes(data))
    res = compute_metrics([p], Config())
    assert len(res.skipped) == 1 and res.approaches.empty
    assert re.search(r"CRC|corrupt|decompression", res.skipped[0][1])
    with pytest.raises(LogError, match=re.escape(str(p))):
        read_session(p)


def test_nothing_processed_exit_1(tmp_path):
    bad = tmp_path / "bad.mcap"
    make_not_mcap(bad)
    out = tmp_path / "m.csv"
    r = CliRunner().invoke(metrics_command, [str(bad), "--out", str(out)])
    assert r.exit_code == 1
    assert f"sbc: skipped {bad}: not an MCAP file" in r.stderr
    assert "no input could be processed" in r.stderr
    assert not out.exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    r = CliRunner().invoke(metrics_command, [str(empty), "--out", str(out)])
    assert r.exit_code == 1 and "no log found" in r.stderr


def test_usage_errors_exit_2(tmp_path):
    log = _good(tmp_path, "t.mcap")
    r = CliRunner().invoke(metrics_command, [str(log), "--out", str(tmp_path / "m.xlsx")])
    assert r.exit_code == 2 and "--format-out" in r.stderr
    r = CliRunner().invoke(metrics_command, [str(tmp_path / "nope.mcap"), "--out", "m.csv"])
    assert r.exit_code == 2
    r = CliRunner().invoke(metrics_command, [str(log), "--out", str(tmp_path / "a.csv"),
                                             "--steps", str(tmp_path / "a.csv")])
    assert r.exit_code == 2 and "same file" in r.stderr


def test_never_overwrites_without_force(tmp_path):
    log = _good(tmp_path, "t.mcap")
    out = tmp_path / "m.csv"
    out.write_text("precious\n")
    r = CliRunner().invoke(metrics_command, [str(log), "--out", str(out)])
    assert r.exit_code == 2 and "--force" in r.stderr
    assert out.read_text() == "precious\n"
    steps = tmp_path / "s.csv"
    steps.write_text("precious\n")
    r = CliRunner().invoke(metrics_command, [str(log), "--out", str(tmp_path / "new.csv"),
                                             "--steps", str(steps)])
    assert r.exit_code == 2 and steps.read_text() == "precious\n"
    assert not (tmp_path / "new.csv").exists()
    r = CliRunner().invoke(metrics_command, [str(log), "--out", str(out), "--force"])
    assert r.exit_code == 0, r.output
    assert len(pd.read_csv(out)) == 2
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("ext", ["csv", "parquet", "json"])
def test_output_formats_and_steps(tmp_path, ext):
    logs = tmp_path / "logs"
    write_log(logs / "x" / "t1.mcap", [A0, A1])
    write_log(logs / "t0.mcap", [A1])
    out, steps = tmp_path / f"m.{ext}", tmp_path / f"s.{ext}"
    r = CliRunner().invoke(metrics_command, [str(logs), "--out", str(out), "--steps", str(steps),
                                             "--format", "json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["approaches"] == 3 and summary["steps"] == 11 and summary["exit_code"] == 0
    read = {"csv": pd.read_csv, "parquet": pd.read_parquet,
            "json": lambda p: pd.DataFrame(json.loads(Path(p).read_text()))}[ext]
    df, st = read(out), read(steps)
    assert list(df.columns) == list(APPROACH_COLUMNS)
    assert list(st.columns) == list(STEP_COLUMNS)
    # folders are searched recursively and sorted: t0.mcap before x/t1.mcap
    assert list(df["source"]) == [str(logs / "t0.mcap")] + [str(logs / "x" / "t1.mcap")] * 2
    assert len(st) == 11
    assert st["helpfulness"].iloc[4:7].tolist() == pytest.approx([0.5, 0, -1])
    assert st["t"].iloc[4:7].tolist() == pytest.approx([0, 0.05, 0.1])


def test_format_out_overrides_extension(tmp_path):
    log = _good(tmp_path, "t.mcap")
    out = tmp_path / "table.dat"
    r = CliRunner().invoke(metrics_command, [str(log), "--out", str(out), "--format-out", "json"])
    assert r.exit_code == 0, r.output
    assert len(json.loads(out.read_text())) == 2


def test_text_summary(tmp_path):
    log = _good(tmp_path, "t.mcap")
    r = CliRunner().invoke(metrics_command, [str(log), "--out", str(tmp_path / "m.csv")])
    assert r.exit_code == 0
    assert "2 approaches, 7 steps" in r.stdout
    assert "success 1/2" in r.stdout
    assert "agrees with the recorded one on 2/2" in r.stdout


def test_streaming_holds_one_session_at_a_time(tmp_path, monkeypatch):
    for k in range(4):
        write_log(tmp_path / f"t{k}.mcap", [A0, A1])
    alive: list[weakref.ref] = []
    real = compute.load_session

    def spy(path, mapping=None, config=None):
        gc.collect()
        assert all(r() is None for r in alive), "a previous file's session is still alive"
        s = real(path, mapping, config)
        alive.append(weakref.ref(s))
        return s

    monkeypatch.setattr(compute, "load_session", spy)
    chunks: list[int] = []
    res = compute_metrics([tmp_path], Config(), step_sink=lambda df: chunks.append(len(df)))
    assert len(alive) == 4
    assert chunks == [7, 7, 7, 7]  # one per file, handed on as soon as the file is done
    assert res.steps is None
    assert len(res.approaches) == 8


def test_docs_list_the_column_set():
    text = (ROOT / "docs" / "metrics.md").read_text()
    table = re.findall(r"^\| `([a-z_]+)` \|", text.split("## Per-approach columns")[1]
                       .split("\n## ")[0], re.M)
    assert table == list(APPROACH_COLUMNS)
    steps = re.findall(r"`([a-z_]+)`", text.split("## Per-step columns")[1].split("\n## ")[0])
    assert set(STEP_COLUMNS) <= set(steps), set(STEP_COLUMNS) - set(steps)


@pytest.mark.slow
def test_recomputed_outcomes_agree_with_the_simulator(tmp_path):
    sweep = pytest.importorskip("sbc_cli.sim.sweep")
    design = pytest.importorskip("sbc_cli.sim.design")
    run = tmp_path / "smoke"
    sweep.simulate(run, Config(), sets=1, seed=0, conditions=[design.Condition(3, 4)], jobs=1)
    out = run / "metrics.csv"
    r = CliRunner().invoke(metrics_command, [str(run), "--out", str(out)])
    assert r.exit_code == 0, r.output
    df = pd.read_csv(out)
    assert len(df) == 18 and set(df["policy"]) == {"positive", "negative", "bell"}
    assert df["outcome_agrees"].all(), df[~df["outcome_agrees"]]
    assert df["sim_outcome"].isin(["success", "stuck", "timeout"]).all()


def _unindexed(path: Path, corrupt: bool) -> Path:
    from mcap.writer import IndexType

    from sbc_cli.logs.schema import STEP_SCHEMA, STEP_TOPIC
    with open(path, "wb") as f:
        w = Writer(f, use_chunking=False, index_types=IndexType.NONE, use_statistics=False,
                   use_summary_offsets=False, repeat_channels=False, repeat_schemas=False,
                   enable_data_crcs=True)
        w.start()
        w.add_metadata(SESSION_METADATA, {"format": "sbc-log", "format_version": "1"})
        ch = w.register_channel(STEP_TOPIC, "json", w.register_schema(
            "sbc.ControlStep", "jsonschema", schema_bytes(STEP_SCHEMA)))
        z, tr = vec((0, 0, 0)), vec((0.1, 0, 0))
        for i in range(3):
            rec = {"approach": 0, "t": i / RATE, "tip": z, "x": z, "y": z, "m": z,
                   "alpha": 0.1, "true_id": 0, "true": tr, "nominal": tr}
            w.add_message(ch, i, json.dumps(rec).encode(), i)
        w.finish()
    if corrupt:  # 0.1 -> 0.7 in the first message: still valid JSON, only the CRC can tell
        data = bytearray(path.read_bytes())
        data[data.find(b'"alpha": 0.1') + 11] = ord("7")
        path.write_bytes(bytes(data))
    return path


def test_unindexed_file_still_crc_checked(tmp_path):
    # without chunk indexes mcap falls back to a linear reader; CRCs must still be checked
    s = read_session(_unindexed(tmp_path / "ok.mcap", corrupt=False))
    assert s.alpha.tolist() == [0.1, 0.1, 0.1]
    with pytest.raises(LogError, match="CRC"):
        read_session(_unindexed(tmp_path / "bad.mcap", corrupt=True))


def test_help_has_an_example_and_exit_codes():
    r = CliRunner().invoke(metrics_command, ["--help"])
    assert r.exit_code == 0
    assert "sbc metrics runs/smoke --out runs/smoke/metrics.csv" in r.output
    assert "Exit codes" in r.output
