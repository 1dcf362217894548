"""Writing experiment trials as ROS 2 bags (MCAP, CDR) in one lab's topic layout.

sbc's sample experiment (sample_logs/experiment/) is stored the way a lab's
own software would record it with `ros2 bag record -s mcap`, not in sbc's
format, so that reading it exercises the mapping path end to end. The
layout (`TOPICS`) is a CRTK-style one: the arm's measured tool pose, the
haptic device's measured twist in its own frame, the arbitration node's
alpha and robot twist, the task's goal and nominal goal, approach events as
strings ("approach_start bolt=3" / "approach_end bolt=3 success") and the
trial's labels as JSON in a String. `sample_logs/experiment/mapping.toml`
reads it back. Every message carries the control cycle's time in its header
and alpha, published last in each cycle, is the control clock.

This module owns that layout and the writing (atomically); it knows nothing
about how the trial was produced.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from mcap_ros2.writer import Writer
from numpy.typing import NDArray

from sbc_cli.files.atomic import AtomicFile
from sbc_cli.recordings.ros2 import MSGDEFS

__all__ = ["TOPICS", "DEVICE_ROTATION", "TrialRecord", "rounded", "write_trial_bag"]

Array = NDArray[np.float64]

TOPICS: dict[str, tuple[str, str]] = {
    "tool_pose": ("/arm/measured_cp", "geometry_msgs/msg/PoseStamped"),
    "device_twist": ("/device/measured_cv", "geometry_msgs/msg/TwistStamped"),
    "robot_twist": ("/arbitration/robot_cv", "geometry_msgs/msg/TwistStamped"),
    "alpha": ("/arbitration/alpha", "std_msgs/msg/Float64"),
    "goal": ("/task/goal", "geometry_msgs/msg/PointStamped"),
    "nominal_goal": ("/task/nominal_goal", "geometry_msgs/msg/PointStamped"),
    "events": ("/task/events", "std_msgs/msg/String"),
    "info": ("/experiment/info", "std_msgs/msg/String"),
}
"""Role -> (topic, ROS 2 type) of the layout."""

DEVICE_ROTATION = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
"""Device axes in base coordinates (columns): the device's x is base +y, its y base -x
(the stylus set up beside the robot, turned 90 degrees; mapping rpy_deg = [0, 0, 90])."""

TOOL_DOWN = (1.0, 0.0, 0.0, 0.0)
"""The tool flange's orientation (x, y, z, w): its z axis points down."""

_T0 = 1_700_000_000 * 10**9


@dataclass
class TrialRecord:
    """One trial's per-step data in the base frame (m, m/s), at the control rate.

    Attributes:
        t: seconds of each control cycle since the trial started, (N,).
        tip, x, y: tool tip, human input, robot input, (N, 3).
        alpha: arbitration weight, (N,).
        true, nominal: true and nominal target of each step, (N, 3).
        approaches: (first step, last step, bolt, outcome) of each approach.
        labels: the trial's labels, published as JSON on the info topic.
        tool_length: tip below the tool flange, m.
    """

    t: Array
    tip: Array
    x: Array
    y: Array
    alpha: Array
    true: Array
    nominal: Array
    approaches: list[tuple[int, int, int, str]]
    labels: dict[str, Any] = field(default_factory=dict)
    tool_length: float = 0.12


class _BagWriter(Writer):
    """mcap_ros2's CDR writer, without the optional per-message index records.

    MCAP's message indexes only speed up seeking inside a chunk; readers find
    every message through the chunk indexes, which are kept. Leaving them out
    makes the sample bags 40 % smaller (measured: 167 -> 102 bytes per control
    step).
    """

    def __init__(self, output: Any):
        self._writer = McapWriter(output=output, compression=CompressionType.ZSTD,
                                  index_types=IndexType.ALL & ~IndexType.MESSAGE)
        self._encoders = {}
        self._channel_ids = {}
        self._writer.start(profile="ros2", library="sbc sample bags (mcap-ros2-support)")
        self._finished = False


