"""Bags as their recorder reads them: connections by topic and type, never by QoS spelling.

rosbag2 writes the same "infinite" QoS duration three ways depending on the
distribution and on the file (metadata.yaml or the database):
`sec: 0, nsec: 0`, `2147483647 / 4294967295` and `9223372036 / 854775807`.
The talker demo of rosbag2 (SQLite3 storage, metadata version 4) has the
first in metadata.yaml and the second in its database; a reader that
matches the two by QoS reads it as empty. Here every spelling against every
other, every metadata.yaml version from 1 to 9 (each with the database
schema of its distribution), and per-file and per-message compression of
both storages must give the measures of the same session read plainly; and
where metadata.yaml's counts or types disagree with what the storage files
hold, the file says so.
"""

from __future__ import annotations

import sqlite3
import sys
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))
import _rosbags_session as session  # noqa: E402

from sbc_cli.config import Config  # noqa: E402
from sbc_cli.metrics.compute import compute_metrics  # noqa: E402
from sbc_cli.recordings.bags import open_recording  # noqa: E402
from sbc_cli.recordings.mapping import mapping_from_dict  # noqa: E402

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

INFINITE = {"zero": (0, 0), "int32": (2147483647, 4294967295),
            "int64": (9223372036, 854775807)}
"""The three spellings of an infinite QoS duration in real bags."""

MAPPING = mapping_from_dict(tomllib.loads(session.MAPPING))
N_TICKS = 120


def _qos(spelling: str, v9: bool) -> list[dict[str, Any]]:
    sec, nsec = INFINITE[spelling]
    time = {"sec": sec, "nsec": nsec}
    if v9:
        return [{"history": "keep_last", "depth": 10, "reliability": "reliable",
                 "durability": "volatile", "deadline": time, "lifespan": time,
                 "liveliness": "automatic", "liveliness_lease_duration": time,
                 "avoid_ros_namespace_conventions": False}]
    return [{"history": 3, "depth": 0, "reliability": 1, "durability": 2, "deadline": time,
             "lifespan": time, "liveliness": 1, "liveliness_lease_duration": time,
             "avoid_ros_namespace_conventions": False}]


def _qos_text(spelling: str) -> str:
    """QoS as rosbag2 writes it into the database (and into metadata.yaml before v9)."""
    return yaml.safe_dump(_qos(spelling, v9=False), sort_keys=False).strip()


def _write(folder: Path, storage: str, compression: str = "", qos: str = "int32") -> Path:
    """The session by rosbags' writer, every topic offered with QoS of the `qos` spelling."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    t = QosTime(*INFINITE[qos])
    profile = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE,
                  t, t, QosLiveliness.AUTOMATIC, t, False)
    store = session.typestore()
    w = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP if storage == "mcap"
               else StoragePlugin.SQLITE3)
    if compression:
        w.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    with w:
        conns = {topic: w.add_connection(topic, typ, typestore=store,
                                         offered_qos_profiles=[profile])
                 for topic, typ in session.TYPES.items()}
        for topic, stamp, fields in session.messages(N_TICKS):
            w.write(conns[topic], stamp, store.serialize_cdr(
                session.build(store, topic, fields, False), session.TYPES[topic]))
    return folder


def _rewrite_metadata(folder: Path, version: int, spelling: str,
                      counts: dict[str, int] | None = None) -> None:
    """metadata.yaml as rosbag2 writes `version`, its QoS in `spelling`."""
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    out: dict[str, Any] = {"version": version, "storage_identifier": info["storage_identifier"]}
    files = info["relative_file_paths"]
    # before version 4 the paths start with the bag folder's name
    out["relative_file_paths"] = [f"{folder.name}/{f}" if version < 4 else f for f in files]
    for key in ("duration", "starting_time", "message_count"):
        out[key] = info[key]
    topics = []
    for entry in info["topics_with_message_count"]:
        tm = entry["topic_metadata"]
        meta: dict[str, Any] = {"name": tm["name"], "type": tm["type"],
                                "serialization_format": "cdr"}
        if version >= 4:
            meta["offered_qos_profiles"] = (_qos(spelling, v9=True) if version >= 9
                                            else _qos_text(spelling))
        if version >= 7:
            meta["type_description_hash"] = tm.get("type_description_hash", "")
        count = (counts or {}).get(tm["name"], entry["message_count"])
        topics.append({"topic_metadata": meta, "message_count": count})
    out["topics_with_message_count"] = topics
    if version >= 3:
        out["compression_format"] = info["compression_format"]
        out["compression_mode"] = info["compression_mode"]
    if version >= 5:
        out["files"] = [{"path": f, "starting_time": info["starting_time"],
                         "duration": info["duration"], "message_count": 0} for f in files]
    if version >= 6:
        out["custom_data"] = {}
    if version >= 8:
        out["ros_distro"] = "rolling"
    (folder / "metadata.yaml").write_text(
        yaml.safe_dump({"rosbag2_bagfile_information": out}, sort_keys=False))


def _schema_of(db: Path, version: int, spelling: str) -> None:
    """The database as the distribution that wrote metadata `version` lays it out, its QoS
    in `spelling`: schema 4 (Iron and later: definitions), 3 (Galactic, Humble), 2 (Foxy:
    no schema table), 1 (Dashing, Eloquent: no QoS column)."""
    con = sqlite3.connect(db)
    con.execute("UPDATE topics SET offered_qos_profiles=?", (_qos_text(spelling),))
    if version < 8:
        con.execute("DROP TABLE message_definitions")
        con.execute("ALTER TABLE topics DROP COLUMN type_description_hash")
        con.execute("UPDATE schema SET schema_version=3, ros_distro='humble'")
    if version < 5:
        con.execute("DROP TABLE schema")
        con.execute("DROP TABLE metadata")
    if version < 4:
        con.execute("ALTER TABLE topics DROP COLUMN offered_qos_profiles")
    con.commit()
    con.close()


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> pd.DataFrame:
    bag = session.write_ros2(tmp_path_factory.mktemp("ref") / "bag", "mcap", n_ticks=N_TICKS)
    return _measures(bag)


def _measures(bag: Path) -> pd.DataFrame:
    res = compute_metrics([bag], Config(), MAPPING)
    assert res.skipped == [], res.skipped
    return res.approaches.drop(columns=["source"])


def test_the_talker_demo_is_read_as_rosbag2_reads_it(tmp_path):
    """rosbag2's talker demo: version 4, SQLite3, ten strings on /topic; metadata.yaml spells
    infinite durations 0/0, the database 2147483647/4294967295."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = session.typestore()
    bag = tmp_path / "rosbag2_2021_03_01-12_00_00"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/topic", "std_msgs/msg/String", typestore=store)
        for k in range(10):
            msg = store.types["std_msgs/msg/String"](data=f"Hello World: {k + 1}")
            w.write(conn, session.T0 + k * 500_000_000,
                    store.serialize_cdr(msg, "std_msgs/msg/String"))
    _schema_of(next(bag.glob("*.db3")), 4, "int32")
    _rewrite_metadata(bag, 4, "zero")
    with open_recording(bag) as rec:
        got = [obj.data for _, _, obj in rec.messages(["/topic"])]
        assert got == [f"Hello World: {k + 1}" for k in range(10)]
        assert rec.warnings == []  # the counts agree: nothing to say


