"""`sbc inspect`: what a lab's own bag holds, and a drafted mapping that needs few edits.

The bags are tests/_lab_bags.py's layouts, which sbc's drafting code was
not written against field by field: the tool flange as PoseStamped, the
tip only on /tf (with a camera on /tf too), and a ROS 1 bag in mm. Each
draft, with the edits a user must make because the recording cannot tell
(the joystick's scale, the tool offset), reads the bag to the measures of
the mapping written by hand.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parent))
import _lab_bags as lab  # noqa: E402
import _rosbags_session as session  # noqa: E402

from sbc_cli.cli import main  # noqa: E402
from sbc_cli.config import Config  # noqa: E402
from sbc_cli.metrics.compute import compute_metrics  # noqa: E402
from sbc_cli.recordings.draft import draft_mapping  # noqa: E402
from sbc_cli.recordings.inspect import inspect_recording  # noqa: E402
from sbc_cli.recordings.mapping import load_mapping  # noqa: E402

SCALE = ("scale = 1.0 ", "scale = 0.1 ")
OFFSET = ("# tool_offset = [0.0, 0.0, 0.0]  ", "tool_offset = [0.0, 0.0, 0.12]  ")
EDITS = {"pose": [SCALE, OFFSET], "tf": [SCALE], "mm": [SCALE, OFFSET]}
"""The edits each draft needs: what the recording cannot tell."""


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("lab")
    return {"pose": lab.write(root / "pose", "pose", "sqlite3"),
            "tf": lab.write(root / "tf", "tf", "mcap"),
            "mm": lab.write(root / "trial.bag", "mm"),
            "humble": session.write_humble(root / "humble")}


def test_the_listing_has_storage_span_types_rates_and_a_field_tree(bags):
    ins = inspect_recording(bags["pose"])
    assert ins.storage == "ROS 2 bag folder, SQLite3 storage"
    doc = ins.to_json()
    assert doc["duration_s"] == pytest.approx(13.77, abs=0.01)
    pose = ins.topic("/arm/flange_pose")
    assert pose is not None and pose.type == "geometry_msgs/msg/PoseStamped"
    assert pose.count == 1377 and pose.rate_hz == pytest.approx(100.0, rel=1e-6)
    kinds = {f.path: f.kind for f in pose.fields}
    assert kinds["pose"] == "pose" and kinds["pose.position"] == "3-vector"
    assert kinds["pose.orientation"] == "quaternion" and kinds["header.stamp"] == "time"
    events = ins.topic("/trial/events")
    assert events is not None
    assert events.json_keys["event"] == ["approach_start", "approach_end"]
    assert events.json_keys["outcome"] == ["success", "stall", "giveup"]
    joy = {f.path: f.kind for f in ins.topic("/operator/joy").fields}
    assert joy["axes"] == "list of numbers"


def test_tf_links_are_listed(bags):
    tf = inspect_recording(bags["tf"]).topic("/tf")
    assert tf is not None and set(tf.frames) == {("base_link", "link_6"),
                                                 ("world", "camera_link")}


def test_an_unknown_message_type_is_listed_never_fatal(bags):
    """A Humble .db3 stores no definitions: its custom type cannot be decoded."""
    r = CliRunner().invoke(main, ["inspect", str(bags["humble"])])
    assert r.exit_code == 0, r.output
    assert "/phantom/state  omni_msgs/msg/OmniState" in r.stdout
    assert "not decoded: " in r.stdout and "omni_msgs/msg/OmniState" in r.stdout
    assert "/arm/tool_pose  geometry_msgs/msg/PoseStamped" in r.stdout


def test_json_output_and_a_bad_input_in_a_batch(bags, tmp_path):
    bad = tmp_path / "broken.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n garbage")
    r = CliRunner().invoke(main, ["inspect", str(bags["mm"]), str(bad), "--format", "json"])
    assert r.exit_code == 3, r.output
    (doc,) = json.loads(r.stdout)
    assert doc["schema"] == "sbc.inspect/1" and doc["storage"] == "ROS 1 bag"
    assert {t["topic"] for t in doc["topics"]} >= {"/arm/flange_pose", "/operator/joy"}
    assert f"sbc: skipped {bad}: " in r.stderr


def _edited(draft: str, edits: list[tuple[str, str]]) -> str:
    for old, new in edits:
        assert draft.count(old) == 1, old
        draft = draft.replace(old, new)
    return draft


@pytest.mark.parametrize("layout", ["pose", "tf", "mm"])
def test_the_draft_with_its_few_edits_gives_the_hand_mappings_measures(bags, tmp_path, layout):
    draft = draft_mapping(inspect_recording(bags[layout]))
    for line in draft.splitlines():  # nothing left unmarked
        if line.strip() and not line.startswith(("#", "[")):
            assert "# GUESS" in line or "# CHECK" in line or "# the format" in line, line
    path = tmp_path / "draft.toml"
    path.write_text(_edited(draft, EDITS[layout]))
    got = compute_metrics([bags[layout]], Config(), load_mapping(path))
    assert got.skipped == [] and got.warnings == [], (got.skipped, got.warnings)
    hand = tmp_path / "hand.toml"
    hand.write_text(lab.TF_MAPPING if layout == "tf" else lab.POSE_MAPPING
                    .replace("\nfield = \"pose.position\"", "\nfield = \"pose.position\"\n"
                             "units = \"mm\"" if layout == "mm" else "\nfield = \"pose.position\"")
                    .replace('field = "point"', 'field = "point"\nunits = "mm"' if layout == "mm"
                             else 'field = "point"')
                    .replace('field = "twist.linear"', 'field = "twist.linear"\nunits = "mm/s"'
                             if layout == "mm" else 'field = "twist.linear"'))
    want = compute_metrics([bags[layout]], Config(), load_mapping(hand))
    assert want.skipped == []
    a, b = got.approaches, want.approaches
    assert list(a["sim_outcome"]) == ["success", "stall", "giveup"]
    for c in ("n_steps", "completion_time", "helpfulness", "friendliness"):
        np.testing.assert_allclose(a[c].to_numpy(float), b[c].to_numpy(float), atol=1e-9,
                                   equal_nan=True, err_msg=c)
    assert (a["participant"] == "P07").all() and (a["condition"] == "slow-visual").all()


def test_the_draft_without_edits_loads_and_its_warnings_point_at_the_edits(bags, tmp_path):
    """Unedited, the joystick's scale of 1 makes the human input ten times too fast: the
    plausibility check says so."""
    path = tmp_path / "draft.toml"
    path.write_text(draft_mapping(inspect_recording(bags["tf"])))
    got = compute_metrics([bags["tf"]], Config(), load_mapping(path))
    assert got.skipped == []
    assert any("human input" in w or "human-led" in w for _, w in got.warnings), got.warnings


def test_mapping_draft_is_written_once_and_needs_force(bags, tmp_path):
    out = tmp_path / "m.toml"
    args = ["inspect", str(bags["pose"]), "--mapping-draft", str(out)]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert out.read_text().startswith("# Mapping drafted by `sbc inspect --mapping-draft`")
    assert CliRunner().invoke(main, args).exit_code == 2
    assert CliRunner().invoke(main, [*args, "--force"]).exit_code == 0
    two = CliRunner().invoke(main, ["inspect", str(bags["pose"]), str(bags["tf"]),
                                    "--mapping-draft", str(tmp_path / "x.toml")])
    assert two.exit_code == 2 and "one recording" in two.stderr
    shutil.rmtree(tmp_path)
