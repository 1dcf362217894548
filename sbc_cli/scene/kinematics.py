"""Batched kinematics of the MICO chain: FK, Jacobian, DLS IK, the tip-step rule.

Every function works on many arms at once (the batch is the first axis); the
per-arm arithmetic runs in the compiled loops of `sbc_cli.scene.kernels`
(numba), one scalar loop per arm, so an arm's numbers do not depend on which
other arms share its batch (a test checks this bit for bit). The chain is
`sbc_cli.scene.urdf.chain_origins`, the very values of the URDF that
PyBullet loads; FK agrees with PyBullet's double-precision frame
(`getLinkState(...)[0:2]`; the tip's inertial frame is its link frame) to
about 1e-15 m (a test). PyBullet's `worldLinkFrame` fields, [4:6], are
rounded to float32. `ArmBatch` is the one home of the control-step rule
(aim at most `MAX_TIP_STEP`, turn the tool target toward straight down at
most `max_turn_rate * dt`, IK, scale the joint step to the joint speed
limits, clamp to the joint limits); `MicoScene.move_tip_to` runs it as a
batch of one. The IK is pluggable: `NumpyIK` (damped least squares, compiled)
or `PyBulletIK` (one `calculateInverseKinematics` call per arm, everything
else batched). This module knows nothing of policies, trials or logs, and
must not import pybullet (nor numba) at module level.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from sbc_cli.scene.urdf import JOINT_LOWER, JOINT_SPEED, JOINT_UPPER, chain_origins

__all__ = ["Chain", "IKSolver", "NumpyIK", "PyBulletIK", "ArmBatch", "TOOL_DOWN",
           "MAX_TIP_STEP", "IK_DAMPING", "IK_ITERATIONS", "IK_RESIDUAL", "IK_MAX_ANGLE",
           "rot_to_quat", "quat_to_rot", "rotvec", "chain_for"]

Arr = NDArray[np.float64]

TOOL_DOWN = np.array([0.0, 0.0, -1.0])
"""World direction of the screwdriver axis while it works on the bolts."""
# Our choice: 2.5 mm per 50 ms (0.05 m/s, twice the human's 25 mm/s) is the
# farthest a single step aims, so a far target is solved as a sequence of
# local problems (with a tilted home such as kinova-ros's, aiming farther let
# the tip outrun the tool's turn and pin joint 3 at its lower limit, measured
# at 5 mm a step); the simulator's commands (at most 1.25 mm a step) never
# reach this bound.
MAX_TIP_STEP = 0.0025
"""Farthest a single control step aims (m)."""

# The IK settings of both engines, in one place: `sbc_cli.scene.mico` hands
# them to PyBullet's damped least squares (IK2_VEL_DLS_WITH_ORIENTATION with
# jointDamping, maxNumIterations, residualThreshold) and `NumpyIK` runs the
# same iteration: at most IK_ITERATIONS of dq = (J^T J + diag(IK_DAMPING))^-1
# J^T e, e the position error and the rotation vector to the target
# orientation, each step scaled to at most 45 degrees on any joint (PyBullet's
# own bound), stopping once the position residual is below IK_RESIDUAL. These
# are numerical settings, not physical ones (docs/engine.md, docs/world.md):
# - Damping 1e-6 (our choice, measured, docs/engine.md): from the previous
#   step's solution (at most 1.25 mm away) the iteration reaches 1e-8 m in two
#   iterations for 97 % of arm-steps and never needs more than two in a
#   sweep, in both engines. With PyBullet's default (0.1) 10-15 % of a step was
#   left undone after 20 iterations; with the first wave's 0.001 the weak
#   directions converge linearly (factor 0.001 / (sigma^2 + 0.001) per
#   iteration), 89 % of arm-steps used all five iterations and 44 % stopped
#   above 1e-8 m (p99 0.6 um).
# - The null-space variant (joint limits, ranges and rest poses) is not used:
#   it ignores the joint damping and converges slowly, and with a 6-D task on
#   a 6-DOF arm there is no null space, so its pull toward a rest pose such
#   as home leaks into the task (5-90 mm misses). The joint limits are
#   enforced by clamping instead.
# - Residual 1e-8 m: with 1e-6 the sub-micrometre residuals of the two solvers
#   differ and add up to 50 um apart over an approach, enough to move a
#   success by one step; with 1e-8 the engines agree to well under a
#   micrometre (docs/engine.md).
IK_DAMPING = 1e-6
IK_ITERATIONS = 5
IK_RESIDUAL = 1e-8
IK_MAX_ANGLE = math.radians(45.0)


def _rpy(rpy: Sequence[float]) -> Arr:
    """URDF rpy -> rotation matrix Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rotvec(r: Arr) -> Arr:
    """Rotation vectors (B, 3) (axis times angle) of rotation matrices (B, 3, 3)."""
    cos = np.clip((r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2] - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    v = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]],
                 axis=1)
    sin = np.sin(angle)
    small = sin < 1e-9
    factor = np.where(small, 0.5, angle / (2.0 * np.where(small, 1.0, sin)))
    return v * factor[:, None]


