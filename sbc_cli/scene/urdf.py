"""The Kinova MICO 6-DOF arm as URDF text of primitive shapes, and its DH kinematics.

This module owns the arm's description: the joint chain of docs/model.md §9 (origins,
axes, limits, masses), capsule-like cylinder geometry between the joints, a
fixed end-effector frame and a fixed screwdriver whose tip frame is the point
that approaches the bolt heads. `dh_forward` is the same arm from Kinova's DH
sheet, written independently of the URDF so a test can hold one against the
other. Pure text and numpy; it must not import pybullet or touch files.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "JOINT_NAMES",
    "LINK_NAMES",
    "EE_LINK",
    "TOOL_LINK",
    "TIP_LINK",
    "JOINT_LOWER",
    "JOINT_UPPER",
    "JOINT_SPEED",
    "JOINT_EFFORT",
    "mico_urdf",
    "dh_forward",
    "chain_origins",
]

_PI = math.pi

# docs/model.md §9: joint origins (xyz, rpy) in the parent link frame; every axis is z.
_JOINTS: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.0, 0.15675), (0.0, _PI, 0.0)),
    ((0.0, 0.0016, -0.11875), (-_PI / 2, 0.0, _PI)),
    ((0.0, -0.2900, 0.0), (0.0, _PI, 0.0)),
    ((0.0, 0.1231, -0.0086), (-_PI / 2, 0.0, _PI)),
    ((0.0, -0.03703, -0.06414), (_PI / 3, 0.0, _PI)),
    ((0.0, -0.03703, -0.06414), (_PI / 3, 0.0, _PI)),
)
# docs/model.md §9: the fixed end-effector frame in link 6.
_EE_ORIGIN: tuple[tuple[float, float, float], tuple[float, float, float]] = (
    (0.0, 0.0, -0.16),
    (_PI, 0.0, _PI / 2),
)

JOINT_NAMES: tuple[str, ...] = tuple(f"joint_{i}" for i in range(1, 7))
"""The six revolute joints, in chain order."""
EE_LINK = "end_effector"
"""Fixed end-effector frame (docs/model.md §9); its +z axis is the approach axis."""
TOOL_LINK = "screwdriver"
"""The screwdriver body, fixed at the end effector."""
TIP_LINK = "tool_tip"
"""The screwdriver tip frame, `tool_length` along the end effector's +z."""
LINK_NAMES: tuple[str, ...] = (
    "base",
    *(f"link_{i}" for i in range(1, 7)),
    EE_LINK,
    TOOL_LINK,
    TIP_LINK,
)
"""Every link, root first, in URDF order."""

_INF = math.inf
# docs/model.md §9 limits; joints 1, 4, 5, 6 are continuous.
JOINT_LOWER: tuple[float, ...] = (-_INF, 0.8727, 0.6109, -_INF, -_INF, -_INF)
"""Lower position limits (rad), -inf for continuous joints (docs/model.md §9)."""
JOINT_UPPER: tuple[float, ...] = (_INF, 5.4105, 5.6723, _INF, _INF, _INF)
"""Upper position limits (rad), +inf for continuous joints (docs/model.md §9)."""
JOINT_SPEED: tuple[float, ...] = (0.63, 0.63, 0.63, 0.84, 0.84, 0.84)
"""Joint speed limits (rad/s), the MICO sheet via docs/model.md §9."""
# Our choice: about the MICO actuators' peak torques (large 30 N m for 1-3,
# small 6.8 N m for 4-6), enough for position control against gravity.
JOINT_EFFORT: tuple[float, ...] = (30.0, 30.0, 30.0, 6.8, 6.8, 6.8)
"""Joint torque limits (N m) used by dynamic-mode position control."""

# docs/model.md §9 masses (kg); link 6 is the wrist-hand segment that carries the
# two-finger hand. The end-effector frame, the screwdriver and its tip are
# our choice (a 0.1 kg screwdriver; frames get a token 1 g so pybullet does
# not default them to 1 kg).
_MASS = {
    "base": 0.468,
    "link_1": 0.748,
    "link_2": 0.860,
    "link_3": 0.606,
    "link_4": 0.426,
    "link_5": 0.426,
    "link_6": 0.78,
    EE_LINK: 0.001,
    TOOL_LINK: 0.10,
    TIP_LINK: 0.001,
}
# Our choice: arm tube radii (m), roughly the MICO's 8 cm / 6 cm tubes.
_R_BIG = 0.040
_R_SMALL = 0.030
_R_TOOL = 0.006

