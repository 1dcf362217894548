"""ROS bags of every kind through one mapping: the same session gives the same measures.

The session of tests/_rosbags_session.py is written by the `rosbags`
library (another project's writer) as a ROS 2 MCAP bag folder, a ROS 2
SQLite3 bag folder, a Humble-style SQLite3 bag folder without message
definitions, split bags of both storages, single `.mcap` and `.db3` files
and a ROS 1 bag; every one must give exactly the metrics of the MCAP bag
folder. Damaged bags are refused one line each while the batch goes on.
"""

from __future__ import annotations

import shutil
import sqlite3
import sys
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parent))
import _rosbags_session as bags  # noqa: E402

from sbc_cli.cli import main  # noqa: E402
from sbc_cli.config import Config  # noqa: E402
from sbc_cli.metrics.compute import compute_metrics  # noqa: E402
from sbc_cli.recordings.mapping import load_mapping  # noqa: E402


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("bags")
    (root / "mapping.toml").write_text(bags.MAPPING)
    out = {
        "mcap_folder": bags.write_ros2(root / "mcap_bag", "mcap"),
        "sqlite_folder": bags.write_ros2(root / "sqlite_bag", "sqlite3"),
        "humble_folder": bags.write_humble(root / "humble_bag"),
        "split_mcap": bags.write_split(root / "split_mcap", "mcap"),
        "split_sqlite": bags.write_split(root / "split_sqlite", "sqlite3"),
        "ros1": bags.write_ros1(root / "session.bag"),
        "ros1_mcap": bags.write_mcap(root / "ros1.mcap", ros1=True),
        "idl_mcap": bags.write_mcap(root / "idl.mcap", ros1=False),
    }
    out["mcap_file"] = shutil.copy(next((root / "mcap_bag").glob("*.mcap")),
                                   root / "single.mcap")
    out["db3_file"] = shutil.copy(next((root / "humble_bag").glob("*.db3")),
                                  root / "single.db3")
    out["mapping"] = root / "mapping.toml"
    return {k: Path(v) for k, v in out.items()}


def _metrics(path: Path, mapping: Path) -> pd.DataFrame:
    res = compute_metrics([path], Config(), load_mapping(mapping))
    assert res.skipped == [], res.skipped
    return res.approaches.drop(columns=["source"])


def test_the_reference_bag_gives_sensible_measures(written):
    df = _metrics(written["mcap_folder"], written["mapping"])
    assert len(df) == 2 and list(df["bolt"]) == [0, 1]
    assert df["success"].all() and list(df["participant"]) == ["P03", "P03"]
    assert df["helpfulness"].notna().all() and df["friendliness"].notna().all()
    assert set(df["derived"]) == {"command:blend"}
    assert (df["n_steps"] > 100).all()


@pytest.mark.parametrize("kind", ["sqlite_folder", "humble_folder", "split_mcap",
                                  "split_sqlite", "ros1", "mcap_file", "db3_file",
                                  "ros1_mcap", "idl_mcap"])
def test_every_bag_kind_gives_the_same_measures(written, kind):
    ref = _metrics(written["mcap_folder"], written["mapping"])
    got = _metrics(written[kind], written["mapping"])
    pd.testing.assert_frame_equal(got, ref)


def test_a_folder_of_bags_is_read_bag_by_bag(written):
    res = compute_metrics([written["mcap_folder"].parent], Config(),
                          load_mapping(written["mapping"]))
    assert res.skipped == []
    sources = sorted(set(res.approaches["source"]))
    # each bag folder is one log, its split files are not logs of their own
    assert sources == sorted(str(written[k]) for k in (
        "mcap_folder", "sqlite_folder", "humble_folder", "split_mcap", "split_sqlite", "ros1",
        "mcap_file", "db3_file", "ros1_mcap", "idl_mcap"))


def test_a_bag_without_a_mapping_is_refused_as_not_an_sbc_log(written):
    res = compute_metrics([written["ros1"], written["humble_folder"]], Config())
    assert [p for p, _ in res.skipped] == [written["ros1"], written["humble_folder"]]
    assert all("not an sbc log" in why and "--mapping" in why for _, why in res.skipped)


