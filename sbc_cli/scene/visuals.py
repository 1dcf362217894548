"""The scene as coloured primitives, for viewers: the URDF's link tree and visuals, the bodies.

`urdf_model(text)` parses a URDF document into its link tree (each child
link's parent) and every link's visual shapes in that link's frame, so a
viewer draws the arm the URDF describes; `body_primitives` reads the visual
shapes of PyBullet bodies (pedestals, bolts) in the base frame. A
`Primitive` is plain data (kind, pose, full size, colour). This module
describes what the scene looks like; it must not move the arm, know about
trials or logs, or write files.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["Primitive", "Joint", "UrdfModel", "urdf_model", "body_primitives", "mico_visuals"]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class Primitive:
    """One shape: `kind` cube, sphere or cylinder (z-aligned, centred), full size in m."""

    kind: str
    position: Vec3
    quaternion: Quat  # xyzw
    size: Vec3  # cube: x, y, z; sphere: three diameters; cylinder: diameter, diameter, length
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Joint:
    """One URDF joint: the child link's frame is origin * rotation(axis, q) in the parent's."""

    name: str
    kind: str  # revolute, continuous, prismatic, fixed, ...
    parent: str
    child: str
    position: Vec3  # origin xyz
    quaternion: Quat  # origin rpy as xyzw
    axis: Vec3


@dataclass(frozen=True)
class UrdfModel:
    """A URDF's link tree, joints and visuals."""

    root: str
    joints: tuple[Joint, ...]  # in the URDF's order
    visuals: dict[str, tuple[Primitive, ...]]  # link -> its shapes in the link frame

    @property
    def parents(self) -> dict[str, str]:
        """Child link -> parent link."""
        return {j.child: j.parent for j in self.joints}

    @property
    def moving(self) -> tuple[Joint, ...]:
        """The joints with a position variable (not fixed), in order."""
        return tuple(j for j in self.joints if j.kind != "fixed")


def _floats(text: str | None, n: int, default: float = 0.0) -> tuple[float, ...]:
    if not text:
        return (default,) * n
    values = tuple(float(v) for v in text.split())
    if len(values) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return values


def _origin(elem: ET.Element) -> tuple[Vec3, Quat]:
    origin = elem.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, 3)
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3)
    # URDF rpy are fixed-axis rotations about x, then y, then z.
    quat = Rotation.from_euler("xyz", rpy).as_quat()
    return (xyz[0], xyz[1], xyz[2]), (float(quat[0]), float(quat[1]), float(quat[2]),
                                      float(quat[3]))


def _visual(elem: ET.Element, materials: dict[str, tuple[float, ...]]) -> Primitive | None:
    geometry = elem.find("geometry")
    if geometry is None or len(geometry) == 0:
        return None
    shape = geometry[0]
    if shape.tag == "cylinder":
        r, length = float(shape.get("radius", 0)), float(shape.get("length", 0))
        kind, size = "cylinder", (2 * r, 2 * r, length)
    elif shape.tag == "sphere":
        r = float(shape.get("radius", 0))
        kind, size = "sphere", (2 * r, 2 * r, 2 * r)
    elif shape.tag == "box":
        sx, sy, sz = _floats(shape.get("size"), 3)
        kind, size = "cube", (sx, sy, sz)
    else:  # meshes are not drawn: the project's URDF has none
        return None
    rgba: tuple[float, ...] = (0.5, 0.5, 0.5, 1.0)
    material = elem.find("material")
    if material is not None:
        color = material.find("color")
        if color is not None:
            rgba = _floats(color.get("rgba"), 4, 1.0)
        else:
            rgba = materials.get(material.get("name", ""), rgba)
    pos, quat = _origin(elem)
    return Primitive(kind, pos, quat, size, (rgba[0], rgba[1], rgba[2], rgba[3]))


def urdf_model(text: str) -> UrdfModel:
    """Parse a URDF document's link tree and link visuals."""
    robot = ET.fromstring(text)
    materials = {}
    for m in robot.findall("material"):
        color = m.find("color")
        if color is not None:
            materials[m.get("name", "")] = _floats(color.get("rgba"), 4, 1.0)
    visuals: dict[str, tuple[Primitive, ...]] = {}
    for link in robot.findall("link"):
        shapes = (_visual(v, materials) for v in link.findall("visual"))
        visuals[link.get("name", "")] = tuple(p for p in shapes if p is not None)
    joints = []
    for joint in robot.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            raise ValueError(f"joint {joint.get('name')!r} lacks a parent or child link")
        axis = joint.find("axis")
        xyz, quat = _origin(joint)
        ax = _floats(axis.get("xyz") if axis is not None else "1 0 0", 3)
        joints.append(Joint(joint.get("name", ""), joint.get("type", "fixed"),
                            parent.get("link", ""), child.get("link", ""), xyz, quat,
                            (ax[0], ax[1], ax[2])))
    children = {j.child for j in joints}
    roots = [name for name in visuals if name not in children]
    if len(roots) != 1 or len(children) != len(joints):
        raise ValueError(f"a URDF tree has one root link and one parent per link; roots: {roots}")
    return UrdfModel(root=roots[0], joints=tuple(joints), visuals=visuals)


_PB_KIND = {3: "cube", 2: "sphere", 4: "cylinder"}  # pybullet GEOM_BOX, GEOM_SPHERE, GEOM_CYLINDER


def body_primitives(client_id: int, bodies: Sequence[int]) -> list[Primitive]:
    """The visual shapes of single-link PyBullet bodies, posed in the world (base) frame."""
    from sbc_cli.scene.bullet import pb

    out = []
    for body in bodies:
        pos, quat = pb.getBasePositionAndOrientation(body, physicsClientId=client_id)
        for shape in pb.getVisualShapeData(body, physicsClientId=client_id):
            kind = _PB_KIND.get(shape[2])
            if kind is None:
                continue
            dims = shape[3]
            if kind == "cube":  # pybullet reports a box's full extents
                size = (dims[0], dims[1], dims[2])
            elif kind == "sphere":
                size = (2 * dims[0],) * 3
            else:  # cylinder: (length, radius)
                size = (2 * dims[1], 2 * dims[1], dims[0])
            wpos, wquat = pb.multiplyTransforms(pos, quat, shape[5], shape[6])
            out.append(Primitive(kind, _v3(wpos), _q4(wquat), _v3(size), _q4(shape[7])))
    return out


def mico_visuals(scene: Any) -> tuple[UrdfModel, list[Primitive]]:
    """The MICO scene's arm (from its URDF) and its pedestals and bolts (from the world)."""
    from sbc_cli.scene.urdf import mico_urdf

    model = urdf_model(mico_urdf(scene.config.tool_length))
    return model, body_primitives(scene.client_id, [*scene.pedestals, *scene.bolt_bodies])


def _v3(v: Sequence[float] | np.ndarray) -> Vec3:
    return float(v[0]), float(v[1]), float(v[2])


def _q4(v: Sequence[float] | np.ndarray) -> tuple[float, float, float, float]:
    return float(v[0]), float(v[1]), float(v[2]), float(v[3])
