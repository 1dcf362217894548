"""The live view the participant watches: the scene from the paper's camera, in a pygame window.

PyBullet's TinyRenderer takes 60-200 ms a frame here, too slow for 20 Hz,
so the fixed scene (floor, pedestals, bolts) is rendered once per session
with the arm hidden, and each frame draws the arm over it as its URDF
cylinders projected through the same camera, then the true bolt (a green
ring), the tip, and the commands as arrows (human x_t, robot y_t, final
m_t, in the colours of `sbc_cli.logs.foxglove.COLORS`), and a status line.
The robot's nominal target and the policy's name are not shown: the
participant, as in the paper, does not know them. `frame_rgb()` gives the
current picture (for screenshots and tests). This module draws; it must not
decide anything about the trial.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from sbc_cli.logs.foxglove import ARROW_SECONDS, COLORS
from sbc_cli.scene.visuals import UrdfModel
from sbc_cli.teleop.devices import PygameEvents

__all__ = ["Projector", "LiveView"]

Vec = NDArray[np.float64]


class Projector:
    """World points to window pixels through pybullet's view and projection matrices."""

    def __init__(self, view: list[float], proj: list[float], width: int, height: int):
        v = np.asarray(view, dtype=float).reshape(4, 4).T
        p = np.asarray(proj, dtype=float).reshape(4, 4).T
        self.m = p @ v
        self.width, self.height = width, height

    def __call__(self, points: Any) -> NDArray[np.float64]:
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        h = np.c_[pts, np.ones(len(pts))] @ self.m.T
        ndc = h[:, :2] / h[:, 3:4]
        x, y = (ndc[:, 0] + 1) * 0.5 * self.width, (1 - ndc[:, 1]) * 0.5 * self.height
        result: NDArray[np.float64] = np.c_[x, y]
        return result

    def pixels_per_metre(self, at: Vec) -> float:
        a, b = self([at, at + np.array([0.0, 0.0, 0.01])])
        return float(np.linalg.norm(b - a) / 0.01)


def _rgb(rgba: tuple[float, ...]) -> tuple[int, int, int]:
    return int(255 * rgba[0]), int(255 * rgba[1]), int(255 * rgba[2])


class LiveView:
    """A pygame window (or SDL's dummy driver's surface) showing one session.

    Args:
        events: the session's pygame event pump (owns pygame's display).
        scene: the `MicoScene` (background render, camera, link poses).
        model: the arm's URDF model (cylinders to draw per link).
        width, height: window size in pixels.
        show_robot_input: also draw y_t.
    """

    def __init__(self, events: PygameEvents, scene: Any, model: UrdfModel, width: int,
                 height: int, show_robot_input: bool = True):
        pg = events.pg
        self.pg, self.scene, self.model = pg, scene, model
        self.show_robot_input = show_robot_input
        pg.font.init()
        self.screen = pg.display.set_mode((width, height))
        pg.display.set_caption("sbc teleop")
        self.font = pg.font.Font(None, 24)
        view, proj = scene.camera(width, height)
        self.project = Projector(view, proj, width, height)
        self.background = pg.surfarray.make_surface(
            np.swapaxes(_render_without_arm(scene, width, height), 0, 1))
        self._segments = [(link, _cylinder_ends(p), p.size[0], _rgb(p.rgba))
                          for link, shapes in model.visuals.items() for p in shapes
                          if p.kind == "cylinder"]

    def draw(self, tip: Vec, true: Vec, x: Vec, y: Vec, m: Vec, status: str) -> None:
        """One frame: background, arm, true bolt, tip, arrows, status line."""
        pg, screen, project = self.pg, self.screen, self.project
        screen.blit(self.background, (0, 0))
        poses = {name: (pos, Rotation.from_quat(q)) for name, pos, q in self.scene.link_poses()}
        for link, ends, diameter, color in self._segments:
            pos, rot = poses[link]
            a, b = project(rot.apply(ends) + pos)
            width = max(2, int(diameter * project.pixels_per_metre(pos)))
            pg.draw.line(screen, color, a, b, width)
        scale = project.pixels_per_metre(true)
        (tx, ty), = project(true)
        pg.draw.circle(screen, _rgb(COLORS["true"]), (tx, ty), max(8, int(0.02 * scale)), 3)
        arrows = [("x", x), ("m", m)] + ([("y", y)] if self.show_robot_input else [])
        for name, v in arrows:
            a, b = project([tip, tip + np.asarray(v) * ARROW_SECONDS])
            if np.linalg.norm(b - a) >= 1.0:
                _arrow(pg, screen, _rgb(COLORS[name]), a, b)
        (px, py), = project(tip)
        pg.draw.circle(screen, _rgb(COLORS["tip"]), (px, py), 5)
        screen.blit(self.font.render(status, True, (20, 20, 20), (240, 240, 240)), (8, 8))
        pg.display.flip()

    def message(self, lines: list[str]) -> None:
        """Full-window text (between approaches, the questionnaire)."""
        self.screen.fill((245, 245, 245))
        for i, line in enumerate(lines):
            self.screen.blit(self.font.render(line, True, (20, 20, 20)), (24, 24 + 30 * i))
        self.pg.display.flip()

    def frame_rgb(self) -> NDArray[np.uint8]:
        """The window's current picture, (height, width, 3) uint8."""
        result: NDArray[np.uint8] = np.swapaxes(self.pg.surfarray.array3d(self.screen), 0, 1).copy()
        return result


def _cylinder_ends(p: Any) -> NDArray[np.float64]:
    """A URDF cylinder's two axis end points in its link frame."""
    half = np.array([[0.0, 0.0, -p.size[2] / 2], [0.0, 0.0, p.size[2] / 2]])
    turned = Rotation.from_quat(p.quaternion).apply(half)
    result: NDArray[np.float64] = turned + np.asarray(p.position)
    return result


def _arrow(pg: Any, screen: Any, color: tuple[int, int, int], a: Any, b: Any) -> None:
    pg.draw.line(screen, color, a, b, 3)
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]])
    head = [b, b - 10 * d + 5 * n, b - 10 * d - 5 * n]
    pg.draw.polygon(screen, color, [tuple(p) for p in head])


def _render_without_arm(scene: Any, width: int, height: int) -> NDArray[np.uint8]:
    """The scene's picture with the arm moved out of sight for one render."""
    from sbc_cli.scene.bullet import pb

    cid, robot = scene.client_id, scene.robot
    pos, quat = pb.getBasePositionAndOrientation(robot, physicsClientId=cid)
    pb.resetBasePositionAndOrientation(robot, [0.0, 0.0, -50.0], quat, physicsClientId=cid)
    try:
        return np.asarray(scene.render(width, height), dtype=np.uint8)
    finally:
        pb.resetBasePositionAndOrientation(robot, pos, quat, physicsClientId=cid)