def _exp(w: Arr) -> Arr:
    """Rotation matrices (B, 3, 3) of rotation vectors (B, 3) (Rodrigues)."""
    angle = np.sqrt((w * w).sum(axis=1))
    safe = np.where(angle > 0, angle, 1.0)
    k = w / safe[:, None]
    kx = np.zeros((len(w), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx[:, 1, 0], kx[:, 2, 0], kx[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s, c = np.sin(angle)[:, None, None], (1.0 - np.cos(angle))[:, None, None]
    result: Arr = np.eye(3)[None] + s * kx + c * np.matmul(kx, kx)
    return result


def quat_to_rot(q: Arr) -> Arr:
    """Rotation matrices (B, 3, 3) of xyzw quaternions (B, 4)."""
    x, y, z, w = (q[:, i] for i in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1),
    ], axis=1)


def rot_to_quat(r: Arr) -> Arr:
    """xyzw quaternions (B, 4) of rotation matrices (B, 3, 3) (Shepperd's method)."""
    m00, m11, m22 = r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]
    cases = np.stack([m00 + m11 + m22, m00, m11, m22], axis=1)
    pick = np.argmax(cases, axis=1)
    out = np.empty((len(r), 4))
    for k in range(4):
        sel = pick == k
        if not sel.any():
            continue
        m = r[sel]
        if k == 0:
            s = 2.0 * np.sqrt(1.0 + m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2])
            out[sel] = np.stack([(m[:, 2, 1] - m[:, 1, 2]) / s, (m[:, 0, 2] - m[:, 2, 0]) / s,
                                 (m[:, 1, 0] - m[:, 0, 1]) / s, s / 4], axis=1)
        elif k == 1:
            s = 2.0 * np.sqrt(1.0 + m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2])
            out[sel] = np.stack([s / 4, (m[:, 0, 1] + m[:, 1, 0]) / s,
                                 (m[:, 0, 2] + m[:, 2, 0]) / s, (m[:, 2, 1] - m[:, 1, 2]) / s],
                                axis=1)
        elif k == 2:
            s = 2.0 * np.sqrt(1.0 + m[:, 1, 1] - m[:, 0, 0] - m[:, 2, 2])
            out[sel] = np.stack([(m[:, 0, 1] + m[:, 1, 0]) / s, s / 4,
                                 (m[:, 1, 2] + m[:, 2, 1]) / s, (m[:, 0, 2] - m[:, 2, 0]) / s],
                                axis=1)
        else:
            s = 2.0 * np.sqrt(1.0 + m[:, 2, 2] - m[:, 0, 0] - m[:, 1, 1])
            out[sel] = np.stack([(m[:, 0, 2] + m[:, 2, 0]) / s, (m[:, 1, 2] + m[:, 2, 1]) / s,
                                 s / 4, (m[:, 1, 0] - m[:, 0, 1]) / s], axis=1)
    return out


def _kernels() -> Any:
    """The compiled loops (imported on first use: numba costs a few tenths of a second)."""
    from sbc_cli.scene import kernels

    return kernels