def rounded(rec: TrialRecord, position_step: float = 2.0**-16,
            velocity_step: float = 2.0**-20) -> TrialRecord:
    """The record at a recorder's resolution: positions to ~15 um, inputs to ~1 um/s.

    Binary steps leave the low mantissa bits zero, so the sample compresses
    (~30 % smaller); both steps are far below anything the measures resolve.
    """
    def snap(a: Array, step: float) -> Array:
        return np.round(np.asarray(a) / step) * step

    return dataclasses.replace(rec, tip=snap(rec.tip, position_step),
                               x=snap(rec.x, velocity_step), y=snap(rec.y, velocity_step),
                               alpha=snap(rec.alpha, velocity_step))


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def _v3(v: Any) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _messages(rec: TrialRecord, roles: set[str], start_ns: int
              ) -> list[tuple[int, str, dict[str, Any]]]:
    """(log time, role, message) of every message of the trial."""
    out: list[tuple[int, str, dict[str, Any]]] = []
    zero = _v3((0.0, 0.0, 0.0))
    q = dict(zip("xyzw", TOOL_DOWN, strict=True))
    device = rec.x @ DEVICE_ROTATION  # base -> device: R^T x, as rows
    cycles = start_ns + np.round(rec.t * 1e9).astype(np.int64)
    out.append((int(cycles[0]) - 1_000_000, "info", {"data": json.dumps(rec.labels,
                                                                        sort_keys=True)}))
    last_goal: tuple[float, ...] | None = None
    last_nominal: tuple[float, ...] | None = None
    events = {first: f"approach_start bolt={bolt}" for first, _, bolt, _ in rec.approaches}
    ends = {last: f"approach_end bolt={bolt} {outcome}" for _, last, bolt, outcome in
            rec.approaches}
    for k, ns in enumerate(cycles.tolist()):
        head = {"stamp": _stamp(ns), "frame_id": "base"}
        goal, nominal = tuple(rec.true[k]), tuple(rec.nominal[k])
        if goal != last_goal:
            out.append((ns, "goal", {"header": head, "point": _v3(goal)}))
            last_goal = goal
        if nominal != last_nominal:
            out.append((ns, "nominal_goal", {"header": head, "point": _v3(nominal)}))
            last_nominal = nominal
        if k in events:
            out.append((ns, "events", {"data": events[k]}))
        flange = rec.tip[k] + np.array([0.0, 0.0, rec.tool_length])
        out.append((ns + 200_000, "tool_pose", {"header": head, "pose": {
            "position": _v3(flange), "orientation": q}}))
        out.append((ns + 400_000, "device_twist", {
            "header": {"stamp": _stamp(ns), "frame_id": "device"},
            "twist": {"linear": _v3(device[k]), "angular": zero}}))
        out.append((ns + 600_000, "robot_twist", {"header": head, "twist": {
            "linear": _v3(rec.y[k]), "angular": zero}}))
        out.append((ns + 1_000_000, "alpha", {"data": float(rec.alpha[k])}))
        if k in ends:
            out.append((ns + 1_500_000, "events", {"data": ends[k]}))
    return [m for m in out if m[1] in roles]


def write_trial_bag(path: str | Path, rec: TrialRecord, roles: Sequence[str] = tuple(TOPICS),
                    metadata: dict[str, dict[str, str]] | None = None,
                    start_ns: int = _T0) -> Path:
    """Write one trial as a ROS 2 bag (zstd-compressed MCAP, CDR), atomically.

    Args:
        path: the bag file.
        rec: the trial.
        roles: which topics of `TOPICS` to record (leave some out for a partial bag).
        metadata: MCAP metadata records to add, name -> {key: value}.
        start_ns: wall-clock time of the trial's first cycle, ns.
    """
    p = Path(path)
    with AtomicFile(p, "wb") as fh:
        w = _BagWriter(fh.stream)
        schemas = {name: w.register_msgdef(name, text) for name, text in MSGDEFS.items()}
        for name, values in (metadata or {}).items():
            w.add_metadata(name, values)
        msgs = sorted(_messages(rec, set(roles), start_ns), key=lambda m: m[0])
        for seq, (ns, role, msg) in enumerate(msgs):
            topic, typ = TOPICS[role]
            w.write_message(topic, schemas[typ], msg, log_time=ns, publish_time=ns,
                            sequence=seq)
        w.finish()
    return p
