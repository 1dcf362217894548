"""ROS 2 message definitions: the common ones as text, and what a broken one lacks.

rosbag2's MCAP storage stores each topic's type as a `ros2msg` schema: the
type's `.msg` text followed by every type it uses, each after a line of `=`
and a `MSG: pkg/Type` line. `MSGDEFS` holds that text for the standard
types sbc's sample bags use (so a bag can be written without ROS), and
`missing_dependencies` names the types a definition uses but does not
define, which is why a decoder fails on it. This module owns no reading and
no writing; it must not import mcap.
"""

from __future__ import annotations

import re

__all__ = ["DEPENDENCIES", "MSGDEFS", "PRIMITIVES", "definition", "missing_dependencies"]

PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring", "time", "duration",
})
"""Built-in field types of the ROS 2 .msg format."""

_SEP = "=" * 80 + "\n"
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
_VEC3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
_POSE = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
_TWIST = "MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular\n"


DEPENDENCIES: dict[str, str] = {
    "builtin_interfaces/Time": _TIME, "std_msgs/Header": _HEADER, "geometry_msgs/Point": _POINT,
    "geometry_msgs/Quaternion": _QUAT, "geometry_msgs/Vector3": _VEC3,
    "geometry_msgs/Pose": _POSE, "geometry_msgs/Twist": _TWIST,
}
"""The `MSG:` sections of the standard types, to build other types' definitions."""


def definition(main: str, *deps: str) -> str:
    """A ros2msg schema text: the main type's fields, then each dependency."""
    return main + "".join(_SEP + d for d in deps)


MSGDEFS: dict[str, str] = {
    "geometry_msgs/msg/PoseStamped": definition(
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n", _HEADER, _TIME, _POSE, _POINT,
        _QUAT),
    "geometry_msgs/msg/Twist": definition(
        "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n", _VEC3),
    "geometry_msgs/msg/TwistStamped": definition(
        "std_msgs/Header header\ngeometry_msgs/Twist twist\n", _HEADER, _TIME, _TWIST, _VEC3),
    "geometry_msgs/msg/PointStamped": definition(
        "std_msgs/Header header\ngeometry_msgs/Point point\n", _HEADER, _TIME, _POINT),
    "std_msgs/msg/Float64": "float64 data\n",
    "std_msgs/msg/String": "string data\n",
}
"""ros2msg schema text of the standard types written into sbc's sample bags."""

_FIELD = re.compile(r"^\s*([A-Za-z_][\w/]*)(?:<=\d+)?(?:\[[^\]]*\])?\s+[A-Za-z_]\w*")


def _short(name: str) -> str:
    """`pkg/msg/Type` and `pkg/Type` both as `pkg/Type`."""
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) > 1 else name


def missing_dependencies(schema_name: str, text: str) -> list[str]:
    """Types a ros2msg definition uses but does not define, in order of first use.

    `Header` alone means `std_msgs/Header`; other unqualified types are of the
    package of the section that uses them.
    """
    sections = re.split(r"^=+\s*$", text, flags=re.M)
    defined = {_short(schema_name)}
    parsed: list[tuple[str, list[str]]] = []
    for k, sec in enumerate(sections):
        lines = sec.strip("\n").splitlines()
        name = _short(schema_name)
        if k and lines and lines[0].startswith("MSG:"):
            name = _short(lines[0][4:].strip())
            lines = lines[1:]
        defined.add(name)
        parsed.append((name, lines))
    wanted: list[str] = []
    for name, lines in parsed:
        pkg = name.split("/")[0]
        for line in lines:
            body = line.split("#", 1)[0]
            mt = _FIELD.match(body)
            if mt is None or re.match(r"^\s*\S+\s+\w+\s*=", body):  # no field, or a constant
                continue
            typ = mt.group(1)
            if typ in PRIMITIVES:
                continue
            full = "std_msgs/Header" if typ == "Header" else \
                _short(typ) if "/" in typ else f"{pkg}/{typ}"
            if full not in defined and full not in wanted:
                wanted.append(full)
    return wanted