def _damaged(root: Path, written: dict[str, Path]) -> dict[str, tuple[Path, str]]:
    """name -> (bag, words its one-line refusal must hold)."""
    out: dict[str, tuple[Path, str]] = {}
    db = root / "damaged.db3"
    data = bytearray(written["db3_file"].read_bytes())
    data[100:4096] = b"\xff" * (4096 - 100)  # the database header and first page overwritten
    db.write_bytes(bytes(data))
    out["sqlite"] = (db, "not a readable ROS 2 SQLite3 bag")

    notdb = root / "notadatabase.db3"
    notdb.write_bytes(b"this is not sqlite" * 100)
    out["notdb"] = (notdb, "not a readable ROS 2 SQLite3 bag")

    missing = shutil.copytree(written["split_mcap"], root / "missing_part")
    next(missing.glob("*_1.mcap")).unlink()
    out["missing"] = (missing, "lists split_mcap_1.mcap, which is not in the bag folder")

    unknown = shutil.copytree(written["humble_folder"], root / "unknown_type")
    # a Humble bag stores no definitions: without [types] its custom type is unknown
    out["unknown"] = (unknown, "message type omni_msgs/msg/OmniState is neither defined in "
                               "the bag nor one of rosbags' standard ROS 2 types")

    ros1 = root / "broken_index.bag"
    raw = bytearray(written["ros1"].read_bytes())
    raw[-200:] = b"\x00" * 200  # the index at the end of the bag (connections, chunk infos)
    ros1.write_bytes(bytes(raw))
    out["ros1"] = (ros1, "not a readable ROS 1 bag")
    return out


def test_damaged_bags_are_one_line_each_and_the_batch_goes_on(written, tmp_path):
    bad = _damaged(tmp_path, written)
    mapping = tmp_path / "mapping.toml"
    # the mapping without [types]: only the copy of the Humble bag needs them
    mapping.write_text(bags.MAPPING.split("[types]")[0])
    good = written["sqlite_folder"]
    args = ["metrics", str(good), *(str(p) for p, _ in bad.values()), "--mapping",
            str(mapping), "--out", str(tmp_path / "m.csv")]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 3, r.output
    assert "Traceback" not in r.output + r.stderr
    lines = r.stderr.splitlines()
    for name, (path, words) in bad.items():
        mine = [ln for ln in lines if str(path) in ln]
        assert len(mine) == 1 and words in mine[0], (name, mine)
    assert set(pd.read_csv(tmp_path / "m.csv")["source"]) == {str(good)}


def test_a_bag_with_a_missing_table_names_the_problem(written, tmp_path):
    db = shutil.copy(written["db3_file"], tmp_path / "no_messages.db3")
    con = sqlite3.connect(db)
    con.execute("DROP TABLE messages")
    con.commit()
    con.close()
    res = compute_metrics([Path(db)], Config(), load_mapping(written["mapping"]))
    (p, why), = res.skipped
    assert p == Path(db) and "missing tables" in why


