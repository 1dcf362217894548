"""Foxglove's 3D channels of a trial, in foxglove-sdk's own schemas and encoding.

`FoxgloveScene` turns the scene and one control step into foxglove-sdk
messages: the arm's tf tree (one `foxglove.FrameTransforms` per step, each
link's pose relative to its URDF parent, never a frame to itself), the arm's
link shapes from the URDF and the pedestals and bolts as a
`foxglove.SceneUpdate`, the nominal and true targets, and the tip with its
three commands (human x_t, robot y_t, final m_t) as arrows. The same message
objects go to an MCAP log (`McapChannels`, protobuf bytes from the SDK's
`encode()` on channels registered with the SDK's schemas) and to the live
WebSocket server (`sbc_cli.teleop.live`), so replay and live view cannot
drift apart. foxglove-sdk is the optional `teleop` extra; `sdk()` turns its
absence into a one-line error. This module owns the message layout; it must
not run the simulator or decide what is logged when.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from sbc_cli.errors import ConfigError
from sbc_cli.scene.visuals import Primitive, UrdfModel

__all__ = [
    "TF_TOPIC",
    "ARM_TOPIC",
    "SCENE_TOPIC",
    "COMMANDS_TOPIC",
    "TOPIC_SCHEMAS",
    "ARROW_SECONDS",
    "COLORS",
    "sdk",
    "FoxgloveScene",
    "McapChannels",
]

TF_TOPIC = "/tf"
ARM_TOPIC = "/sbc/arm"
SCENE_TOPIC = "/sbc/scene"
COMMANDS_TOPIC = "/sbc/commands"
TOPIC_SCHEMAS = {
    TF_TOPIC: "FrameTransforms",
    ARM_TOPIC: "SceneUpdate",
    SCENE_TOPIC: "SceneUpdate",
    COMMANDS_TOPIC: "SceneUpdate",
}
"""Each Foxglove topic and its foxglove-sdk message class (schema `foxglove.<name>`)."""

ARROW_SECONDS = 2.0
"""A command arrow is as long as the tip would move in this many seconds (our choice:
at the human's 25 mm/s a full input is a 5 cm arrow, visible beside a 1.6 cm bolt)."""

COLORS: dict[str, tuple[float, float, float, float]] = {
    "nominal": (1.0, 0.5, 0.0, 0.8),  # the robot's target: orange
    "true": (0.0, 0.8, 0.0, 0.8),  # the participant's target: green
    "tip": (0.8, 0.1, 0.1, 1.0),
    "x": (0.85, 0.2, 0.85, 1.0),  # human input: magenta
    "y": (0.1, 0.6, 0.95, 1.0),  # robot input: sky blue
    "m": (0.95, 0.85, 0.1, 1.0),  # final command: yellow
}
"""Viewer colours (our choice), shared by Foxglove and the live window."""


def sdk() -> ModuleType:
    """foxglove-sdk's `foxglove.messages`, or a one-line error naming the extra."""
    try:
        from foxglove import messages
    except ImportError:
        raise ConfigError("Foxglove output needs foxglove-sdk: pip install 'sbc[teleop]'"
                          ) from None
    return messages


def _stamp(fm: ModuleType, ns: int) -> Any:
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def fm_vec(fm: ModuleType, v: Sequence[float]) -> Any:
    """A foxglove Vector3."""
    return fm.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _color(fm: ModuleType, rgba: Sequence[float]) -> Any:
    return fm.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _pose(fm: ModuleType, pos: Sequence[float], quat: Sequence[float]) -> Any:
    return fm.Pose(position=fm.Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                   orientation=fm.Quaternion(x=float(quat[0]), y=float(quat[1]),
                                             z=float(quat[2]), w=float(quat[3])))


def _x_to(v: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (xyzw) turning +x onto the direction of v (identity for v = 0)."""
    n = float(np.linalg.norm(v))
    if n <= 0:
        return 0.0, 0.0, 0.0, 1.0
    u = v / n
    axis = np.array([0.0, -u[2], u[1]])  # x cross u
    s, c = float(np.linalg.norm(axis)), float(u[0])
    if s < 1e-12:
        return (0.0, 0.0, 0.0, 1.0) if c > 0 else (0.0, 0.0, 1.0, 0.0)
    half = math.atan2(s, c) / 2
    k = axis / s * math.sin(half)
    return float(k[0]), float(k[1]), float(k[2]), math.cos(half)


class FoxgloveScene:
    """Foxglove messages for one scene: an arm described by a URDF plus fixed bodies.

    Args:
        model: the arm's URDF tree and link visuals; its root is the world frame.
        environment: fixed shapes (pedestals, bolts) in the root frame.
    """

    def __init__(self, model: UrdfModel, environment: Sequence[Primitive] = ()):
        self.fm = sdk()
        self.model = model
        self.frame = model.root
        self.environment = tuple(environment)
        joints = model.joints
        self._origin_rot = Rotation.from_quat([j.quaternion for j in joints])
        self._origin_pos = [fm_vec(self.fm, j.position) for j in joints]
        self._axes = np.array([j.axis for j in joints], dtype=float)
        moving = [i for i, j in enumerate(joints) if j.kind != "fixed"]
        self._moving = np.array(moving, dtype=int)
        if any(joints[i].kind == "prismatic" for i in moving):
            raise ValueError("prismatic joints are not drawn (the MICO has none)")

    def transforms(self, ns: int, q: Any) -> Any:
        """The tf tree at one step from the joint positions q (rad), in URDF joint order.

        Each link is sent relative to its URDF parent: the joint's origin, then
        the rotation by q about the joint's axis (fixed joints: the origin).
        """
        fm = self.fm
        angles = np.zeros(len(self.model.joints))
        qa = np.asarray(q, dtype=float)
        if qa.shape != self._moving.shape:
            raise ValueError(f"expected {self._moving.size} joint positions, got {qa.shape}")
        angles[self._moving] = qa
        quats = (self._origin_rot * Rotation.from_rotvec(self._axes * angles[:, None])).as_quat()
        stamp = _stamp(fm, ns)
        return fm.FrameTransforms(transforms=[
            fm.FrameTransform(
                timestamp=stamp, parent_frame_id=j.parent, child_frame_id=j.child,
                translation=t,
                rotation=fm.Quaternion(x=float(r[0]), y=float(r[1]), z=float(r[2]),
                                       w=float(r[3])))
            for j, t, r in zip(self.model.joints, self._origin_pos, quats, strict=True)])

    def _entity(self, ns: int, frame: str, ident: str, shapes: Sequence[Primitive]) -> Any:
        fm = self.fm
        kinds: dict[str, list[Any]] = {"cubes": [], "spheres": [], "cylinders": []}
        for p in shapes:
            pose, size = _pose(fm, p.position, p.quaternion), fm.Vector3(
                x=p.size[0], y=p.size[1], z=p.size[2])
            color = _color(fm, p.rgba)
            if p.kind == "cube":
                kinds["cubes"].append(fm.CubePrimitive(pose=pose, size=size, color=color))
            elif p.kind == "sphere":
                kinds["spheres"].append(fm.SpherePrimitive(pose=pose, size=size, color=color))
            else:
                kinds["cylinders"].append(fm.CylinderPrimitive(
                    pose=pose, size=size, bottom_scale=1.0, top_scale=1.0, color=color))
        return fm.SceneEntity(timestamp=_stamp(fm, ns), frame_id=frame, id=ident,
                              frame_locked=True, **kinds)

    def arm(self, ns: int) -> Any:
        """The arm's link shapes (each in its own link frame) and the fixed bodies."""
        entities = [self._entity(ns, link, f"arm/{link}", shapes)
                    for link, shapes in self.model.visuals.items() if shapes]
        if self.environment:
            entities.append(self._entity(ns, self.frame, "environment", self.environment))
        return self.fm.SceneUpdate(entities=entities)

    def targets(self, ns: int, nominal: Any, true: Any) -> Any:
        """The robot's nominal target (orange) and the true target (green, larger)."""
        ident = (0.0, 0.0, 0.0, 1.0)
        shapes = [Primitive("sphere", _v(nominal), ident, (0.015,) * 3, COLORS["nominal"]),
                  Primitive("sphere", _v(true), ident, (0.025,) * 3, COLORS["true"])]
        return self.fm.SceneUpdate(entities=[self._entity(ns, self.frame, "targets", shapes)])

    def commands(self, ns: int, tip: Any, x: Any, y: Any, m: Any) -> Any:
        """Arrows from the tip for x_t, y_t and m_t, `ARROW_SECONDS` of motion long."""
        fm = self.fm
        arrows = []
        for name, v in (("x", x), ("y", y), ("m", m)):
            vec = np.asarray(v, dtype=float) * ARROW_SECONDS
            length = float(np.linalg.norm(vec))
            head = min(0.01, 0.4 * length)
            arrows.append(fm.ArrowPrimitive(
                pose=_pose(fm, _v(tip), _x_to(vec)), shaft_length=max(length - head, 0.0),
                shaft_diameter=0.003, head_length=head, head_diameter=0.008,
                color=_color(fm, COLORS[name])))
        tip_shape = self._entity(ns, self.frame, "tip", [Primitive(
            "sphere", _v(tip), (0.0, 0.0, 0.0, 1.0), (0.012,) * 3, COLORS["tip"])])
        cmd = fm.SceneEntity(timestamp=_stamp(fm, ns), frame_id=self.frame, id="commands",
                             frame_locked=True, arrows=arrows)
        return fm.SceneUpdate(entities=[tip_shape, cmd])


class McapChannels:
    """The Foxglove topics registered on an mcap `Writer` with foxglove-sdk's schemas."""

    def __init__(self, writer: Any, topics: Sequence[str]):
        fm = sdk()
        self._writer = writer
        self._ids: dict[str, int] = {}
        schema_ids: dict[str, int] = {}
        for topic in topics:
            name = TOPIC_SCHEMAS[topic]
            schema = getattr(fm, name).get_schema()
            if name not in schema_ids:
                schema_ids[name] = writer.register_schema(
                    name=schema.name, encoding=schema.encoding, data=bytes(schema.data))
            # The SDK's well-known schemas are protobuf descriptors; the messages
            # are the same encoding.
            self._ids[topic] = writer.register_channel(
                topic=topic, message_encoding=schema.encoding, schema_id=schema_ids[name])

    def write(self, topic: str, ns: int, message: Any, sequence: int) -> None:
        """Add one SDK message, encoded by the SDK, at log time ns."""
        self._writer.add_message(self._ids[topic], log_time=ns, data=message.encode(),
                                 publish_time=ns, sequence=sequence)


def _v(v: Any) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])
