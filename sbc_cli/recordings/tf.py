"""tf trees: a quantity read as the transform between two frames of `/tf` and `/tf_static`.

A mapping may give a position quantity as a chain of frames,
`tip = { tf = "base_link -> tool_frame" }` (docs/mapping.md, "tf trees").
`TfCollector` keeps the transforms of the tf topics as they stream by
(`tf2_msgs/TFMessage` of ROS 1 and ROS 2, or Foxglove's `FrameTransforms`
in JSON or protobuf), and `compose` turns them into the pose of the last
frame in the first: the chain is found by walking up from the last frame
through each frame's parent until the first (frames named in between must
lie on it); every other frame, whoever published it, is ignored. Each
transform's time is its header stamp, as tf2 uses it; a dynamic link is
interpolated at the times of every dynamic link of the chain (linear in
translation, spherical-linear in rotation, scipy's `Slerp`), never
extrapolated beyond its first or last sample; a static link (`/tf_static`)
holds for all time. This module reads no file and knows nothing of
quantities or metrics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sbc_cli.recordings.mapping import get_path, parse_chain

__all__ = ["TfCollector", "TfError", "TfPoses", "parse_chain"]

Array = NDArray[np.float64]


class TfError(ValueError):
    """A chain that the recorded transforms do not give; the message says why."""


@dataclass
class TfPoses:
    """The pose of a chain's last frame in its first, per sample time."""

    times: NDArray[np.int64]
    position: Array
    """(N, 3), the last frame's origin in the first frame's coordinates."""
    quaternion: Array
    """(N, 4) [x, y, z, w], the last frame's orientation in the first frame."""


@dataclass
class _Link:
    times: list[int] = field(default_factory=list)
    values: list[tuple[float, ...]] = field(default_factory=list)
    static: bool = False


def _first(obj: Any, paths: tuple[tuple[str, ...], ...]) -> Any:
    for p in paths:
        try:
            return get_path(obj, p)
        except (KeyError, AttributeError, IndexError, TypeError):
            continue
    raise KeyError(" or ".join(".".join(p) for p in paths))


def _xyz(v: Any, names: str) -> tuple[float, ...]:
    if isinstance(v, dict):
        return tuple(float(v.get(n, 0.0)) for n in names)
    return tuple(float(getattr(v, n)) for n in names)


class TfCollector:
    """Every transform of the tf topics, per (parent, child) link."""

    def __init__(self) -> None:
        self.links: dict[tuple[str, str], _Link] = {}
        self.parents: dict[str, set[str]] = {}
        self.first_ns: int | None = None

    def add(self, msg: Any, log_ns: int, static: bool) -> None:
        """One TFMessage (or FrameTransforms); raises KeyError for another layout."""
        self.first_ns = log_ns if self.first_ns is None else min(self.first_ns, log_ns)
        for tr in _first(msg, (("transforms",),)):
            parent = str(_first(tr, (("header", "frame_id"), ("parent_frame_id",)))).lstrip("/")
            child = str(_first(tr, (("child_frame_id",),))).lstrip("/")
            stamp = _first(tr, (("header", "stamp"), ("timestamp",)))
            p = _xyz(_first(tr, (("transform", "translation"), ("translation",))), "xyz")
            q = _xyz(_first(tr, (("transform", "rotation"), ("rotation",))), "xyzw")
            link = self.links.setdefault((parent, child), _Link())
            self.parents.setdefault(child, set()).add(parent)
            link.static = link.static or static
            link.times.append(min(_ns(stamp), log_ns) if static else _ns(stamp))
            link.values.append((*p, *q))

    def chain(self, frames: tuple[str, ...]) -> list[tuple[str, str]]:
        """The links from frames[0] down to frames[-1], through the frames named between."""
        out: list[tuple[str, str]] = []
        for top, bottom in zip(frames[:-1], frames[1:], strict=True):
            part: list[tuple[str, str]] = []
            frame = bottom
            while frame != top:
                ups = self.parents.get(frame, set())
                if not ups:
                    seen = ", ".join(sorted({f for k in self.links for f in k})) or "none"
                    raise TfError(f"no transform has {frame!r} as its child, so it does not "
                                  f"link to {top!r} (frames on the tf topics: {seen})")
                if len(ups) > 1:
                    raise TfError(f"frame {frame!r} has {len(ups)} parents on the tf topics "
                                  f"({', '.join(sorted(ups))}); name the chain's frames in "
                                  "between")
                parent = next(iter(ups))
                part.append((parent, frame))
                if len(part) > len(self.parents) + 1:
                    raise TfError(f"the tf tree has a loop through {frame!r}")
                frame = parent
            out.extend(reversed(part))
        return out

    def compose(self, frames: tuple[str, ...]) -> TfPoses:
        """The chain's pose at the times of its dynamic links (interpolated; see module)."""
        from scipy.spatial.transform import Rotation

        links = self.chain(frames)
        series = [_series(self.links[k]) for k in links]
        dynamic = [s for s, k in zip(series, links, strict=True) if not self.links[k].static]
        if dynamic:
            lo = max(int(t[0]) for t, _ in dynamic)
            hi = min(int(t[-1]) for t, _ in dynamic)
            times = np.unique(np.concatenate([t for t, _ in dynamic]))
            times = times[(times >= lo) & (times <= hi)]
            if not times.size:
                raise TfError(f"the dynamic links of {' -> '.join(frames)} do not overlap in "
                              "time")
        else:
            times = np.asarray([self.first_ns or 0], dtype=np.int64)
        pos = np.zeros((times.size, 3))
        rot = Rotation.identity(times.size)
        for (t, v), k in zip(series, links, strict=True):
            p_k, r_k = _at(t, v, times, self.links[k].static)
            pos = pos + rot.apply(p_k)
            rot = rot * r_k
        return TfPoses(times, pos, rot.as_quat())


def _ns(stamp: Any) -> int:
    for sec, nsec in (("sec", "nanosec"), ("sec", "nsec"), ("seconds", "nanos")):
        try:
            return int(get_path(stamp, (sec,))) * 1_000_000_000 + int(get_path(stamp, (nsec,)))
        except (KeyError, AttributeError, TypeError):
            continue
    raise KeyError("a stamp needs sec and nanosec")


def _series(link: _Link) -> tuple[NDArray[np.int64], Array]:
    """A link's samples sorted by time, one per time (the last recorded wins)."""
    t = np.asarray(link.times, dtype=np.int64)
    v = np.asarray(link.values, dtype=np.float64)
    if link.static:  # the latest static transform of a link holds
        return t[-1:], v[-1:]
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = np.append(t[1:] != t[:-1], True)
    return t[keep], v[keep]


def _at(t: NDArray[np.int64], v: Array, times: NDArray[np.int64], static: bool
        ) -> tuple[Array, Any]:
    """A link's translation (N, 3) and rotation at `times`: held when static, else
    interpolated (times lie within the link's samples)."""
    from scipy.spatial.transform import Rotation, Slerp

    q = v[:, 3:7] / np.linalg.norm(v[:, 3:7], axis=1, keepdims=True)
    if static or t.size == 1:
        return np.repeat(v[:1, :3], times.size, axis=0), Rotation.from_quat(
            np.repeat(q[:1], times.size, axis=0))
    # seconds since the link's first sample: float64 of epoch nanoseconds would round to
    # 256 ns
    ts, xs = (t - t[0]) / 1e9, (times - t[0]) / 1e9
    p = np.column_stack([np.interp(xs, ts, v[:, j]) for j in range(3)])
    return p, Slerp(ts, Rotation.from_quat(q))(xs)
