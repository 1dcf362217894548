"""The headless PyBullet scene: a MICO arm with a screwdriver over six bolts.

This module owns the bolt layout of docs/model.md §4, one PyBullet physics client per
`MicoScene` (always DIRECT, never a GUI, so several scenes can live in one
process), the 20 Hz tool-tip control step (IK with the tool pointing down,
clamped to the joint and joint-speed limits of docs/model.md §9) and the TinyRenderer
picture of the scene (the paper's Fig. 7a). It must not know about policies,
trials or logs: the simulator decides where the tip should go, this module
only moves it there as the arm can.
"""

from __future__ import annotations

import math
import tempfile
import weakref
from pathlib import Path
from types import TracebackType

import numpy as np

from sbc_cli.config import SceneConfig
from sbc_cli.errors import ConfigError
from sbc_cli.scene.bullet import pb
from sbc_cli.scene.kinematics import (
    IK_DAMPING,
    IK_ITERATIONS,
    IK_RESIDUAL,
    MAX_TIP_STEP,
    TOOL_DOWN,
    ArmBatch,
    PyBulletIK,
    chain_for,
    quat_to_rot,
    rot_to_quat,
)
from sbc_cli.scene.urdf import (
    EE_LINK,
    JOINT_EFFORT,
    JOINT_LOWER,
    JOINT_UPPER,
    LINK_NAMES,
    TIP_LINK,
    mico_urdf,
)

__all__ = ["MODES", "TOOL_DOWN", "MAX_TURN_RATE", "MAX_TIP_STEP", "bolt_layout", "MicoScene"]

MODES = ("kinematic", "dynamic")
"""Control modes of `MicoScene.move_tip_to`."""


# Our choice: bolts are M8-like studs, 3 cm tall, sitting on one pedestal
# block per row; the pedestals make the two heights visible in Fig. 7a.
_BOLT_RADIUS = 0.008
_BOLT_HEIGHT = 0.03
_PEDESTAL_MARGIN = 0.04
# Fastest turn of the tool's orientation target toward straight down (rad/s).
# The default home already holds the tool down (docs/world.md), so nothing
# turns; the bound matters only for a home_q with a tilted tool, such as the
# kinova-ros home (87 deg from down), where 0.2 rad/s kept the tip within
# 0.6 mm of its commands while the tool turned and faster turns made it stray.
MAX_TURN_RATE = 0.2
_ONE = np.zeros(1, dtype=np.int64)  # the one arm of `_arm`
# Our choice: the camera of Fig. 7a, looking at the arm and both rows.
_CAMERA_DISTANCE = 1.2
_CAMERA_YAW = 10.0
_CAMERA_PITCH = -30.0
# Our choice: dynamic-mode position-control gains; with 12 substeps at 240 Hz
# they settle a step's command within the 50 ms control period.
_POSITION_GAIN = 0.3
_VELOCITY_GAIN = 1.0


def bolt_layout(scene: SceneConfig) -> np.ndarray:
    """Bolt head positions (6, 3) in the robot base frame.

    Two parallel rows of three bolts, `bolt_spacing` apart along a row that is
    yawed `row_yaw_deg` from the base x axis, rows `row_separation` apart and
    at heights `bolt_center[2] + row_heights[k]`, centred on `bolt_center` in
    the horizontal plane. Rows are bolts 0-2 and 3-5.
    """
    if len(scene.row_heights) != 2:
        raise ConfigError(f"scene.row_heights must have 2 values, got {len(scene.row_heights)}")
    yaw = math.radians(scene.row_yaw_deg)
    along = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    across = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    center = np.asarray(scene.bolt_center, dtype=float)
    bolts = np.empty((6, 3))
    for row, side in enumerate((-0.5, 0.5)):
        for k, step in enumerate((-1.0, 0.0, 1.0)):
            pos = center + side * scene.row_separation * across + step * scene.bolt_spacing * along
            pos[2] = center[2] + scene.row_heights[row]
            bolts[3 * row + k] = pos
    return bolts


