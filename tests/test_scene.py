"""Tests of the headless MICO scene: URDF vs DH kinematics, IK reach, limits, layout, render."""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator

import numpy as np
import pybullet as pb
import pytest

from sbc_cli.config import Config, SceneConfig
from sbc_cli.errors import ConfigError
from sbc_cli.scene import (
    JOINT_LOWER,
    JOINT_SPEED,
    JOINT_UPPER,
    LINK_NAMES,
    MicoScene,
    bolt_layout,
    dh_forward,
    mico_urdf,
)

HOME = SceneConfig().home_q


@pytest.fixture(scope="module")
def scene() -> Iterator[MicoScene]:
    with MicoScene(SceneConfig()) as s:
        yield s


@pytest.fixture(scope="module")
def dynamic_scene() -> Iterator[MicoScene]:
    with MicoScene(SceneConfig(), mode="dynamic") as s:
        yield s


def _poses(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    lo = np.where(np.isfinite(JOINT_LOWER), JOINT_LOWER, 0.0)
    hi = np.where(np.isfinite(JOINT_UPPER), JOINT_UPPER, 2 * math.pi)
    return [np.array(HOME)] + [rng.uniform(lo, hi) for _ in range(n)]


# -- URDF and DH -------------------------------------------------------------


def test_urdf_is_primitive_shapes_with_spec_chain() -> None:
    root = ET.fromstring(mico_urdf(0.12))
    assert not root.findall(".//mesh")
    assert [link.get("name") for link in root.findall("link")] == list(LINK_NAMES)
    joints = {j.get("name"): j for j in root.findall("joint")}
    j2 = joints["joint_2"]
    assert j2.find("origin").get("xyz") == "0 0.0016 -0.11875"
    assert j2.find("axis").get("xyz") == "0 0 1"
    assert float(j2.find("limit").get("lower")) == pytest.approx(0.8727)
    assert joints["joint_1"].get("type") == "continuous"
    masses = {
        link.get("name"): float(link.find("inertial/mass").get("value"))
        for link in root.findall("link")
    }
    assert masses["link_2"] == pytest.approx(0.860)
    assert masses["link_6"] == pytest.approx(0.78)


def test_urdf_forward_kinematics_matches_dh(scene: MicoScene) -> None:
    cid, robot = scene.client_id, scene.robot
    try:
        for q in _poses(6):
            pb.resetJointStatesMultiDof(
                robot, list(range(6)), [[float(v)] for v in q], physicsClientId=cid
            )
            state = pb.getLinkState(
                robot, scene.ee_link, computeForwardKinematics=True, physicsClientId=cid
            )
            t = dh_forward(q)
            assert np.linalg.norm(np.array(state[4]) - t[:3, 3]) < 1e-3, q
            rot = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            assert np.allclose(rot, t[:3, :3], atol=5e-3), q
    finally:
        scene.reset_home()


KINOVA_HOME = (4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233)
"""The kinova-ros home pose, whose end effector the MICO sheet puts near (0.215, -0.203, 0.419)."""


def test_kinova_home_end_effector_as_on_the_sheet() -> None:
    assert np.allclose(dh_forward(KINOVA_HOME)[:3, 3], (0.215, -0.203, 0.419), atol=2e-3)


def test_tool_tip_is_tool_length_along_approach_axis() -> None:
    cfg = dataclasses.replace(SceneConfig(), tool_length=0.2)
    with MicoScene(cfg) as s:
        ee = pb.getLinkState(
            s.robot, s.ee_link, computeForwardKinematics=True, physicsClientId=s.client_id
        )
        axis = np.array(pb.getMatrixFromQuaternion(ee[5])).reshape(3, 3)[:, 2]
        assert np.allclose(s.home_tip, np.array(ee[4]) + 0.2 * axis, atol=1e-9)
        assert np.allclose(s.tip_axis(), axis, atol=1e-9)


# -- control -----------------------------------------------------------------


def test_reaches_every_bolt_from_home_with_tool_down(scene: MicoScene) -> None:
    for bolt in scene.bolts:
        scene.reset_home()
        tip = scene.reach(bolt, steps=400)
        assert np.linalg.norm(tip - bolt) < 1e-3
        assert scene.tool_tilt() < 2e-3
        assert np.allclose(scene.tip_position(), tip)
    scene.reset_home()


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_joint_and_speed_limits_hold(mode: str, scene: MicoScene, dynamic_scene: MicoScene) -> None:
    s = scene if mode == "kinematic" else dynamic_scene
    lo, hi = np.array(JOINT_LOWER), np.array(JOINT_UPPER)
    per_step = np.array(JOINT_SPEED) * s.dt
    slack = 1e-9 if mode == "kinematic" else 2e-3
    closest, fastest = np.inf, 0.0
    # Targets at and under the base pull joint 3 onto its lower limit; the
    # one overhead is out of reach and saturates the joint speeds.
    for target in [(0.0, 0.0, 0.05), (0.05, 0.0, 0.0), (0.0, 0.0, 0.9)]:
        s.reset_home()
        q = s.joint_positions()
        for _ in range(200):
            s.move_tip_to(np.array(target))
            q_new = s.joint_positions()
            assert np.all(q_new >= lo - slack) and np.all(q_new <= hi + slack)
            rate = np.abs(q_new - q) / per_step
            assert np.all(rate <= 1 + slack * 10)
            fastest = max(fastest, float(rate.max()))
            closest = min(closest, float(np.min(np.minimum(q_new - lo, hi - q_new)[1:3])))
            q = q_new
    # Both clamps were exercised.
    assert closest < 1e-3
    assert fastest > 0.95
    s.reset_home()


def test_dynamic_mode_tracks_a_straight_line(dynamic_scene: MicoScene) -> None:
    s = dynamic_scene
    s.reset_home()
    start, end = s.bolts[1] + (0, 0, 0.06), s.bolts[4] + (0, 0, 0.02)
    s.reach(start, steps=400)
    assert np.linalg.norm(s.tip_position() - start) < 1e-3
    n = int(np.linalg.norm(end - start) / 0.00125)  # 25 mm/s at 20 Hz
    worst = 0.0
    for i in range(1, n + 1):
        point = start + (end - start) * i / n
        worst = max(worst, float(np.linalg.norm(s.move_tip_to(point) - point)))
    assert worst < 3e-3
    assert s.tool_tilt() < 0.01
    s.reset_home()


def test_kinematic_step_reaches_a_near_command(scene: MicoScene) -> None:
    scene.reset_home()
    start = scene.reach(scene.bolts[0] + (0, 0, 0.05))
    command = start + np.array([0.001, -0.0005, -0.0007])
    assert np.linalg.norm(scene.move_tip_to(command) - command) < 1e-5
    scene.reset_home()


def test_reset_home_and_state(scene: MicoScene) -> None:
    scene.reach(scene.bolts[2])
    tip = scene.reset_home()
    assert np.allclose(tip, scene.home_tip)
    assert np.allclose(scene.joint_positions(), HOME)
    assert scene.joint_positions().shape == (6,) and scene.tip_position().shape == (3,)


def test_link_poses_cover_every_link(scene: MicoScene) -> None:
    poses = scene.link_poses()
    assert [name for name, _, _ in poses] == list(LINK_NAMES)
    by_name = {name: (p, q) for name, p, q in poses}
    assert np.allclose(by_name["tool_tip"][0], scene.tip_position())
    for _, p, q in poses:
        assert p.shape == (3,) and q.shape == (4,)
        assert abs(np.linalg.norm(q) - 1) < 1e-6


def test_scenes_are_independent() -> None:
    with MicoScene(SceneConfig()) as a, MicoScene(SceneConfig()) as b:
        a.reach(a.bolts[0])
        assert np.allclose(b.tip_position(), b.home_tip)
        assert a.client_id != b.client_id
    a.close()  # idempotent


def test_rejects_bad_arguments() -> None:
    with pytest.raises(ConfigError):
        MicoScene(SceneConfig(), mode="gui")
    with pytest.raises(ConfigError):
        MicoScene(dataclasses.replace(SceneConfig(), home_q=(0.0,) * 6))


# -- layout ------------------------------------------------------------------


def test_layout_two_parallel_rows_at_two_heights() -> None:
    cfg = SceneConfig()
    bolts = bolt_layout(cfg)
    assert bolts.shape == (6, 3)
    rows = bolts[:3], bolts[3:]
    heights = sorted({round(float(z), 9) for z in bolts[:, 2]})
    assert len(heights) == 2
    for row in rows:
        assert np.ptp(row[:, 2]) == 0
        d = np.diff(row, axis=0)
        assert np.allclose(np.linalg.norm(d, axis=1), cfg.bolt_spacing)
        assert np.allclose(d[0], d[1])
    u0, u1 = (r[2] - r[0] for r in rows)
    assert abs(np.dot(u0, u1) / (np.linalg.norm(u0) * np.linalg.norm(u1))) == pytest.approx(1)
    mid = rows[1][1, :2] - rows[0][1, :2]
    assert np.linalg.norm(mid) == pytest.approx(cfg.row_separation)
    assert np.allclose(bolts[:, :2].mean(axis=0), cfg.bolt_center[:2])
    # Neither row runs along x or y (at least 10 degrees off each axis).
    yaw = math.degrees(math.atan2(u0[1], u0[0])) % 90
    assert 10 < yaw < 80


def test_default_layout_distances_from_home(scene: MicoScene) -> None:
    # docs/world.md: every approach starts at about the edge of shared control
    d = np.linalg.norm(scene.bolts - scene.home_tip, axis=1)
    D = Config().model.D
    assert abs(np.median(d) / D - 1) <= 0.15, d
    assert np.all(np.abs(d / D - 1) <= 0.15), d


# -- picture -----------------------------------------------------------------


def test_render_is_a_real_picture(scene: MicoScene) -> None:
    img = scene.render(width=160, height=120)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert img.std() > 10
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20
