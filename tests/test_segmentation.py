"""No silent segmentation, and hints that point where the answer is (docs/mapping.md).

Every approach has a start and an end that a rule of the mapping matched, or
the file says which did not: a warning naming the approach and the rule,
the approach's row marked `incomplete` and not measured, counted in the
summary and left out of compare, report and check; a bag that falls back to
one approach says so; `--strict` makes any warning exit 3. A missing topic
lists the recording's topics, closest first; a missing field the fields
there; a `--mapping` that a session table overrules is a warning; report
and compare read bags through `--mapping` as metrics does.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parent))
import _lab_bags as lab  # noqa: E402

from sbc_cli.cli import main  # noqa: E402
from sbc_cli.config import Config  # noqa: E402
from sbc_cli.metrics.compute import compute_metrics  # noqa: E402
from sbc_cli.metrics.gather import gather  # noqa: E402
from sbc_cli.recordings.bag_writer import TrialRecord, write_trial_bag  # noqa: E402
from sbc_cli.recordings.mapping import mapping_from_dict  # noqa: E402

BOLT = (0.40, 0.0, 0.10)


def three(outcomes: tuple[str, ...] = ("success", "stuck", "timeout"),
          same_target: bool = False) -> TrialRecord:
    """Three approaches of 8 steps with 6 reset steps after each (ticks outside every
    approach): the first reaches its bolt, the others stop 3 cm short."""
    tips, trues, spans, t = [], [], [], []
    k = 0
    for a, outcome in enumerate(outcomes):
        target = np.array(BOLT) + (0 if same_target else [0.0, 0.05 * a, 0.0])
        first = k
        for j in range(8):
            reach = 1.0 if outcome == "success" else 0.7
            tips.append(target + [-0.1 * (1 - reach * j / 7), 0.0, 0.0])
            trues.append(target)
            t.append(0.05 * k)
            k += 1
        spans.append((first, k - 1, a, outcome))
        for _ in range(6):  # the arm goes back: not part of any approach
            tips.append(target + [-0.1, 0.0, 0.0])
            trues.append(target)
            t.append(0.05 * k)
            k += 1
    n = len(t)
    x = np.tile([0.1, 0.0, 0.0], (n, 1))
    return TrialRecord(t=np.array(t), tip=np.array(tips), x=x, y=x * 0.5,
                       alpha=np.full(n, 0.3), true=np.array(trues), nominal=np.array(trues),
                       approaches=spans, labels={"participant": "S01", "policy": "bell"})


def mapping(**approach: object) -> dict:
    events = {"topic": "/task/events",
              "start_pattern": r"^approach_start bolt=(?P<bolt>\d+)",
              "end_pattern": r"^approach_end bolt=(?P<bolt>\d+) (?P<outcome>\w+)"}
    events.update(approach)
    for k in [k for k, v in events.items() if v is None]:
        del events[k]
    return {
        "clock": {"topic": "/arbitration/alpha"},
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
        },
        "frames": {"device": {"rpy_deg": [0.0, 0.0, 90.0]}},
        "approach": events,
        "metadata": {"policy": "bell", "participant": "S01"},
    }


def run(bag: Path, data: dict):
    res = compute_metrics([bag], Config(), mapping_from_dict(data))
    assert res.skipped == [], res.skipped
    return res


@pytest.fixture()
def bag(tmp_path) -> Path:
    return write_trial_bag(tmp_path / "t.mcap", three())


def test_every_approach_ends_where_a_rule_matched(bag):
    res = run(bag, mapping())
    df = res.approaches
    assert list(df["n_steps"]) == [8, 8, 8]  # the reset steps belong to no approach
    assert (df["incomplete"] == "").all() and res.warnings == []
    assert res.summary["approaches_without_end"] == 0


def test_an_end_word_that_matches_nothing_marks_every_approach_incomplete(bag):
    """`end = "success"` beside a start pattern used to run each approach on to the next
    start, counting the reset phase, with no word."""
    res = run(bag, mapping(end_pattern=None, end="success"))
    df = res.approaches
    assert list(df["approach"]) == [0, 1, 2]
    assert (df["incomplete"].str.contains("no end event matched the end word 'success'")).all()
    assert df["helpfulness"].isna().all() and df["friendliness"].isna().all()
    assert df["completion_time"].isna().all() and df["success"].isna().all()
    assert (df["measures"] == "").all()
    (w,) = [w for _, w in res.warnings]
    assert "matched the end word 'success'" in w and "approach(es) 0, 1, 2 have no end" in w
    assert "approach_end bolt=0 success" in w  # what the texts really are
    assert res.summary["approaches_without_end"] == 3
    assert res.summary["approaches"] == 0 and res.summary["success_rate"] is None


def test_a_forgotten_failure_word_marks_that_approach_and_names_it(bag):
    res = run(bag, mapping(end_pattern=r"^approach_end bolt=(?P<bolt>\d+) "
                                       r"(?P<outcome>success|stuck)"))
    df = res.approaches
    assert list(df["incomplete"] == "") == [True, True, False]
    assert list(df["n_steps"][:2]) == [8, 8]
    assert np.isnan(df["helpfulness"][2]) and not np.isnan(df["helpfulness"][1])
    (w,) = [w for _, w in res.warnings]
    assert w.startswith("approach 2 (bolt 2), started at ")
    assert "end_pattern" in w and "before the recording ends" in w
    assert "'approach_end bolt=2 timeout'" in w  # the text no rule matched
    assert res.summary["approaches_without_end"] == 1
    assert res.summary["approaches"] == 2


def _toml(data: dict) -> str:
    lines: list[str] = []

    def value(v: object) -> str:
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    def table(prefix: str, d: dict) -> None:
        plain = {k: v for k, v in d.items() if not isinstance(v, dict)}
        if prefix:
            lines.append(f"[{prefix}]")
        lines.extend(f"{k} = {value(v)}" for k, v in plain.items())
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{prefix}.{k}" if prefix else k, v)
    table("", data)
    return "\n".join(lines) + "\n"


def test_gather_drops_unended_rows_and_names_them(bag):
    (bag.parent / "m.toml").write_text(_toml(mapping(end_pattern=r"^approach_end bolt=(?P<bolt>"
                                                                r"\d+) (?P<outcome>success|"
                                                                r"stuck)")))
    from sbc_cli.recordings.mapping import load_mapping

    g = gather([bag], Config(), load_mapping(bag.parent / "m.toml"))
    assert len(g.table) == 2 and list(g.table["approach"]) == [0, 1]
    assert g.unended == [(str(bag), 2, g.unended[0][2])]
    assert any("approach 2" in w for _, w in g.file_warnings)


def test_a_missing_approach_topic_falling_back_to_one_approach_says_so(tmp_path):
    bag = write_trial_bag(tmp_path / "one.mcap", three(same_target=True))
    res = run(bag, mapping(topic="/task/event"))  # mistyped
    assert len(res.approaches) == 1
    (w,) = [w for _, w in res.warnings]
    assert "missing topic /task/event (approach events) (did you mean '/task/events'?)" in w
    assert "the whole recording is measured as one approach" in w
    assert "the recording's topics, closest first: /task/events" in w


def test_an_unmatched_start_word_falling_back_to_one_approach_says_so(tmp_path):
    bag = write_trial_bag(tmp_path / "one.mcap", three(same_target=True))
    res = run(bag, mapping(start_pattern=None, start="begin"))
    assert len(res.approaches) == 1
    (w,) = [w for _, w in res.warnings]
    assert "matched the start word 'begin'" in w
    assert "the whole recording is measured as one approach" in w


def test_no_approach_table_and_a_fixed_target_is_one_approach_with_a_warning(tmp_path):
    bag = write_trial_bag(tmp_path / "one.mcap", three(same_target=True))
    data = mapping()
    del data["approach"]
    res = run(bag, data)
    assert len(res.approaches) == 1
    assert [w for _, w in res.warnings] == \
        ["no [approach] events in the mapping and the true target never moves by more "
            "than 0.001 m, so the whole recording is measured as one approach"]


@pytest.mark.parametrize("command", ["metrics", "compare", "report"])
def test_strict_makes_any_warning_exit_3_and_without_it_exit_0(tmp_path, command):
    bag = write_trial_bag(tmp_path / "t.mcap", three())
    m = tmp_path / "m.toml"
    m.write_text(_toml(mapping(end_pattern=r"^approach_end bolt=(?P<bolt>\d+) "
                                           r"(?P<outcome>success|stuck)")))
    out = {"metrics": ["--out", str(tmp_path / "m.csv")], "compare": ["--by", ""],
           "report": ["--out", str(tmp_path / "r.html")]}[command]
    runner = CliRunner()
    plain = runner.invoke(main, [command, str(bag), "--mapping", str(m), *out, "--force"])
    assert plain.exit_code == 0, plain.output
    assert "approach 2 (bolt 2)" in plain.stderr and "sbc: warning:" in plain.stderr
    strict = runner.invoke(main, [command, str(bag), "--mapping", str(m), *out, "--force",
                                  "--strict"])
    assert strict.exit_code == 3, strict.output


def test_the_summary_counts_approaches_without_an_end(tmp_path, bag):
    m = tmp_path / "m.toml"
    m.write_text(_toml(mapping(end_pattern=None, end="finish")))
    r = CliRunner().invoke(main, ["metrics", str(bag), "--mapping", str(m), "--out",
                                  str(tmp_path / "m.csv"), "--format", "json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["approaches_without_end"] == 3
    r = CliRunner().invoke(main, ["metrics", str(bag), "--mapping", str(m), "--out",
                                  str(tmp_path / "m2.csv")])
    assert "3 approach(es) whose end matched no rule" in r.stdout


# ------------------------------------------------------------------------------- hints


def test_a_missing_tip_topic_lists_the_recordings_topics_closest_first(bag):
    data = mapping()
    data["quantities"]["tip"]["topic"] = "/arm/measured_pose"
    res = compute_metrics([bag], Config(), mapping_from_dict(data))
    ((_, why),) = res.skipped
    assert "missing topic /arm/measured_pose (tip)" in why
    listing = why.split("the recording's topics, closest first: ")[1]
    assert listing.startswith("/arm/measured_cp (geometry_msgs/msg/PoseStamped), ")
    assert "/task/events (std_msgs/msg/String)" in listing


def test_a_missing_field_lists_the_fields_of_the_type(bag):
    data = mapping()
    data["quantities"]["robot_input"]["field"] = "twist.lienar"
    res = compute_metrics([bag], Config(), mapping_from_dict(data))
    ((_, why),) = res.skipped
    assert "twist has no field 'lienar' (did you mean 'linear'?); its fields: linear, " \
           "angular" in why
    assert "geometry_msgs/msg/TwistStamped" in why


def test_a_missing_field_of_a_rosbags_message_lists_its_fields(tmp_path):
    folder = lab.write(tmp_path / "b", "pose", "sqlite3")
    data = mapping()
    data["quantities"] = {
        "tip": {"topic": "/arm/flange_pose", "field": "pose.postion"},
        "true_target": {"topic": "/task/target", "field": "point"}}
    data["clock"] = {"topic": "/arbitration/alpha"}
    del data["approach"], data["frames"]
    res = compute_metrics([folder], Config(), mapping_from_dict(data))
    ((_, why),) = res.skipped
    assert "pose has no field 'postion' (did you mean 'position'?); its fields: position, " \
           "orientation" in why


def test_a_mapping_a_session_table_overrules_is_a_warning(tmp_path, bag):
    (tmp_path / "table.toml").write_text(_toml(mapping()))
    other = mapping()
    other["metadata"]["participant"] = "S99"
    (tmp_path / "given.toml").write_text(_toml(other))
    (tmp_path / "sessions.toml").write_text('[sessions]\nmapping = "table.toml"\n\n'
                                            '[[session]]\nfile = "t.mcap"\n')
    r = CliRunner().invoke(main, ["metrics", str(bag), "--mapping", str(tmp_path / "given.toml"),
                                  "--out", str(tmp_path / "m.csv")])
    assert r.exit_code == 0, r.output
    warned = [line for line in r.stderr.splitlines() if "sessions.toml" in line]
    assert len(warned) == 1 and "table.toml" in warned[0] and "given.toml" in warned[0]
    # the same file given as --mapping is no disagreement
    r = CliRunner().invoke(main, ["metrics", str(bag), "--mapping", str(tmp_path / "table.toml"),
                                  "--out", str(tmp_path / "m2.csv")])
    assert "sessions.toml" not in r.stderr


@pytest.mark.parametrize("command", ["report", "compare"])
def test_report_and_compare_read_a_bag_through_mapping(tmp_path, command):
    folder = lab.write(tmp_path / "bag", "pose", "sqlite3")
    m = tmp_path / "m.toml"
    m.write_text(lab.POSE_MAPPING)
    out = ["--out", str(tmp_path / "r.html")] if command == "report" else []
    r = CliRunner().invoke(main, [command, str(folder), "--mapping", str(m), *out])
    assert r.exit_code == 0, r.output
    assert "3 experiment approaches" in r.output


def test_the_hint_for_a_bag_without_a_mapping_names_the_commands(tmp_path):
    folder = lab.write(tmp_path / "bag", "pose", "sqlite3")
    res = compute_metrics([folder], Config())
    ((_, why),) = res.skipped
    assert "--mapping of sbc metrics, compare or report" in why
