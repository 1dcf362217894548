"""One haptic shared-control session, written by another project's writer in every bag kind.

`messages(n_ticks)` lays out the session (a Geomagic-Touch-like device state
of the custom type `omni_msgs/msg/OmniState`, the robot's twist, alpha last
in each 10 ms cycle, the tool pose, the true target on change, approach
strings, and a camera-info topic of a type no mapping needs); the writers
put the same messages, at the same log times, into a ROS 2 MCAP bag folder,
a ROS 2 SQLite3 bag folder (as rosbags writes it, with message
definitions), a Humble-style SQLite3 bag folder (schema 3, no definitions:
what `ros2 bag record` of ROS 2 Humble leaves), a split bag of either
storage, and a ROS 1 bag, all with the `rosbags` library. Used by
tests/test_bags.py and benchmarks/bench_bags.py.
"""

from __future__ import annotations

import math
import shutil
import sqlite3
from collections.abc import Iterator
from pathlib import Path
from typing import Any

OMNI_STATE = ("std_msgs/Header header\nbool locked\nbool close_gripper\n"
              "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 current\n"
              "geometry_msgs/Vector3 velocity\n")
"""omni_msgs/OmniState as the common Geomagic Touch drivers define it (ROS 1 and ROS 2)."""

TYPES = {
    "/phantom/state": "omni_msgs/msg/OmniState",
    "/shared_control/robot_cmd": "geometry_msgs/msg/Twist",
    "/shared_control/alpha": "std_msgs/msg/Float64",
    "/arm/tool_pose": "geometry_msgs/msg/PoseStamped",
    "/shared_control/true_target": "geometry_msgs/msg/PointStamped",
    "/shared_control/approach": "std_msgs/msg/String",
    "/camera/info": "sensor_msgs/msg/CameraInfo",
}

MAPPING = f'''
[mapping]
name = "rosbags session"

[clock]
topic = "/shared_control/alpha"

[frames.device]
rpy_deg = [0.0, 0.0, 90.0]

[quantities.human_input]
topic = "/phantom/state"
field = "velocity"
units = "mm/s"
frame = "device"

[quantities.robot_input]
topic = "/shared_control/robot_cmd"
field = "linear"

[quantities.alpha]
topic = "/shared_control/alpha"
field = "data"

[quantities.tip]
topic = "/arm/tool_pose"
field = "pose.position"
stamp = "header.stamp"

[quantities.true_target]
topic = "/shared_control/true_target"
field = "point"

[approach]
topic = "/shared_control/approach"
field = "data"

[metadata]
participant = "P03"
policy = "bell"
success_radius = 0.01

[types]
"omni_msgs/msg/OmniState" = """
{OMNI_STATE}"""
'''

T0 = 1_700_000_000 * 10**9
TARGETS = ((0.40, 0.10, 0.05), (0.40, 0.02, 0.05))


def messages(n_ticks: int = 300) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """(topic, log time ns, fields) of the session, in log-time order.

    Two approaches of n_ticks / 2 cycles; in each 10 ms cycle the device
    state (+0.2 ms), the tool pose (+0.3 ms), the robot twist (+0.5 ms) and
    alpha (+1.5 ms, the clock) are published; the camera info once a cycle.
    """
    tip = [0.36, 0.07, 0.08]
    half = n_ticks // 2
    for k in range(n_ticks):
        a = k // half
        target = TARGETS[a]
        t = T0 + k * 10_000_000
        if k % half == 0:
            yield "/shared_control/approach", t, {"data": f"start bolt={a}"}
            yield "/shared_control/true_target", t + 50_000, {"point": target, "stamp": t}
        d = [target[i] - tip[i] for i in range(3)]
        dist = math.sqrt(sum(v * v for v in d)) or 1.0
        u = [v / dist for v in d]
        human = [0.12 * u[0], 0.12 * u[1] + 0.01 * math.sin(k / 7), 0.12 * u[2]]
        robot = [0.10 * u[0] + 0.01 * math.cos(k / 5), 0.10 * u[1], 0.10 * u[2]]
        alpha = 0.5 + 0.4 * math.sin(k / 11)
        # the device frame is turned 90 degrees about z: base (x, y) is device (y, -x)... in mm/s
        dev = (human[1] * 1000.0, -human[0] * 1000.0, human[2] * 1000.0)
        yield "/phantom/state", t + 200_000, {"velocity": dev, "stamp": t}
        yield "/arm/tool_pose", t + 300_000, {"position": tuple(tip), "stamp": t}
        yield "/shared_control/robot_cmd", t + 500_000, {"linear": tuple(robot)}
        yield "/camera/info", t + 800_000, {"stamp": t}
        yield "/shared_control/alpha", t + 1_500_000, {"data": alpha}
        m = [(1 - alpha) * human[i] + alpha * robot[i] for i in range(3)]
        tip = [tip[i] + m[i] * 0.01 for i in range(3)]
        if k % half == half - 1:
            yield "/shared_control/approach", t + 2_000_000, {"data": "end outcome=success"}