def _foxglove_recording(path: Path) -> Path:
    """The same session as a non-ROS MCAP written by the Foxglove SDK: the tool pose as the
    SDK's protobuf PoseInFrame, everything else as JSON channels."""
    foxglove = pytest.importorskip("foxglove")
    from foxglove import messages as fm
    from foxglove.channels import PoseInFrameChannel

    ctx = foxglove.Context()
    writer = foxglove.open_mcap(path, context=ctx)
    pose = PoseInFrameChannel("/arm/tool_pose", context=ctx)
    json_channels: dict[str, object] = {}
    for topic, t, fields in bags.messages():
        if topic == "/arm/tool_pose":
            x, y, z = fields["position"]
            stamp = fm.Timestamp(sec=fields["stamp"] // 10**9, nsec=fields["stamp"] % 10**9)
            pose.log(fm.PoseInFrame(timestamp=stamp, frame_id="base", pose=fm.Pose(
                position=fm.Vector3(x=x, y=y, z=z),
                orientation=fm.Quaternion(x=0, y=0, z=0, w=1))), log_time=t)
            continue
        if topic == "/camera/info":
            continue
        ch = json_channels.get(topic)
        if ch is None:
            ch = json_channels[topic] = foxglove.Channel(
                topic, message_encoding="json", schema={"type": "object"}, context=ctx)
        body = {k: ({"x": v[0], "y": v[1], "z": v[2]} if isinstance(v, tuple) else v)
                for k, v in fields.items()}
        ch.log(body, log_time=t)  # type: ignore[attr-defined]
    writer.close()
    return path


def test_a_foxglove_sdk_recording_maps_the_same_way(written, tmp_path):
    rec = _foxglove_recording(tmp_path / "foxglove.mcap")
    mapping = tmp_path / "fox.toml"
    mapping.write_text(bags.MAPPING.split("[types]")[0].replace(
        'field = "pose.position"\nstamp = "header.stamp"',
        'field = "pose.position"\nstamp = "timestamp"'))
    ref = _metrics(written["mcap_folder"], written["mapping"])
    pd.testing.assert_frame_equal(_metrics(rec, mapping), ref)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_bags_custom_data_is_a_metadata_record(tmp_path, storage):
    bag = bags.write_ros2(tmp_path / "bag", storage, n_ticks=100,
                          custom={"participant": "P09", "condition": "LH"})
    mapping = tmp_path / "m.toml"
    mapping.write_text(bags.MAPPING.replace(
        'participant = "P03"', 'participant = { record = "custom_data", key = "participant" }\n'
        'condition = { record = "custom_data", key = "condition" }'))
    df = _metrics(bag, mapping)
    assert set(df["participant"]) == {"P09"} and set(df["condition"]) == {"LH"}


def test_a_session_table_labels_a_bag_folder_and_names_its_mapping(written, tmp_path):
    lab = tmp_path / "lab"
    lab.mkdir()
    shutil.copytree(written["humble_folder"], lab / "P11_trial2")
    shutil.copy(written["ros1"], lab / "P12_trial1.bag")
    shutil.copy(written["mapping"], lab / "lab_mapping.toml")
    (lab / "sessions.toml").write_text(
        '[sessions]\nmapping = "lab_mapping.toml"\n'
        '[[session]]\nfile = "P11_trial2"\nparticipant = "P11"\ncondition = "HL"\n'
        '[[session]]\nfile = "P12_trial1.bag"\nparticipant = "P12"\ncondition = "LL"\n')
    res = compute_metrics([lab], Config())  # no --mapping: the table names it
    assert res.skipped == []
    by = res.approaches.groupby("source")["participant"].first().to_dict()
    assert by == {str(lab / "P11_trial2"): "P11", str(lab / "P12_trial1.bag"): "P12"}


@pytest.mark.parametrize("text, words", [
    ("rosbag2_bagfile_information: [unclosed\n", "its metadata.yaml is not valid YAML"),
    ("rosbag2_bagfile_information: 3\n", "has no 'rosbag2_bagfile_information' table"),
    ("rosbag2_bagfile_information:\n  storage_identifier: mcap\n",
     "lists no storage files (relative_file_paths)"),
])
def test_a_broken_metadata_yaml_is_one_line(tmp_path, written, text, words):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text(text)
    res = compute_metrics([bag], Config(), load_mapping(written["mapping"]))
    (p, why), = res.skipped
    assert p == bag and words in why and "\n" not in why


def test_an_sqlite_file_without_the_db3_suffix_is_refused_with_the_remedy(written, tmp_path):
    odd = shutil.copy(written["db3_file"], tmp_path / "session.sqlite")
    res = compute_metrics([Path(odd)], Config(), load_mapping(written["mapping"]))
    (p, why), = res.skipped
    assert "without the .db3 suffix; rename it" in why


def test_a_ros1_bag_without_its_index_is_refused(written, tmp_path):
    raw = bytearray(written["ros1"].read_bytes())
    # the bag header's index_pos = 0: what a recorder that was killed leaves
    at = raw.index(b"index_pos=") + len(b"index_pos=")
    raw[at:at + 8] = b"\x00" * 8
    bag = tmp_path / "unindexed.bag"
    bag.write_bytes(bytes(raw))
    res = compute_metrics([bag], Config(), load_mapping(written["mapping"]))
    (p, why), = res.skipped
    assert "not a readable ROS 1 bag" in why and "reindex" in why


def test_a_table_beside_bags_is_stale_once_a_bag_file_changes(written, tmp_path):
    import os
    import time

    lab = tmp_path / "lab"
    lab.mkdir()
    bag = shutil.copytree(written["mcap_folder"], lab / "trial")
    shutil.copy(written["mapping"], lab / "m.toml")
    (lab / "sessions.toml").write_text('[sessions]\nmapping = "m.toml"\n'
                                       '[[session]]\nfile = "trial"\nparticipant = "P01"\n')
    r = CliRunner().invoke(main, ["metrics", str(lab), "--out", str(lab / "metrics.csv")])
    assert r.exit_code == 0, r.output
    later = time.time() + 10
    part = next(bag.glob("*.mcap"))
    os.utime(part, (later, later))  # a file of the bag rewritten in place after the table
    from sbc_cli.files.discover import discover
    from sbc_cli.files.tables import read_table, table_is_current

    (source,) = discover([lab]).sources
    why = table_is_current(read_table(lab / "metrics.csv"), lab / "metrics.csv", source)
    assert why == "a log in the folder is newer than it"


def test_an_oversized_metadata_yaml_is_not_parsed(tmp_path, written, monkeypatch):
    import sbc_cli.recordings.bags as bag_module

    monkeypatch.setattr(bag_module, "_MAX_METADATA_YAML", 1000)
    bag = shutil.copytree(written["humble_folder"], tmp_path / "bag")
    res = compute_metrics([bag], Config(), load_mapping(written["mapping"]))
    (p, why), = res.skipped
    assert "its metadata.yaml is larger than the 1000 bytes sbc reads" in why