class MicoScene:
    """One headless PyBullet world with the MICO arm, a ground plane and six bolts.

    Args:
        scene: Layout, home pose and tool length.
        mode: "kinematic" (IK, then set the joints) or "dynamic" (IK, then joint
            position control and `substeps` physics steps per control step).
        dt: Control period (s); the paper's 20 Hz gives 0.05.
        substeps: Physics steps per control step in dynamic mode.
        max_turn_rate: Fastest turn (rad/s) of the tool's orientation target
            toward straight down; bounds how far the tip strays from its
            command while the tool turns from the home pose.
    """

    def __init__(
        self,
        scene: SceneConfig,
        mode: str = "kinematic",
        dt: float = 0.05,
        substeps: int = 12,
        max_turn_rate: float = MAX_TURN_RATE,
    ) -> None:
        if mode not in MODES:
            raise ConfigError(f"scene mode must be one of {MODES}, got {mode!r}")
        if not dt > 0:
            raise ConfigError(f"dt must be > 0, got {dt}")
        if substeps < 1:
            raise ConfigError(f"substeps must be >= 1, got {substeps}")
        if not max_turn_rate > 0:
            raise ConfigError(f"max_turn_rate must be > 0, got {max_turn_rate}")
        if len(scene.home_q) != 6:
            raise ConfigError(f"scene.home_q must have 6 joint angles, got {len(scene.home_q)}")
        self.config = scene
        self.mode = mode
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.bolts = bolt_layout(scene)
        self.home_q = np.asarray(scene.home_q, dtype=float)
        self._lower = np.array(JOINT_LOWER)
        self._upper = np.array(JOINT_UPPER)
        if not (np.all(self.home_q >= self._lower) and np.all(self.home_q <= self._upper)):
            raise ConfigError(f"scene.home_q {scene.home_q} is outside the MICO joint limits")
        self._max_turn_rate = float(max_turn_rate)
        self._cid: int = pb.connect(pb.DIRECT)
        # Disconnects on close(), on garbage collection or at interpreter exit.
        self._finalizer = weakref.finalize(self, pb.disconnect, physicsClientId=self._cid)
        try:
            self._build()
        except Exception:
            self.close()
            raise

    def _build(self) -> None:
        cid = self._cid
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=self.dt / self.substeps, numSubSteps=0, physicsClientId=cid
        )
        # The URDF is only read while loading, so the temporary directory is
        # gone before the constructor returns.
        with tempfile.TemporaryDirectory(prefix="sbc-mico-") as tmp:
            path = Path(tmp) / "mico.urdf"
            path.write_text(mico_urdf(self.config.tool_length), encoding="utf-8")
            self.robot = pb.loadURDF(
                str(path),
                useFixedBase=True,
                flags=pb.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=cid,
            )
        n = pb.getNumJoints(self.robot, physicsClientId=cid)
        names = [pb.getJointInfo(self.robot, j, physicsClientId=cid)[12].decode() for j in range(n)]
        if ("base", *names) != LINK_NAMES:
            raise RuntimeError(f"unexpected MICO link order: {names}")
        self.tip_link = names.index(TIP_LINK)
        self.ee_link = names.index(EE_LINK)
        self._joints = list(range(6))
        self._link_indices = list(range(n))
        # The arm passes through everything: the study is about arbitration,
        # and in dynamic mode a tip resting on a bolt head must not be pushed.
        for link in range(-1, n):
            pb.setCollisionFilterGroupMask(self.robot, link, 0, 0, physicsClientId=cid)
        self._add_environment()

        self._ik_kwargs = {
            "jointDamping": [IK_DAMPING] * 6,
            "maxNumIterations": IK_ITERATIONS,
            "residualThreshold": IK_RESIDUAL,
            "physicsClientId": cid,
        }
        self._forces = list(JOINT_EFFORT)
        self._kp = [_POSITION_GAIN] * 6
        self._kd = [_VELOCITY_GAIN] * 6
        # The control-step rule's one home is `ArmBatch`; this scene is a batch of one
        # with PyBullet's IK on its own robot.
        self._arm = ArmBatch(chain_for(self.config.tool_length), self.config.home_q, 1,
                             PyBulletIK(self),
                             self.dt, self._max_turn_rate)
        self.home_tip = self.reset_home()
        # Our choice: the screwdriver's roll about its own axis does not matter
        # to the task (and is joint 6 alone), so the target keeps the home
        # pose's roll: the smallest turn from the home direction to straight down.
        self.tool_quaternion = rot_to_quat(self._arm.tool_rot[None])[0]

    def _add_environment(self) -> None:
        cid = self._cid
        half = [3.0, 3.0, 0.01]
        self.ground = pb.createMultiBody(
            0,
            pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=cid),
            pb.createVisualShape(
                pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.82, 0.82, 0.80, 1], physicsClientId=cid
            ),
            basePosition=[0, 0, -0.01],
            physicsClientId=cid,
        )
        quat = pb.getQuaternionFromEuler(
            [0, 0, math.radians(self.config.row_yaw_deg)], physicsClientId=cid
        )
        self.pedestals: list[int] = []
        for row in (self.bolts[:3], self.bolts[3:]):
            top = float(row[0, 2]) - _BOLT_HEIGHT
            if top <= 0:
                continue
            half = [self.config.bolt_spacing + _PEDESTAL_MARGIN, _PEDESTAL_MARGIN, top / 2]
            body = pb.createMultiBody(
                0,
                pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=cid),
                pb.createVisualShape(
                    pb.GEOM_BOX,
                    halfExtents=half,
                    rgbaColor=[0.55, 0.42, 0.30, 1],
                    physicsClientId=cid,
                ),
                basePosition=[float(row[1, 0]), float(row[1, 1]), top / 2],
                baseOrientation=quat,
                physicsClientId=cid,
            )
            self.pedestals.append(body)
        col = pb.createCollisionShape(
            pb.GEOM_CYLINDER, radius=_BOLT_RADIUS, height=_BOLT_HEIGHT, physicsClientId=cid
        )
        vis = pb.createVisualShape(
            pb.GEOM_CYLINDER,
            radius=_BOLT_RADIUS,
            length=_BOLT_HEIGHT,
            rgbaColor=[0.70, 0.72, 0.75, 1],
            physicsClientId=cid,
        )
        self.bolt_bodies = [
            pb.createMultiBody(
                0,
                col,
                vis,
                basePosition=[float(b[0]), float(b[1]), float(b[2]) - _BOLT_HEIGHT / 2],
                physicsClientId=cid,
            )
            for b in self.bolts
        ]

    # -- state ---------------------------------------------------------------

    @property
    def client_id(self) -> int:
        """The pybullet physicsClientId of this scene (for read-only queries)."""
        return self._cid

    def _read_tip(self) -> np.ndarray:
        state = pb.getLinkState(
            self.robot, self.tip_link, computeForwardKinematics=True, physicsClientId=self._cid
        )
        self._tip = state[4]
        self._tip_quat = np.array(state[5])
        return np.array(self._tip)

    def reset_home(self) -> np.ndarray:
        """Put the arm at `scene.home_q` (at rest) and return the tool-tip position."""
        home = self.home_q
        pb.resetJointStatesMultiDof(
            self.robot,
            self._joints,
            [[float(v)] for v in home],
            targetVelocities=[[0.0]] * 6,
            physicsClientId=self._cid,
        )
        if self.mode == "dynamic":
            pb.setJointMotorControlArray(
                self.robot,
                self._joints,
                pb.POSITION_CONTROL,
                targetPositions=home.tolist(),
                forces=self._forces,
                positionGains=self._kp,
                velocityGains=self._kd,
                physicsClientId=self._cid,
            )
        self._q = home.copy()
        self._arm.home(1)
        tip = self._read_tip()
        return self._arm.tip[0].copy() if self.mode == "kinematic" else tip

    def joint_positions(self) -> np.ndarray:
        """The six joint angles (rad)."""
        if self.mode == "kinematic":
            return self._q.copy()
        states = pb.getJointStates(self.robot, self._joints, physicsClientId=self._cid)
        return np.array([s[0] for s in states])

    def tip_position(self) -> np.ndarray:
        """Tool-tip position (3,) in the base frame."""
        return self._read_tip()

    def tip_axis(self) -> np.ndarray:
        """Unit direction (3,) of the screwdriver, the end effector's approach axis."""
        self._read_tip()
        x, y, z, w = self._tip_quat
        return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])

    # -- control -------------------------------------------------------------

    def move_tip_to(self, target: np.ndarray) -> np.ndarray:
        """One control step toward a tool-tip position, tool pointing down.

        The rule of `sbc_cli.scene.kinematics.ArmBatch` for one arm, with
        PyBullet's IK: the step aims at most `MAX_TIP_STEP` toward `target`,
        the orientation target turns toward straight down by at most
        `max_turn_rate * dt`, and the IK solution is scaled to the joint speed
        limits and clamped to the joint limits, so a far target is approached
        over several steps. In kinematic mode the returned tip is the chain's
        double-precision FK; in dynamic mode the rule starts from the measured
        pose and the tip is read back after the physics substeps.

        Args:
            target: Desired tool-tip position (3,) in the base frame.

        Returns:
            The tool-tip position (3,) after the step.
        """
        cid = self._cid
        arm = self._arm
        if self.mode == "dynamic":  # the rule starts from the measured pose
            state = pb.getLinkState(self.robot, self.tip_link, computeForwardKinematics=True,
                                    physicsClientId=cid)
            arm.q[0], arm.tip[0] = self.joint_positions(), state[0]
            arm.rot[0] = quat_to_rot(np.array([state[1]]))[0]
        tip: np.ndarray = arm.move(_ONE, np.asarray(target, dtype=float).reshape(1, 3))[0]
        q_new = arm.q[0].copy()
        if self.mode == "kinematic":
            pb.resetJointStatesMultiDof(
                self.robot, self._joints, [[v] for v in q_new.tolist()], physicsClientId=cid
            )
            self._q = q_new
            return tip
        pb.setJointMotorControlArray(
            self.robot,
            self._joints,
            pb.POSITION_CONTROL,
            targetPositions=q_new.tolist(),
            forces=self._forces,
            positionGains=self._kp,
            velocityGains=self._kd,
            physicsClientId=cid,
        )
        for _ in range(self.substeps):
            pb.stepSimulation(physicsClientId=cid)
        return self._read_tip()

    def reach(
        self, target: np.ndarray, steps: int = 400, tol: float = 1e-4, tilt_tol: float = 1e-3
    ) -> np.ndarray:
        """Repeat `move_tip_to(target)` until the tip is there with the tool down.

        Args:
            target: Tool-tip position (3,) in the base frame.
            steps: Most control steps to take.
            tol: Position tolerance (m).
            tilt_tol: Tolerance (rad) on the tool's angle from straight down.

        Returns:
            The final tool-tip position (3,).
        """
        target = np.asarray(target, dtype=float)
        tip = self._read_tip()
        for _ in range(steps):
            if np.linalg.norm(tip - target) <= tol and self.tool_tilt() <= tilt_tol:
                break
            tip = self.move_tip_to(target)
        return tip

    def tool_tilt(self) -> float:
        """Angle (rad) between the screwdriver and straight down."""
        return math.acos(max(-1.0, min(1.0, float(-self.tip_axis()[2]))))

    # -- export and picture --------------------------------------------------

    def link_poses(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """(link name, position, quaternion xyzw) in the base frame for every link.

        Positions and orientations are the URDF link frames, root first.
        """
        cid = self._cid
        pos, quat = pb.getBasePositionAndOrientation(self.robot, physicsClientId=cid)
        out = [(LINK_NAMES[0], np.array(pos), np.array(quat))]
        states = pb.getLinkStates(
            self.robot, self._link_indices, computeForwardKinematics=True, physicsClientId=cid
        )
        for name, state in zip(LINK_NAMES[1:], states, strict=True):
            out.append((name, np.array(state[4]), np.array(state[5])))
        return out

    def camera(self, width: int = 640, height: int = 480) -> tuple[list[float], list[float]]:
        """The view and projection matrices (pybullet's column-major 4x4 lists) of Fig. 7a."""
        cid = self._cid
        look_at = 0.5 * self.bolts.mean(axis=0) + 0.5 * np.array([0.0, 0.0, 0.25])
        view = pb.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=look_at.tolist(),
            distance=_CAMERA_DISTANCE,
            yaw=_CAMERA_YAW,
            pitch=_CAMERA_PITCH,
            roll=0.0,
            upAxisIndex=2,
            physicsClientId=cid,
        )
        proj = pb.computeProjectionMatrixFOV(
            fov=45.0, aspect=width / height, nearVal=0.05, farVal=5.0, physicsClientId=cid
        )
        return list(view), list(proj)

    def render(self, width: int = 640, height: int = 480) -> np.ndarray:
        """RGB image (height, width, 3) uint8 of the arm and bolts (TinyRenderer, headless)."""
        cid = self._cid
        view, proj = self.camera(width, height)
        img = pb.getCameraImage(
            width,
            height,
            viewMatrix=view,
            projectionMatrix=proj,
            renderer=pb.ER_TINY_RENDERER,
            lightDirection=[0.6, -0.4, 1.0],
            shadow=1,
            physicsClientId=cid,
        )
        rgba = np.asarray(img[2], dtype=np.uint8).reshape(height, width, 4)
        return np.ascontiguousarray(rgba[:, :, :3])

    # -- lifetime ------------------------------------------------------------

    def close(self) -> None:
        """Disconnect the physics client; safe to call more than once."""
        finalizer = getattr(self, "_finalizer", None)
        if finalizer is not None:
            finalizer()

    def __enter__(self) -> MicoScene:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