def typestore(ros1: bool = False) -> Any:
    """rosbags' standard types (Noetic or Humble) plus OmniState."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(OMNI_STATE, "omni_msgs/msg/OmniState"))
    return store


def build(store: Any, topic: str, fields: dict[str, Any], ros1: bool) -> Any:
    """The rosbags message object of one message."""
    T = store.types
    Time = T["builtin_interfaces/msg/Time"]
    V3 = T["geometry_msgs/msg/Vector3"]
    P = T["geometry_msgs/msg/Point"]

    def header(ns: int) -> Any:
        stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
        kw = {"seq": 0} if ros1 else {}
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id="base", **kw)
    typ = TYPES[topic]
    if typ == "std_msgs/msg/Float64":
        return T[typ](data=float(fields["data"]))
    if typ == "std_msgs/msg/String":
        return T[typ](data=fields["data"])
    if typ == "geometry_msgs/msg/Twist":
        return T[typ](linear=V3(*fields["linear"]), angular=V3(0.0, 0.0, 0.0))
    if typ == "geometry_msgs/msg/PointStamped":
        return T[typ](header=header(fields["stamp"]), point=P(*fields["point"]))
    quat = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    pose = T["geometry_msgs/msg/Pose"](position=P(*fields.get("position", (0, 0, 0))),
                                       orientation=quat)
    if typ == "geometry_msgs/msg/PoseStamped":
        return T[typ](header=header(fields["stamp"]), pose=pose)
    if typ == "omni_msgs/msg/OmniState":
        return T[typ](header=header(fields["stamp"]), locked=False, close_gripper=False,
                      pose=pose, current=V3(0.0, 0.0, 0.0), velocity=V3(*fields["velocity"]))
    import numpy as np

    assert typ == "sensor_msgs/msg/CameraInfo"
    kw: dict[str, Any] = dict(header=header(fields["stamp"]), height=480, width=640,
                              distortion_model="plumb_bob", binning_x=0, binning_y=0,
                              roi=T["sensor_msgs/msg/RegionOfInterest"](
                                  x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
    if ros1:
        kw.update(D=np.zeros(5), K=np.zeros(9), R=np.zeros(9), P=np.zeros(12))
    else:
        kw.update(d=np.zeros(5), k=np.zeros(9), r=np.zeros(9), p=np.zeros(12))
    return T[typ](**kw)


def write_ros2(folder: Path, storage: str = "mcap", n_ticks: int = 300,
               until: int | None = None, after: int | None = None,
               custom: dict[str, str] | None = None) -> Path:
    """A rosbag2 bag folder written by rosbags (storage "mcap" or "sqlite3"); `until` /
    `after` keep only the messages before / from that log time (the parts of a split bag)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(folder, version=9, storage_plugin=plugin) as w:
        for key, value in (custom or {}).items():
            w.set_custom_data(key, value)
        conns = {topic: w.add_connection(topic, typ, typestore=store)
                 for topic, typ in TYPES.items()}
        for topic, t, fields in messages(n_ticks):
            if (until is not None and t >= until) or (after is not None and t < after):
                continue
            w.write(conns[topic], t, store.serialize_cdr(build(store, topic, fields, False),
                                                         TYPES[topic]))
    return folder