_RGBA = {
    "carbon": "0.15 0.15 0.17 1",
    "ring": "0.75 0.75 0.78 1",
    "tool": "0.85 0.65 0.10 1",
    "tip": "0.80 0.10 0.10 1",
}


def chain_origins(tool_length: float) -> tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]:
    """The chain's joint origins (xyz, rpy) as the URDF text states them, root first.

    Six revolute joints (axis z) and then the fixed end-effector and tool-tip
    offsets, each value rounded as `mico_urdf` prints it, so a kinematics
    built from them is the very arm PyBullet loads.
    """
    def rounded(v: Sequence[float]) -> tuple[float, ...]:
        return tuple(float(f"{x:.9g}") for x in v)

    fixed = (_EE_ORIGIN, ((0.0, 0.0, tool_length), (0.0, 0.0, 0.0)))
    return tuple((rounded(xyz), rounded(rpy)) for xyz, rpy in (*_JOINTS, *fixed))


def _fmt(v: Sequence[float] | np.ndarray) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _segment_pose(p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, tuple[float, float, float]]:
    """Midpoint and rpy that put a z-aligned cylinder between two points."""
    d = p1 - p0
    pitch = math.atan2(math.hypot(d[0], d[1]), d[2])
    yaw = math.atan2(d[1], d[0])
    return (p0 + p1) / 2, (0.0, pitch, yaw)


def _cylinder(
    xyz: Sequence[float] | np.ndarray,
    rpy: Sequence[float],
    radius: float,
    length: float,
    material: str,
) -> str:
    geom = f'<geometry><cylinder radius="{radius:.9g}" length="{length:.9g}"/></geometry>'
    origin = f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>'
    return (
        f'    <visual>{origin}{geom}<material name="{material}"/></visual>\n'
        f"    <collision>{origin}{geom}</collision>\n"
    )


def _inertial(mass: float, com: Sequence[float] | np.ndarray, radius: float, length: float) -> str:
    # Solid cylinder about its centre; the axis is taken as z, which is
    # close enough for a headless scene (plausible, not identified).
    ixx = mass * (3 * radius**2 + length**2) / 12
    izz = mass * radius**2 / 2
    return (
        f'    <inertial><origin xyz="{_fmt(com)}" rpy="0 0 0"/><mass value="{mass:.9g}"/>'
        f'<inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{ixx:.6g}" iyz="0" izz="{izz:.6g}"/>'
        f"</inertial>\n"
    )


def _link(name: str, body: str) -> str:
    return f'  <link name="{name}">\n{body}  </link>\n'