class Chain:
    """The MICO chain with its screwdriver: six revolute z joints, then fixed offsets."""

    def __init__(self, origins: Sequence[tuple[Arr, Arr]]):
        """From the eight joint origins (position, rotation matrix) in the parent frame."""
        self._po = np.array([np.asarray(p, dtype=float) for p, _ in origins[:6]])
        self._ro = np.array([np.asarray(r, dtype=float) for _, r in origins[:6]])
        # The fixed end-effector and tool-tip offsets fold into one transform.
        (p_ee, r_ee), (p_tip, r_tip) = ((np.asarray(p), np.asarray(r)) for p, r in origins[6:])
        self._tip_p = np.ascontiguousarray(p_ee + r_ee @ p_tip, dtype=float)
        self._tip_r = np.ascontiguousarray(r_ee @ r_tip, dtype=float)

    @classmethod
    def from_urdf(cls, tool_length: float) -> Chain:
        """The chain from the URDF text's values (`chain_origins`)."""
        return cls([(np.array(xyz), _rpy(rpy)) for xyz, rpy in chain_origins(tool_length)])

    @property
    def constants(self) -> tuple[Arr, Arr, Arr, Arr]:
        """The kernels' view of the chain: joint origins (6, 3), (6, 3, 3), tip offset."""
        return self._po, self._ro, self._tip_p, self._tip_r

    def forward(self, q: Arr, jacobian: bool = False) -> tuple[Arr, Arr, Arr | None]:
        """Tool-tip position (B, 3), orientation (B, 3, 3) and optionally the Jacobian (B, 6, 6).

        The Jacobian's rows are the tip's linear then angular velocity per joint rate.
        """
        q = np.ascontiguousarray(q, dtype=float).reshape(-1, 6)
        n = len(q)
        tip, rot = np.empty((n, 3)), np.empty((n, 3, 3))
        jac = np.empty((n if jacobian else 1, 6, 6))
        _kernels().fk_batch(q, *self.constants, tip, rot, jac, jacobian)
        return tip, rot, (jac if jacobian else None)


@lru_cache(maxsize=8)
def chain_for(tool_length: float) -> Chain:
    """The chain of a tool length, built once per process (read-only by its users)."""
    return Chain.from_urdf(tool_length)


class IKSolver(Protocol):
    """Joint angles (A, 6) that put the tips at `aim` (A, 3) with orientations `rot` (A, 3, 3),
    from `q` (A, 6)."""

    def solve(self, q: Arr, aim: Arr, rot: Arr) -> Arr: ...


class NumpyIK:
    """Damped least squares on the chain (the kernels' `_ik`), the settings above.

    `ArmBatch` runs it fused with the rest of the step rule (`kernels.move_batch`);
    `solve` runs it alone.
    """

    def __init__(self, chain: Chain, iterations: int = IK_ITERATIONS):
        self.chain = chain
        self.iterations = iterations

    def solve(self, q: Arr, aim: Arr, rot: Arr) -> Arr:
        q = np.ascontiguousarray(q, dtype=float)
        tip, cur, jac = self.chain.forward(q, jacobian=True)
        assert jac is not None
        sol = np.empty_like(q)
        _kernels().ik_batch(q, tip, cur, jac, np.ascontiguousarray(aim, dtype=float),
                            np.ascontiguousarray(rot, dtype=float), *self.chain.constants,
                            IK_DAMPING, self.iterations, IK_RESIDUAL, IK_MAX_ANGLE, sol)
        return sol


class PyBulletIK:
    """One `calculateInverseKinematics` call per arm on a `MicoScene`'s robot."""

    def __init__(self, scene: Any):
        from sbc_cli.scene.bullet import pb

        self._pb = pb
        self._scene = scene

    def solve(self, q: Arr, aim: Arr, rot: Arr) -> Arr:
        pb, scene = self._pb, self._scene
        quats = rot_to_quat(rot).tolist()
        robot, link, kwargs = scene.robot, scene.tip_link, scene._ik_kwargs
        ik = pb.calculateInverseKinematics
        return np.array([ik(robot, link, a, o, currentPositions=c, **kwargs)
                         for a, o, c in zip(aim.tolist(), quats, q.tolist(), strict=True)],
                        dtype=float).reshape(len(q), 6)