def write_split(folder: Path, storage: str = "mcap", n_ticks: int = 300) -> Path:
    """One session split in two storage files, listed in order by one metadata.yaml."""
    import yaml

    cut = T0 + (n_ticks // 3) * 10_000_000
    parts = [write_ros2(folder.parent / f"{folder.name}.part{i}", storage, n_ticks,
                        until=cut if i == 0 else None, after=cut if i == 1 else None)
             for i in range(2)]
    folder.mkdir()
    metas = [yaml.safe_load((p / "metadata.yaml").read_text()) for p in parts]
    info = metas[0]["rosbag2_bagfile_information"]
    ext = ".mcap" if storage == "mcap" else ".db3"
    names = [f"{folder.name}_{i}{ext}" for i in range(2)]
    for i, p in enumerate(parts):
        (f,) = [x for x in p.iterdir() if x.suffix == ext]
        shutil.move(str(f), folder / names[i])
        shutil.rmtree(p)
    info["relative_file_paths"] = names
    info["files"] = [{"path": n, "starting_time": {"nanoseconds_since_epoch": T0},
                      "duration": {"nanoseconds": 0}, "message_count": 0} for n in names]
    second = metas[1]["rosbag2_bagfile_information"]
    info["message_count"] += second["message_count"]
    for a, b in zip(info["topics_with_message_count"], second["topics_with_message_count"],
                    strict=True):
        a["message_count"] += b["message_count"]
    (folder / "metadata.yaml").write_text(yaml.safe_dump(metas[0]))
    return folder


def write_humble(folder: Path, n_ticks: int = 300) -> Path:
    """A bag folder as ROS 2 Humble's `ros2 bag record` leaves it: SQLite3 storage of
    schema version 3, no message definitions anywhere, metadata.yaml version 5."""
    store = typestore()
    folder.mkdir()
    db = folder / f"{folder.name}_0.db3"
    con = sqlite3.connect(db)
    con.executescript("""
        CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
        INSERT INTO schema VALUES (3, 'humble');
        CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL,
                              metadata TEXT NOT NULL);
        CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
                            serialization_format TEXT NOT NULL,
                            offered_qos_profiles TEXT NOT NULL);
        CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
                              timestamp INTEGER NOT NULL, data BLOB NOT NULL);
    """)
    ids = {topic: i + 1 for i, topic in enumerate(TYPES)}
    con.executemany("INSERT INTO topics VALUES (?, ?, ?, 'cdr', '')",
                    [(ids[t], t, typ) for t, typ in TYPES.items()])
    counts = dict.fromkeys(TYPES, 0)
    rows = []
    for topic, t, fields in messages(n_ticks):
        counts[topic] += 1
        rows.append((ids[topic], t, bytes(store.serialize_cdr(build(store, topic, fields, False),
                                                              TYPES[topic]))))
    con.executemany("INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)", rows)
    con.commit()
    con.close()
    topics = "".join(
        f"    - topic_metadata:\n        name: {t}\n        type: {typ}\n"
        f"        serialization_format: cdr\n        offered_qos_profiles: ''\n"
        f"      message_count: {counts[t]}\n" for t, typ in TYPES.items())
    (folder / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n"
        f"  duration:\n    nanoseconds: {n_ticks * 10_000_000}\n"
        f"  starting_time:\n    nanoseconds_since_epoch: {T0}\n"
        f"  message_count: {len(rows)}\n  topics_with_message_count:\n{topics}"
        "  compression_format: ''\n  compression_mode: ''\n"
        f"  relative_file_paths:\n    - {db.name}\n  files: []\n")
    return folder


def write_ros1(path: Path, n_ticks: int = 300) -> Path:
    """A ROS 1 bag (rosbags' writer: chunked, indexed, with the message definitions)."""
    from rosbags.rosbag1 import Writer

    store = typestore(ros1=True)
    with Writer(path) as w:
        conns = {topic: w.add_connection(topic, typ, typestore=store)
                 for topic, typ in TYPES.items()}
        for topic, t, fields in messages(n_ticks):
            w.write(conns[topic], t, store.serialize_ros1(build(store, topic, fields, True),
                                                          TYPES[topic]))
    return path


FLOAT64_IDL = """\
================================================================================
IDL: std_msgs/msg/Float64
module std_msgs {
  module msg {
    struct Float64 {
      double data;
    };
  };
};
"""


def write_mcap(path: Path, ros1: bool, n_ticks: int = 300) -> Path:
    """The session as one MCAP file written with the mcap writer: ROS 1 messages with
    `ros1msg` schemas (what `mcap convert` makes of a ROS 1 bag), or CDR with `ros2msg`
    schemas and alpha's schema as `ros2idl` (as rosbag2 stores IDL-defined types)."""
    from mcap.writer import Writer

    store = typestore(ros1)
    with open(path, "wb") as f:
        w = Writer(f)
        w.start("ros1" if ros1 else "ros2", "test")
        channels = {}
        for topic, typ in TYPES.items():
            if not ros1 and typ == "std_msgs/msg/Float64":
                sid = w.register_schema(typ, "ros2idl", FLOAT64_IDL.encode())
            else:
                text = store.generate_msgdef(typ, ros_version=1 if ros1 else 2)[0]
                sid = w.register_schema(typ.replace("/msg/", "/") if ros1 else typ,
                                        "ros1msg" if ros1 else "ros2msg", text.encode())
            channels[topic] = w.register_channel(topic, "ros1" if ros1 else "cdr", sid)
        for topic, t, fields in messages(n_ticks):
            msg = build(store, topic, fields, ros1)
            data = store.serialize_ros1(msg, TYPES[topic]) if ros1 else \
                store.serialize_cdr(msg, TYPES[topic])
            w.add_message(channels[topic], t, bytes(data), t)
        w.finish()
    return path