def mico_urdf(tool_length: float) -> str:
    """URDF XML of the MICO arm, its end effector and a screwdriver.

    Args:
        tool_length: Distance (m) from the end-effector frame to the tool tip
            along the end effector's approach axis (+z).

    Returns:
        The URDF document as text.
    """
    if not tool_length > 0:
        raise ValueError(f"tool_length must be > 0, got {tool_length}")
    parts = ['<?xml version="1.0"?>\n<robot name="kinova_mico">\n']
    parts += [f'  <material name="{k}"><color rgba="{v}"/></material>\n' for k, v in _RGBA.items()]

    # Each link draws a tube from its own joint to the next joint's origin,
    # plus a short ring along its joint axis (the actuator).
    child_origins = [np.array(xyz) for xyz, _ in _JOINTS[1:]] + [np.array(_EE_ORIGIN[0])]
    base_top = np.array(_JOINTS[0][0])
    base_mid, base_rpy = _segment_pose(np.zeros(3), base_top)
    body = _cylinder(base_mid, base_rpy, _R_BIG + 0.005, float(base_top[2]), "carbon")
    # The base's centre of mass stays at its frame: pybullet's IK takes the
    # base inertial frame for the base frame, so an offset here would shift
    # every IK solution by it.
    body += _inertial(_MASS["base"], (0.0, 0.0, 0.0), _R_BIG, float(base_top[2]))
    parts.append(_link("base", body))

    for i, end in enumerate(child_origins, start=1):
        name = f"link_{i}"
        radius = _R_BIG if i <= 3 else _R_SMALL
        mid, rpy = _segment_pose(np.zeros(3), end)
        length = float(np.linalg.norm(end))
        body = _cylinder(mid, rpy, radius * 0.8, length, "carbon")
        body += _cylinder((0, 0, 0), (0, 0, 0), radius, 2 * radius, "ring")
        body += _inertial(_MASS[name], mid, radius, length)
        parts.append(_link(name, body))

    ee_body = _inertial(_MASS[EE_LINK], (0, 0, 0), 0.01, 0.01)
    parts.append(_link(EE_LINK, ee_body))
    tool_body = _cylinder((0, 0, tool_length / 2), (0, 0, 0), _R_TOOL, tool_length, "tool")
    tool_body += _inertial(_MASS[TOOL_LINK], (0, 0, tool_length / 2), _R_TOOL, tool_length)
    parts.append(_link(TOOL_LINK, tool_body))
    tip_vis = '<visual><geometry><sphere radius="0.006"/></geometry><material name="tip"/></visual>'
    tip_body = f"    {tip_vis}\n" + _inertial(_MASS[TIP_LINK], (0, 0, 0), 0.005, 0.005)
    parts.append(_link(TIP_LINK, tip_body))

    parents = ["base", *(f"link_{i}" for i in range(1, 6))]
    for i, ((xyz, rpy), parent) in enumerate(zip(_JOINTS, parents, strict=True)):
        lo, hi = JOINT_LOWER[i], JOINT_UPPER[i]
        kind = "continuous" if math.isinf(lo) else "revolute"
        lim = f'effort="{JOINT_EFFORT[i]:g}" velocity="{JOINT_SPEED[i]:g}"'
        if kind == "revolute":
            lim = f'lower="{lo:.9g}" upper="{hi:.9g}" ' + lim
        parts.append(
            f'  <joint name="{JOINT_NAMES[i]}" type="{kind}">\n'
            f'    <parent link="{parent}"/><child link="link_{i + 1}"/>\n'
            f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/><axis xyz="0 0 1"/>\n'
            f"    <limit {lim}/>\n  </joint>\n"
        )
    fixed = (
        ("end_effector_joint", "link_6", EE_LINK, _EE_ORIGIN[0], _EE_ORIGIN[1]),
        ("screwdriver_joint", EE_LINK, TOOL_LINK, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ("tool_tip_joint", TOOL_LINK, TIP_LINK, (0.0, 0.0, tool_length), (0.0, 0.0, 0.0)),
    )
    for name, parent, child, xyz, rpy in fixed:
        parts.append(
            f'  <joint name="{name}" type="fixed">\n'
            f'    <parent link="{parent}"/><child link="{child}"/>\n'
            f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>\n  </joint>\n'
        )
    parts.append("</robot>\n")
    return "".join(parts)


# Kinova "DH Parameters of Mico" v1.0.1 (docs/model.md §9), classic DH.
_D1, _D2, _D3, _D4, _D5, _D6, _E2 = 0.2755, 0.2900, 0.1233, 0.0741, 0.0741, 0.1600, 0.0070
_AA = math.radians(30.0)  # half the 60-degree wrist angle
_D4B = _D3 + math.sin(_AA) / math.sin(2 * _AA) * _D4
_D5B = math.sin(_AA) / math.sin(2 * _AA) * (_D4 + _D5)
_D6B = math.sin(_AA) / math.sin(2 * _AA) * _D5 + _D6
# Rows: (alpha, a, d); theta_i = sign_i * q_i + offset_i maps the Kinova (and
# URDF) joint angles to the DH angles, as on the sheet.
_DH = (
    (_PI / 2, 0.0, _D1),
    (_PI, _D2, 0.0),
    (_PI / 2, 0.0, -_E2),
    (2 * _AA, 0.0, -_D4B),
    (2 * _AA, 0.0, -_D5B),
    (_PI, 0.0, -_D6B),
)
_THETA_SIGN = (-1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
_THETA_OFFSET = (0.0, -_PI / 2, _PI / 2, 0.0, -_PI, _PI / 2)


def _dh(theta: float, alpha: float, a: float, d: float) -> np.ndarray:
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_forward(q: Sequence[float] | np.ndarray) -> np.ndarray:
    """End-effector pose in the base frame from Kinova's DH table.

    Args:
        q: Six joint angles (rad) in the Kinova/URDF convention.

    Returns:
        4x4 homogeneous transform of the DH end-effector frame.
    """
    qa = np.asarray(q, dtype=float)
    if qa.shape != (6,):
        raise ValueError(f"q must have 6 joint angles, got shape {qa.shape}")
    t = np.eye(4)
    for qi, sign, off, (alpha, a, d) in zip(qa, _THETA_SIGN, _THETA_OFFSET, _DH, strict=True):
        t = t @ _dh(sign * float(qi) + off, alpha, a, d)
    return t
