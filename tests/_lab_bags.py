"""A lab's own recordings, in layouts sbc's authors did not write, with rosbags' writers.

One trial of three approaches at a 100 Hz control cycle: approach 0 reaches
its bolt (success), approach 1 stalls 11 mm from its bolt, approach 2 is
given up half-way; between approaches the arm goes back to the start for
1 s (ticks without an approach). The layouts:

- `pose`: the tool flange pose as `geometry_msgs/PoseStamped` (the tip is
  12 cm along the flange's z axis), the operator's command as `sensor_msgs/Joy`
  (axes 0-2, 0.1 m/s per unit, base axes), the assistance command as
  `TwistStamped`, alpha as `Float64` (published last in each cycle), the
  target as `PointStamped` on change, trial events as JSON in a `String`
  (`{"event": "approach_start", "bolt": 1}`, `{"event": "approach_end",
  "outcome": "stall"}`), the trial's labels as JSON in a `String`, and a
  camera-info topic no mapping needs;
- `tf`: the same without the flange pose: the arm on `/tf`
  (base_link -> link_6, 100 Hz) and `/tf_static` (link_6 -> tool_frame), and
  a camera node on `/tf` too (world -> camera_link -> camera_optical, 30 Hz);
- `both`: the pose layout with the tf tree as well (the same motion twice);
- `mm`: the pose layout as a ROS 1 bag with positions in mm and the
  assistance command in mm/s.

`write(path, layout, storage)` writes one ("mcap" or "sqlite3" for ROS 2
bag folders; the `mm` layout is always a ROS 1 `.bag`). Used by
tests/test_inspect.py, tests/test_tf.py, tests/test_segmentation.py and the
walkthrough of docs/mapping.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

T0 = 1_700_000_000 * 10**9
CYCLE = 10_000_000  # ns
START = np.array([0.30, 0.0, 0.15])
BOLTS = (np.array([0.45, -0.10, 0.05]), np.array([0.45, 0.0, 0.05]),
         np.array([0.45, 0.10, 0.05]))
OUTCOMES = ("success", "stall", "giveup")
TOOL = np.array([0.0, 0.0, 0.12])
"""The tool tip in the flange's (link_6's) frame."""
TOOL_ROTATION = Rotation.from_euler("x", 90, degrees=True)
"""tool_frame's orientation in link_6 (does not move the tip)."""
LABELS = {"participant": "P07", "condition": "slow-visual", "policy": "bell", "trial": 3,
          "session_kind": "experiment"}
JOY_SCALE = 0.1
"""m/s per unit of a Joy axis."""

POSE_MAPPING = '''[clock]
topic = "/arbitration/alpha"

[frames.joy]
scale = 0.1

[quantities.human_input]
topic = "/operator/joy"
field = ["axes[0]", "axes[1]", "axes[2]"]
frame = "joy"
stamp = "header.stamp"

[quantities.robot_input]
topic = "/assist/cmd"
field = "twist.linear"
stamp = "header.stamp"

[quantities.alpha]
topic = "/arbitration/alpha"
field = "data"

[quantities.tip]
topic = "/arm/flange_pose"
field = "pose.position"
orientation = "pose.orientation"
tool_offset = [0.0, 0.0, 0.12]
stamp = "header.stamp"

[quantities.true_target]
topic = "/task/target"
field = "point"

[approach]
topic = "/trial/events"
start = "approach_start"
end = "approach_end"
json = true

[metadata]
participant = { topic = "/trial/info", json = "participant" }
condition = { topic = "/trial/info", json = "condition" }
policy = { topic = "/trial/info", json = "policy" }
'''
"""A mapping of the `pose` layout, written by hand."""

TF_MAPPING = POSE_MAPPING.replace('''topic = "/arm/flange_pose"
field = "pose.position"
orientation = "pose.orientation"
tool_offset = [0.0, 0.0, 0.12]
stamp = "header.stamp"''', 'tf = "base_link -> tool_frame"')
"""The same for the `tf` layout: the tool frame's origin is the tip."""

TOPICS = {
    "/arm/flange_pose": "geometry_msgs/msg/PoseStamped",
    "/operator/joy": "sensor_msgs/msg/Joy",
    "/assist/cmd": "geometry_msgs/msg/TwistStamped",
    "/arbitration/alpha": "std_msgs/msg/Float64",
    "/task/target": "geometry_msgs/msg/PointStamped",
    "/trial/events": "std_msgs/msg/String",
    "/trial/info": "std_msgs/msg/String",
    "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
}