@pytest.mark.parametrize("in_yaml", sorted(INFINITE))
@pytest.mark.parametrize("in_db", sorted(INFINITE))
def test_every_spelling_of_infinity_against_every_other(tmp_path, reference, in_yaml, in_db):
    bag = _write(tmp_path / "bag", "sqlite3", qos=in_db)
    _schema_of(next(bag.glob("*.db3")), 9, in_db)
    _rewrite_metadata(bag, 9, in_yaml)
    pd.testing.assert_frame_equal(_measures(bag), reference)


@pytest.mark.parametrize("version", range(1, 10))
def test_every_metadata_version(tmp_path, reference, version):
    bag = _write(tmp_path / "bag", "sqlite3", qos="int32")
    _schema_of(next(bag.glob("*.db3")), version, "int32")
    _rewrite_metadata(bag, version, "zero")
    pd.testing.assert_frame_equal(_measures(bag), reference)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
@pytest.mark.parametrize("compression", ["file", "message"])
def test_compression_per_file_and_per_message(tmp_path, reference, storage, compression):
    bag = _write(tmp_path / "bag", storage, compression, qos="int64")
    _rewrite_metadata(bag, 9, "zero")
    assert {"file": ".zstd", "message": f".{'mcap' if storage == 'mcap' else 'db3'}"}[
        compression] == next(p.suffix for p in bag.iterdir() if p.name != "metadata.yaml")
    pd.testing.assert_frame_equal(_measures(bag), reference)


def test_counts_that_disagree_with_metadata_yaml_are_named(tmp_path, reference):
    bag = _write(tmp_path / "bag", "sqlite3")
    n = sum(1 for topic, _, _ in session.messages(N_TICKS) if topic == "/arm/tool_pose")
    _rewrite_metadata(bag, 9, "int32", counts={"/arm/tool_pose": n + 40})
    res = compute_metrics([bag], Config(), MAPPING)
    pd.testing.assert_frame_equal(res.approaches.drop(columns=["source"]), reference)
    notes = [w for p, w in res.warnings if p == bag]
    assert any(f"topic /arm/tool_pose: its metadata.yaml counts {n + 40} message(s), the "
               f"storage files hold {n}" in w for w in notes), notes
    assert not any("/shared_control/alpha" in w for w in notes), notes


def test_a_type_that_metadata_yaml_gets_wrong_is_named_as_a_mismatch(tmp_path, reference):
    bag = _write(tmp_path / "bag", "sqlite3")
    meta = bag / "metadata.yaml"
    meta.write_text(meta.read_text().replace("type: geometry_msgs/msg/PoseStamped",
                                             "type: geometry_msgs/msg/PointStamped"))
    res = compute_metrics([bag], Config(), MAPPING)
    pd.testing.assert_frame_equal(res.approaches.drop(columns=["source"]), reference)
    assert any("topic /arm/tool_pose: its metadata.yaml gives the type "
               "geometry_msgs/msg/PointStamped but the storage files "
               "geometry_msgs/msg/PoseStamped" in w for _, w in res.warnings), res.warnings
