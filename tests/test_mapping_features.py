"""Mapped bags beyond the worked example: partial measures, event patterns, JSON labels,
session tables, warnings for typos and implausible units, ROS 2 schema errors.

Every bag is written in tmp_path by `sbc_cli.recordings.bag_writer.write_trial_bag` from a
TrialRecord whose numbers are chosen so the expected values follow by hand.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from mcap.writer import Writer as RawWriter

from sbc_cli.cli import main
from sbc_cli.config import Config
from sbc_cli.metrics.compute import compute_metrics
from sbc_cli.recordings.bag_writer import TrialRecord, write_trial_bag
from sbc_cli.recordings.mapping import mapping_from_dict
from sbc_cli.recordings.resample import read_mapped

DT = 0.05
T_A = (0.40, 0.00, 0.10)  # bolt 3
T_B = (0.40, 0.10, 0.10)  # bolt 1
LABELS = {"participant": "S01", "condition": "LH", "policy": "bell", "trial": 2,
          "trial_order": 5, "session_kind": "experiment"}


def record(scale_tip: float = 1.0, scale_x: float = 1.0) -> TrialRecord:
    """Approach 0 reaches bolt 3 at step 5 (t = 0.25 s); approach 1 stays put (stuck)."""
    tip_a = [(x, 0.0, 0.10) for x in (0.30, 0.32, 0.34, 0.36, 0.38, 0.395)]
    tip_b = [(0.30, 0.10, 0.10)] * 6
    t = np.concatenate([np.arange(6) * DT, 1.0 + np.arange(6) * DT])
    x = np.array([(0.4, 0.0, 0.0)] * 6 + [(0.1, 0.0, 0.0)] * 6)
    y = np.array([(0.2, 0.0, 0.0)] * 6 + [(0.0, 0.2, 0.0)] * 6)
    true = np.array([T_A] * 6 + [T_B] * 6)
    return TrialRecord(t=t, tip=np.array(tip_a + tip_b) * scale_tip, x=x * scale_x, y=y,
                       alpha=np.full(12, 0.25), true=true, nominal=true + [0.0, 0.01, 0.0],
                       approaches=[(0, 5, 3, "success"), (6, 11, 1, "stuck")], labels=LABELS)


def mapping(**changes: object) -> dict:
    """The full mapping of the bag layout; `changes` replace whole tables."""
    m = {
        "mapping": {"name": "crtk lab"},
        "clock": {"topic": "/arbitration/alpha"},
        "frames": {"device": {"rpy_deg": [0.0, 0.0, 90.0]}},
        "quantities": {
            "human_input": {"topic": "/device/measured_cv", "field": "twist.linear",
                            "frame": "device", "stamp": "header.stamp"},
            "robot_input": {"topic": "/arbitration/robot_cv", "field": "twist.linear",
                            "stamp": "header.stamp"},
            "alpha": {"topic": "/arbitration/alpha", "field": "data"},
            "tip": {"topic": "/arm/measured_cp", "field": "pose.position",
                    "orientation": "pose.orientation", "tool_offset": [0.0, 0.0, 0.12],
                    "stamp": "header.stamp"},
            "true_target": {"topic": "/task/goal", "field": "point"},
            "nominal_target": {"topic": "/task/nominal_goal", "field": "point"},
        },
        "approach": {"topic": "/task/events",
                     "start_pattern": r"^approach_start bolt=(?P<bolt>\d+)",
                     "end_pattern": r"^approach_end bolt=(?P<bolt>\d+) (?P<outcome>\w+)"},
        "metadata": {k: {"topic": "/experiment/info", "field": "data", "json": k}
                     for k in LABELS},
    }
    m.update(changes)
    return m


def metrics(bag: Path, data: dict):
    res = compute_metrics([bag], Config(), mapping_from_dict(data))
    assert res.skipped == [], res.skipped
    return res


def test_full_bag_with_patterns_and_json_labels(tmp_path):
    res = metrics(write_trial_bag(tmp_path / "b.mcap", record()), mapping())
    df = res.approaches
    assert list(df["bolt"]) == [3, 1] and list(df["success"]) == [True, False]
    assert df["completion_time"][0] == pytest.approx(0.25, abs=1e-9)
    assert list(df["sim_outcome"]) == ["success", "stuck"]
    assert df["outcome_agrees"].all()
    row = df.iloc[0]
    assert (row["participant"], row["condition"], row["policy"], row["trial"],
            row["trial_order"], row["session_kind"]) == ("S01", "LH", "bell", 2, 5, "experiment")
    assert row["measures"] == "success,completion_time,helpfulness,friendliness"
    # H_t = 0.25 cos(y, v_cT): approach 0 y and v_cT along +x (0.25 each step); approach 1
    # y along +y, v_cT along +x: 0. F_t = cos(x, m) with m = 0.75 x + 0.25 y.
    assert df["helpfulness"][0] == pytest.approx(0.25) and df["helpfulness"][1] == 0.0
    m1 = np.array([0.075, 0.05, 0.0])
    assert df["friendliness"][1] == pytest.approx(m1[0] / np.linalg.norm(m1))
    assert res.warnings == []


def test_partial_bag_gets_success_and_time_only(tmp_path):
    """Device twist, tool pose, goal and events: no alpha, no robot input, no command."""
    bag = write_trial_bag(tmp_path / "p.mcap", record(),
                          roles=("tool_pose", "device_twist", "goal", "events"))
    data = mapping(clock={"topic": "/arm/measured_cp", "stamp": "header.stamp"}, metadata={})
    for q in ("robot_input", "alpha", "nominal_target"):
        del data["quantities"][q]
    res = metrics(bag, data)
    df = res.approaches
    assert list(df["success"]) == [True, False]
    assert df["completion_time"][0] == pytest.approx(0.25, abs=1e-9)
    assert df["helpfulness"].isna().all() and df["friendliness"].isna().all()
    assert (df["measures"] == "success,completion_time").all()
    note = df["measures_note"][0]
    assert "helpfulness: alpha is not in the mapping; robot_input is not in the mapping" in note
    assert "friendliness: the command is not mapped and cannot be blended" in note
    assert res.summary["partial_files"][0]["measures"] == "success,completion_time"

    data["derive"] = {"command": "tip"}  # friendliness from the tip's own motion
    df = metrics(bag, data).approaches
    assert list(df["friendliness"]) == pytest.approx([1.0, -1.0])
    assert df["helpfulness"].isna().all()


def test_outcome_and_time_from_the_events(tmp_path):
    data = mapping()
    data["approach"].update(outcome="event", time="event")
    rec = record()
    rec.approaches = [(0, 5, 3, "done"), (6, 11, 1, "success")]
    data["approach"]["success_outcomes"] = ["success", "done"]
    df = metrics(write_trial_bag(tmp_path / "e.mcap", rec), data).approaches
    assert list(df["success"]) == [True, True]  # the events say so, whatever the tip did
    # end event 1.5 ms after the last cycle's time, start at the first cycle's time
    assert list(df["completion_time"]) == pytest.approx([0.2515, 0.2515], abs=1e-9)
    assert list(df["outcome_agrees"]) == [False, False]  # recorded words are not "success"...
    data["approach"]["end_pattern"] = (r"^approach_end bolt=(?P<bolt>\d+) (?P<outcome>\w+)"
                                       r"(?: t=(?P<duration>[0-9.]+))?")
    rec.approaches = [(0, 5, 3, "success t=9.5"), (6, 11, 1, "stuck")]
    df = metrics(write_trial_bag(tmp_path / "d.mcap", rec), data).approaches
    assert df["completion_time"][0] == 9.5 and not df["success"][1]


@pytest.mark.parametrize("change, expected", [
    (lambda d: d["approach"].update(topic="/task/event"),
     "missing topic /task/event (approach events) (did you mean '/task/events'?)"),
    (lambda d: d["approach"].update(start_pattern="^aproach_start"),
     "matched the start_pattern '^aproach_start'"),
    (lambda d: d["metadata"]["participant"].update(topic="/experiment/infos"),
     "metadata participant: missing topic /experiment/infos"),
    (lambda d: d["metadata"]["participant"].update(json="particpant"),
     "the JSON has no key particpant (did you mean 'participant'?)"),
    (lambda d: d["metadata"].update(policy={"record": "exp", "key": "policy"}),
     "no metadata record 'exp'"),
])
def test_typos_warn_naming_the_setting(tmp_path, change, expected):
    data = mapping()
    change(data)
    res = metrics(write_trial_bag(tmp_path / "t.mcap", record()), data)
    assert any(expected in w for _, w in res.warnings), res.warnings


def test_typos_reach_stderr_and_json(tmp_path):
    bag = write_trial_bag(tmp_path / "t.mcap", record())
    data = mapping()
    data["approach"]["topic"] = "/task/event"
    mp = tmp_path / "m.toml"
    mp.write_text(_toml(data))
    r = CliRunner().invoke(main, ["metrics", str(bag), "--mapping", str(mp), "--out",
                                  str(tmp_path / "o.csv"), "--format", "json"])
    assert r.exit_code == 0, r.output
    assert "sbc: warning:" in r.stderr and "/task/event" in r.stderr
    doc = json.loads(r.stdout)
    assert doc["warnings"][0]["file"] == str(bag) and doc["exit_code"] == 0


@pytest.mark.parametrize("what, rec, edit, expected", [
    ("tip in mm declared as m", record(scale_tip=1000.0), None, "tip positions reach"),
    ("human input mm/s declared as m/s", record(scale_x=1000.0), None,
     "human input speeds reach"),
    ("device frame copied from another layout", record(),
     lambda d: d["quantities"]["human_input"].pop("frame"), "moves against or across"),
])
def test_implausible_units_and_frames_warn(tmp_path, what, rec, edit, expected):
    data = mapping()
    if edit is not None:
        edit(data)
    res = metrics(write_trial_bag(tmp_path / "u.mcap", rec), data)
    assert any(expected in w for _, w in res.warnings), (what, res.warnings)


def test_session_table_labels_and_names_the_mapping(tmp_path):
    folder = tmp_path / "exp"
    write_trial_bag(folder / "P1" / "trial0.mcap", record())
    write_trial_bag(folder / "P1" / "trial1.mcap", record())
    (folder / "lab.toml").write_text(_toml(mapping()))
    (folder / "sessions.toml").write_text(
        '[sessions]\nmapping = "lab.toml"\n\n'
        '[[session]]\nfile = "P1/trial0.mcap"\nparticipant = "S09"\ntrial = 7\n')
    res = compute_metrics([folder], Config())
    assert res.skipped == []
    df = res.approaches
    assert list(df["participant"]) == ["S09", "S09", "S01", "S01"]
    assert list(df["trial"]) == [7, 7, 2, 2]
    notes = [w for _, w in res.warnings]
    assert any("participant is 'S01' in the file but 'S09'" in w for w in notes)
    assert any("not listed in the session table" in w for w in notes)

    (folder / "sessions.toml").unlink()
    (folder / "sessions.csv").write_text("file,participant,condition\nP1/trial1.mcap,S10,HH\n")
    res = compute_metrics([folder], Config(), mapping_from_dict(mapping()))
    assert list(res.approaches["condition"]) == ["LH", "LH", "HH", "HH"]

    (folder / "sessions.csv").write_text("file,participnt\nP1/trial1.mcap,S10\n")
    res = compute_metrics([folder], Config(), mapping_from_dict(mapping()))
    assert len(res.skipped) == 2 and "unknown key(s): participnt" in res.skipped[0][1]


def _raw_bag(path: Path, schema_name: str, schema: bytes, topic: str,
             schema_id: int | None = None) -> Path:
    with open(path, "wb") as f:
        w = RawWriter(f)
        w.start("ros2", "test")
        sid = w.register_schema(schema_name, "ros2msg", schema)
        cid = w.register_channel(topic, "cdr", sid if schema_id is None else schema_id)
        w.add_message(cid, 0, b"\x00\x01\x00\x00" + b"\x00" * 80, 0)
        w.finish()
    return path


@pytest.mark.parametrize("name, schema, schema_id, expected", [
    ("dangling", b"float64 data\n", 99,
     "topic /arbitration/alpha: its channel refers to schema id 99, which the file does not"),
    ("empty", b"", None, "its schema 'std_msgs/msg/Float64' (id 1) is empty"),
])
def test_ros2_schema_errors_name_topic_and_schema(tmp_path, name, schema, schema_id,
                                                   expected):
    bag = _raw_bag(tmp_path / f"{name}.mcap", "std_msgs/msg/Float64", schema,
                   "/arbitration/alpha", schema_id)
    with pytest.raises(Exception, match=None) as e:
        read_mapped(bag, mapping_from_dict(mapping()))
    assert expected in str(e.value) and str(bag) in str(e.value)


def test_ros2_missing_dependency_is_named(tmp_path):
    bag = _raw_bag(tmp_path / "dep.mcap", "geometry_msgs/msg/PoseStamped",
                   b"std_msgs/Header header\ngeometry_msgs/Pose pose\n", "/arm/measured_cp")
    with pytest.raises(Exception) as e:
        read_mapped(bag, mapping_from_dict(mapping()))
    assert "schema 'geometry_msgs/msg/PoseStamped' lacks the type(s) std_msgs/Header, " \
           "geometry_msgs/Pose" in str(e.value)


def test_json_summary_at_every_exit_code(tmp_path):
    bag = write_trial_bag(tmp_path / "b.mcap", record())
    runner = CliRunner()
    r = runner.invoke(main, ["metrics", str(bag), "--out", str(tmp_path / "o.csv"),
                             "--format", "json"])
    assert r.exit_code == 1
    doc = json.loads(r.stdout)
    assert doc["exit_code"] == 1 and doc["out"] is None
    assert "not an sbc log" in doc["skipped_files"][0]["reason"]
    (tmp_path / "o.csv").write_text("x")
    r = runner.invoke(main, ["metrics", str(bag), "--out", str(tmp_path / "o.csv"),
                             "--format", "json"])
    assert r.exit_code == 2 and json.loads(r.stdout)["exit_code"] == 2
    assert "exists" in json.loads(r.stdout)["error"]


def _toml(data: dict, prefix: str = "") -> str:
    """A minimal TOML writer for the mapping dicts of these tests."""
    lines: list[str] = []
    tables: list[tuple[str, dict]] = []
    for key, v in data.items():
        if isinstance(v, dict) and not (prefix.endswith("metadata") and _inline(v)):
            tables.append((f"{prefix}.{key}" if prefix else key, v))
        else:
            lines.append(f"{key} = {_val(v)}")
    out = (f"[{prefix}]\n" if prefix and lines else "") + "".join(f"{ln}\n" for ln in lines)
    return out + "".join(_toml(v, name) for name, v in tables)


def _inline(v: dict) -> bool:
    return all(not isinstance(x, dict) for x in v.values())


def _val(v: object) -> str:
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_val(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(v) if not isinstance(v, float) or math.isfinite(v) else "nan"