def _path(k: int) -> tuple[list[np.ndarray], int, int]:
    """Tip positions of approach k (one per cycle) and the cycles of its start and end."""
    bolt = BOLTS[k]
    if OUTCOMES[k] == "success":
        goal, speed, hold = bolt, 0.08, 30
    elif OUTCOMES[k] == "stall":
        goal, speed, hold = bolt + np.array([-0.011, 0.0, 0.0]), 0.08, 150
    else:
        goal, speed, hold = START + 0.5 * (bolt - START), 0.03, 80
    out, p = [], START.copy()
    while np.linalg.norm(goal - p) > 1e-9:
        step = goal - p
        n = float(np.linalg.norm(step))
        p = p + step * min(1.0, speed * CYCLE / 1e9 / n)
        out.append(p.copy())
    out += [goal.copy()] * hold
    return out, 0, len(out) - 1


def cycles() -> Iterator[dict[str, Any]]:
    """Every control cycle: time, tip, target, velocities, alpha and the events in it."""
    k_cycle = 0
    for k in range(3):
        path, _, last = _path(k)
        tip_prev = START.copy()
        for j, tip in enumerate(path):
            m = (tip - tip_prev) / (CYCLE / 1e9)
            tip_prev = tip
            alpha = 0.3 + 0.25 * math.sin(k_cycle / 17.0)
            to = BOLTS[k] - tip
            y = 0.05 * to / (np.linalg.norm(to) or 1.0)
            x = (m - alpha * y) / (1.0 - alpha)
            events = []
            if j == 0:
                events.append({"event": "approach_start", "bolt": k + 1})
            if j == last:
                events.append({"event": "approach_end", "bolt": k + 1, "outcome": OUTCOMES[k]})
            yield {"t": T0 + k_cycle * CYCLE, "tip": tip, "target": BOLTS[k], "x": x, "y": y,
                   "alpha": alpha, "events": events, "new_target": j == 0}
            k_cycle += 1
        back = path[-1]
        for j in range(100):  # 1 s back to the start, no approach
            tip = back + (START - back) * (j + 1) / 100
            m = (tip - tip_prev) / (CYCLE / 1e9)
            tip_prev = tip
            yield {"t": T0 + k_cycle * CYCLE, "tip": tip, "target": BOLTS[k], "x": m,
                   "y": np.zeros(3), "alpha": 0.0, "events": [], "new_target": False}
            k_cycle += 1


def flange(c: dict[str, Any]) -> tuple[np.ndarray, Rotation]:
    """The flange (link_6) pose of a cycle: the tip minus R . TOOL, R turning slowly."""
    rot = Rotation.from_euler("xyz", [180.0, 10.0 * math.sin((c["t"] - T0) / 1.3e9),
                                      20.0 * math.cos((c["t"] - T0) / 2.1e9)], degrees=True)
    return c["tip"] - rot.apply(TOOL), rot


def messages(layout: str) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """(topic, log time, fields) of the trial in `layout`, in log-time order."""
    tf = layout in ("tf", "both")
    pose = layout != "tf"
    scale = 1000.0 if layout == "mm" else 1.0
    yield "/trial/info", T0 - 5_000_000, {"data": json.dumps(LABELS, sort_keys=True)}
    if tf:
        yield "/tf_static", T0 - 4_000_000, {"transforms": [
            ("link_6", "tool_frame", T0, TOOL, TOOL_ROTATION),
            ("camera_link", "camera_optical", T0, np.array([0.0, 0.02, 0.0]),
             Rotation.from_euler("zx", [-90, -90], degrees=True))]}
    for n, c in enumerate(cycles()):
        t = c["t"]
        for e in c["events"]:
            if e["event"] == "approach_start":
                yield "/trial/events", t, {"data": json.dumps(e)}
        if c["new_target"]:
            yield "/task/target", t + 50_000, {"stamp": t, "point": c["target"] * scale}
        p, rot = flange(c)
        if pose:
            yield "/arm/flange_pose", t + 200_000, {"stamp": t, "position": p * scale,
                                                    "orientation": rot.as_quat()}
        if tf:
            yield "/tf", t + 250_000, {"transforms": [("base_link", "link_6", t, p, rot)]}
            if n % 3 == 0:  # another node's frames on the same topic
                cam = Rotation.from_euler("z", 0.5 * n, degrees=True)
                yield "/tf", t + 260_000, {"transforms": [
                    ("world", "camera_link", t, np.array([1.0, 0.2 + 0.001 * n, 0.8]), cam)]}
        yield "/operator/joy", t + 300_000, {"stamp": t, "axes": c["x"] / JOY_SCALE}
        yield "/assist/cmd", t + 500_000, {"stamp": t, "linear": c["y"] * scale}
        yield "/camera/camera_info", t + 700_000, {"stamp": t}
        yield "/arbitration/alpha", t + 1_000_000, {"data": c["alpha"]}
        for e in c["events"]:
            if e["event"] == "approach_end":
                yield "/trial/events", t + 1_500_000, {"data": json.dumps(e)}