class ArmBatch:
    """Many MICO arms stepped by the control-step rule (the one home of that rule).

    State per arm: joint angles `q` (n, 6) and the FK there, `tip` (n, 3),
    `rot` (n, 3, 3), `jac` (n, 6, 6). `MicoScene.move_tip_to` is a batch of one
    (in dynamic mode it sets the state to the measured pose before each step).

    Args:
        chain: the kinematics.
        home_q: the home pose (6,).
        n: number of arms.
        ik: the IK solver.
        dt: control period (s).
        max_turn_rate: fastest turn of the tool's orientation target (rad/s).
    """

    def __init__(self, chain: Chain, home_q: Sequence[float], n: int, ik: IKSolver, dt: float,
                 max_turn_rate: float):
        self.chain, self.ik = chain, ik
        self.home_q = np.asarray(home_q, dtype=float)
        self._step_limit = np.array(JOINT_SPEED, dtype=float) * dt
        self._lower = np.array(JOINT_LOWER, dtype=float)
        self._upper = np.array(JOINT_UPPER, dtype=float)
        self._max_turn = float(max_turn_rate) * dt
        home_tip, home_rot, home_jac = chain.forward(self.home_q[None], jacobian=True)
        assert home_jac is not None
        self.home_tip = home_tip[0]
        self._home = (home_tip[0], home_rot[0], home_jac[0])
        self.tool_rot = np.ascontiguousarray(_tool_down(home_rot[0]))
        self.home(n)

    def home(self, n: int) -> Arr:
        """All arms at the home pose; their tips (n, 3)."""
        tip, rot, jac = self._home
        self.q = np.repeat(self.home_q[None], n, axis=0)
        self.tip = np.repeat(tip[None], n, axis=0)
        self.rot = np.repeat(rot[None], n, axis=0)
        self.jac = np.repeat(jac[None], n, axis=0)
        return self.tip.copy()

    def joints(self, idx: NDArray[np.int64]) -> Arr:
        """Joint angles (A, 6) of arms `idx`."""
        return self.q[idx].copy()

    def targets(self, idx: NDArray[np.int64], target: Arr) -> tuple[Arr, Arr]:
        """The rule's aims (A, 3) and orientation targets (A, 3, 3) of arms `idx`."""
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        aim, orient = np.empty((len(idx), 3)), np.empty((len(idx), 3, 3))
        _kernels().targets_batch(idx, self.tip, self.rot, np.ascontiguousarray(target, dtype=float),
                                 self.tool_rot, MAX_TIP_STEP, self._max_turn, aim, orient)
        return aim, orient

    def move(self, idx: NDArray[np.int64], target: Arr) -> Arr:
        """One control step of arms `idx` toward tip positions `target` (A, 3); new tips."""
        k = _kernels()
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        target = np.ascontiguousarray(target, dtype=float).reshape(len(idx), 3)
        state = (self.q, self.tip, self.rot, self.jac)
        limits = (self._step_limit, self._lower, self._upper)
        if isinstance(self.ik, NumpyIK):
            k.move_batch(idx, target, *state, self.tool_rot, MAX_TIP_STEP, self._max_turn,
                         *self.chain.constants, IK_DAMPING, self.ik.iterations, IK_RESIDUAL,
                         IK_MAX_ANGLE, *limits)
        else:
            aim, orient = self.targets(idx, target)
            sol = np.ascontiguousarray(self.ik.solve(self.q[idx], aim, orient), dtype=float)
            k.limit_batch(idx, sol, *state, *self.chain.constants, *limits)
        return self.tip[idx]


def _tool_down(rot: Arr) -> Arr:
    """`rot` turned by the smallest rotation taking its tool axis (z) onto straight down."""
    axis = rot[:, 2]
    cross = np.cross(axis, TOOL_DOWN)
    s, c = float(np.linalg.norm(cross)), float(axis @ TOOL_DOWN)
    if s >= 1e-12:
        k = cross / s
    elif c < 0:
        k = np.array([1.0, 0.0, 0.0])
    else:
        return rot.copy()
    turn = _exp((k * math.atan2(s, c))[None])[0]
    result: Arr = turn @ rot
    return result