def _store(ros1: bool) -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def _build(store: Any, topic: str, f: dict[str, Any], ros1: bool) -> Any:
    T = store.types
    typ = TOPICS[topic]

    def header(ns: int, frame: str = "base_link") -> Any:
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame,
                                        **({"seq": 0} if ros1 else {}))

    def v3(v: Any, kind: str = "geometry_msgs/msg/Vector3") -> Any:
        return T[kind](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(r: Rotation) -> Any:
        x, y, z, w = r.as_quat()
        return T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)

    if typ == "std_msgs/msg/String":
        return T[typ](data=f["data"])
    if typ == "std_msgs/msg/Float64":
        return T[typ](data=float(f["data"]))
    if typ == "geometry_msgs/msg/PointStamped":
        return T[typ](header=header(f["stamp"]), point=v3(f["point"], "geometry_msgs/msg/Point"))
    if typ == "geometry_msgs/msg/PoseStamped":
        x, y, z, w = f["orientation"]
        return T[typ](header=header(f["stamp"]), pose=T["geometry_msgs/msg/Pose"](
            position=v3(f["position"], "geometry_msgs/msg/Point"),
            orientation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)))
    if typ == "geometry_msgs/msg/TwistStamped":
        return T[typ](header=header(f["stamp"]), twist=T["geometry_msgs/msg/Twist"](
            linear=v3(f["linear"]), angular=v3((0.0, 0.0, 0.0))))
    if typ == "sensor_msgs/msg/Joy":
        return T[typ](header=header(f["stamp"], "joy"),
                      axes=np.asarray(f["axes"], dtype=np.float32),
                      buttons=np.zeros(2, dtype=np.int32))
    if typ == "tf2_msgs/msg/TFMessage":
        return T[typ](transforms=[T["geometry_msgs/msg/TransformStamped"](
            header=header(ns, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](translation=v3(p), rotation=quat(r)))
            for parent, child, ns, p, r in f["transforms"]])
    assert typ == "sensor_msgs/msg/CameraInfo"
    kw: dict[str, Any] = dict(
        header=header(f["stamp"], "camera_optical"), height=480, width=640,
        distortion_model="plumb_bob", binning_x=0, binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                  do_rectify=False))
    z = {n: np.zeros(k) for n, k in (("d", 5), ("k", 9), ("r", 9), ("p", 12))}
    kw.update({n.upper(): v for n, v in z.items()} if ros1 else z)
    return T[typ](**kw)


def _used(layout: str) -> dict[str, str]:
    skip = {"/tf", "/tf_static"} if layout in ("pose", "mm") else \
        {"/arm/flange_pose"} if layout == "tf" else set()
    return {t: typ for t, typ in TOPICS.items() if t not in skip}


def write(path: Path, layout: str = "pose", storage: str = "mcap") -> Path:
    """The trial in `layout` at `path`: a ROS 2 bag folder (storage "mcap" or "sqlite3")
    or, for the `mm` layout, a ROS 1 `.bag` file."""
    ros1 = layout == "mm"
    store = _store(ros1)
    topics = _used(layout)
    if ros1:
        from rosbags.rosbag1 import Writer as Ros1Writer

        with Ros1Writer(path) as w1:
            conns = {t: w1.add_connection(t, typ, typestore=store) for t, typ in topics.items()}
            for topic, t, f in messages(layout):
                w1.write(conns[topic], t, store.serialize_ros1(_build(store, topic, f, True),
                                                               topics[topic]))
        return path
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {t: w.add_connection(t, typ, typestore=store) for t, typ in topics.items()}
        for topic, t, f in messages(layout):
            w.write(conns[topic], t, store.serialize_cdr(_build(store, topic, f, False),
                                                         topics[topic]))
    return path
