"""Batched kinematics of the MICO chain in numpy: FK, Jacobian, DLS IK, the tip-step rule.

Every function works on many arms at once (the batch is the first axis) and
uses only elementwise arithmetic, stacked matrix-by-matrix products and
per-matrix LAPACK solves, so an arm's numbers do not depend on which other
arms share its batch (a test checks this bit for bit). The chain is
`sbc_cli.scene.urdf.chain_origins`, the very values of the URDF that
PyBullet loads; FK agrees with PyBullet's double-precision frame
(`getLinkState(...)[0:2]`; the tip's inertial frame is its link frame) to
about 1e-15 m (a test). PyBullet's `worldLinkFrame` fields, [4:6], are
rounded to float32. `ArmBatch` applies the control-step rule of
`MicoScene.move_tip_to` (aim at most `MAX_TIP_STEP`, turn the tool target
toward straight down at most `max_turn_rate * dt`, scale the joint step to
the joint speed limits, clamp to the joint limits) to a batch of arms with a
pluggable IK solver: `NumpyIK` (batched damped least squares) or
`PyBulletIK` (one `calculateInverseKinematics` call per arm, everything else
batched). This module knows nothing of policies, trials or logs, and must
not import pybullet at module level.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from sbc_cli.scene.urdf import JOINT_LOWER, JOINT_SPEED, JOINT_UPPER, chain_origins

__all__ = ["Chain", "IKSolver", "NumpyIK", "PyBulletIK", "ArmBatch", "TOOL_DOWN",
           "MAX_TIP_STEP", "IK_DAMPING", "IK_ITERATIONS", "IK_RESIDUAL", "IK_MAX_ANGLE",
           "rot_to_quat", "quat_to_rot", "rotvec"]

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


def _mul(a: Arr, b: Arr) -> Arr:
    """Batched 3x3 products a @ b, both (B, 3, 3).

    Stacked matmul multiplies matrix by matrix, so each product's bits do not
    depend on the batch; a (B, 3, 3) @ (3, 3) product is not (numpy may fold
    it into one large product), so constants are tiled first (`_tile`).
    """
    return np.matmul(a, b)


def _apply(r: Arr, v: Arr) -> Arr:
    """Batched r @ v for r (B, 3, 3) and v (B, 3)."""
    return np.matmul(r, v[:, :, None])[:, :, 0]


_TILES: dict[tuple[bytes, tuple[int, ...]], Arr] = {}


def _tile(m: Arr, n: int) -> Arr:
    """n contiguous copies of a constant array (cached, grown as needed)."""
    key = (m.tobytes(), m.shape)
    big = _TILES.get(key)
    if big is None or len(big) < n:
        big = _TILES[key] = np.ascontiguousarray(np.broadcast_to(m, (max(n, 256), *m.shape)))
    return big[:n]


def _cross(a: Arr, b: Arr) -> Arr:
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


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
    return np.eye(3)[None] + s * kx + c * _mul(kx, kx)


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


class Chain:
    """The MICO chain with its screwdriver: six revolute z joints, then fixed offsets."""

    def __init__(self, origins: Sequence[tuple[Arr, Arr]]):
        """From the eight joint origins (position, rotation matrix) in the parent frame."""
        self._po = np.array([np.asarray(p, dtype=float) for p, _ in origins[:6]])
        self._ro = np.array([np.asarray(r, dtype=float) for _, r in origins[:6]])
        # The fixed end-effector and tool-tip offsets fold into one transform.
        (p_ee, r_ee), (p_tip, r_tip) = ((np.asarray(p), np.asarray(r)) for p, r in origins[6:])
        self._tip_p = p_ee + r_ee @ p_tip
        self._tip_r = r_ee @ r_tip

    @classmethod
    def from_urdf(cls, tool_length: float) -> Chain:
        """The chain from the URDF text's values (`chain_origins`)."""
        return cls([(np.array(xyz), _rpy(rpy)) for xyz, rpy in chain_origins(tool_length)])

    def forward(self, q: Arr, jacobian: bool = False) -> tuple[Arr, Arr, Arr | None]:
        """Tool-tip position (B, 3), orientation (B, 3, 3) and optionally the Jacobian (B, 6, 6).

        The Jacobian's rows are the tip's linear then angular velocity per joint rate.
        """
        n = len(q)
        c, s = np.cos(q), np.sin(q)
        rz = np.zeros((n, 6, 3, 3))
        rz[:, :, 0, 0], rz[:, :, 0, 1], rz[:, :, 1, 0], rz[:, :, 1, 1] = c, -s, s, c
        rz[:, :, 2, 2] = 1.0
        # each joint's origin rotation and joint rotation in one matrix per joint
        m = np.matmul(_tile(self._ro, n), rz)
        po = _tile(self._po, n)
        points, axes = np.empty((n, 6, 3)), np.empty((n, 6, 3))
        p, r = po[:, 0], m[:, 0]
        points[:, 0], axes[:, 0] = p, r[:, :, 2]
        for j in range(1, 6):
            p = p + _apply(r, po[:, j])
            r = _mul(r, m[:, j])
            points[:, j], axes[:, j] = p, r[:, :, 2]
        tip = p + _apply(r, _tile(self._tip_p, n))
        rot = _mul(r, _tile(self._tip_r, n))
        if not jacobian:
            return tip, rot, None
        v = tip[:, None, :] - points
        jac = np.empty((n, 6, 6))
        jac[:, 0] = axes[:, :, 1] * v[:, :, 2] - axes[:, :, 2] * v[:, :, 1]
        jac[:, 1] = axes[:, :, 2] * v[:, :, 0] - axes[:, :, 0] * v[:, :, 2]
        jac[:, 2] = axes[:, :, 0] * v[:, :, 1] - axes[:, :, 1] * v[:, :, 0]
        jac[:, 3:] = axes.transpose(0, 2, 1)
        return tip, rot, jac


FK = tuple[Arr, Arr, Arr]
"""Tip positions (B, 3), orientations (B, 3, 3) and Jacobians (B, 6, 6) at some q."""


def forward_jacobian(chain: Chain, q: Arr) -> FK:
    """`chain.forward(q, jacobian=True)` with the Jacobian's type made definite."""
    tip, rot, jac = chain.forward(q, jacobian=True)
    assert jac is not None
    return tip, rot, jac


class IKSolver(Protocol):
    """Joint angles that put the tip at `aim` with orientation `rot`, from `q`.

    `solve` returns the solution and, when the solver evaluated it, the FK at
    the solution with a mask of the rows where it is current (else None).
    `start`, when given, is the FK at `q` (saves the first evaluation).
    """

    uses_fk: bool

    def solve(self, q: Arr, aim: Arr, rot: Arr, start: FK | None = None
              ) -> tuple[Arr, tuple[FK, NDArray[np.bool_]] | None]: ...


class NumpyIK:
    """Batched damped-least-squares IK on the numpy chain."""

    uses_fk = True

    def __init__(self, chain: Chain, iterations: int = IK_ITERATIONS):
        self.chain = chain
        self.iterations = iterations

    def solve(self, q: Arr, aim: Arr, rot: Arr, start: FK | None = None
              ) -> tuple[Arr, tuple[FK, NDArray[np.bool_]] | None]:
        q = q.copy()
        if start is None:
            tip_s, rot_s, jac_s = forward_jacobian(self.chain, q)
        else:
            tip_s, rot_s, jac_s = (a.copy() for a in start)
        todo = np.arange(len(q))
        for it in range(self.iterations):
            if it:
                tip_s[todo], rot_s[todo], jac_s[todo] = forward_jacobian(self.chain, q[todo])
            pos_err = aim[todo] - tip_s[todo]
            todo = todo[(pos_err ** 2).sum(axis=1) >= IK_RESIDUAL ** 2]
            if not len(todo):
                break
            jac = jac_s[todo]
            turn = rotvec(_mul(rot[todo], rot_s[todo].transpose(0, 2, 1)))
            err = np.concatenate([aim[todo] - tip_s[todo], turn], axis=1)
            jt = jac.transpose(0, 2, 1)
            a = np.matmul(jt, jac) + IK_DAMPING * np.eye(6)[None]
            dq = np.linalg.solve(a, np.matmul(jt, err[:, :, None]))[:, :, 0]
            biggest = np.abs(dq).max(axis=1)
            dq = dq * np.where(biggest > IK_MAX_ANGLE, IK_MAX_ANGLE / biggest, 1.0)[:, None]
            q[todo] = q[todo] + dq
        fresh = np.ones(len(q), dtype=bool)
        fresh[todo] = False  # updated by the last iteration, not evaluated since
        return q, ((tip_s, rot_s, jac_s), fresh)


class PyBulletIK:
    """One `calculateInverseKinematics` call per arm on a `MicoScene`'s robot."""

    uses_fk = False

    def __init__(self, scene: Any):
        from sbc_cli.scene.bullet import pb

        self._pb = pb
        self._scene = scene

    def solve(self, q: Arr, aim: Arr, rot: Arr, start: FK | None = None
              ) -> tuple[Arr, tuple[FK, NDArray[np.bool_]] | None]:
        pb, scene = self._pb, self._scene
        quats = rot_to_quat(rot).tolist()
        robot, link, kwargs = scene.robot, scene.tip_link, scene._ik_kwargs
        ik = pb.calculateInverseKinematics
        return np.array([ik(robot, link, a, o, currentPositions=c, **kwargs)
                         for a, o, c in zip(aim.tolist(), quats, q.tolist(), strict=True)]), None


class ArmBatch:
    """Many MICO arms stepped by `MicoScene.move_tip_to`'s rule, in numpy.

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
        self._step_limit = np.array(JOINT_SPEED) * dt
        self._lower, self._upper = np.array(JOINT_LOWER), np.array(JOINT_UPPER)
        self._max_turn = float(max_turn_rate) * dt
        home_tip, home_rot, home_jac = chain.forward(self.home_q[None], jacobian=True)
        assert home_jac is not None
        self.home_tip = home_tip[0]
        self._home_rot = home_rot[0]
        self._home_jac = home_jac[0]
        self.tool_rot = _tool_down(home_rot[0])
        self.home(n)

    def home(self, n: int) -> Arr:
        """All arms at the home pose; their tips (n, 3)."""
        self.q = np.repeat(self.home_q[None], n, axis=0)
        self.tip = np.repeat(self.home_tip[None], n, axis=0)
        self.rot = np.repeat(self._home_rot[None], n, axis=0)
        self.jac = (np.repeat(self._home_jac[None], n, axis=0) if self.ik.uses_fk else None)
        return self.tip.copy()

    def joints(self, idx: NDArray[np.int64]) -> Arr:
        """Joint angles (A, 6) of arms `idx`."""
        return self.q[idx].copy()

    def move(self, idx: NDArray[np.int64], target: Arr) -> Arr:
        """One control step of arms `idx` toward tip positions `target` (A, 3); new tips."""
        q, tip, cur = self.q[idx], self.tip[idx], self.rot[idx]
        delta = target - tip
        dist = np.sqrt((delta * delta).sum(axis=1))
        scale = np.where(dist > MAX_TIP_STEP, MAX_TIP_STEP / np.where(dist > 0, dist, 1.0), 1.0)
        aim = tip + scale[:, None] * delta
        w = rotvec(_mul(_tile(self.tool_rot, len(cur)), cur.transpose(0, 2, 1)))
        angle = np.sqrt((w * w).sum(axis=1))
        frac = np.where(angle > self._max_turn, self._max_turn / np.where(angle > 0, angle, 1.0),
                        1.0)
        orient = np.where((angle > self._max_turn)[:, None, None],
                          _mul(_exp(w * frac[:, None]), cur), self.tool_rot)
        start = (tip, cur, self.jac[idx]) if self.jac is not None else None
        sol, fk = self.ik.solve(q, aim, orient, start)
        step = sol - q
        ratio = np.max(np.abs(step) / self._step_limit, axis=1)
        inside = (ratio <= 1.0) & np.all((sol >= self._lower) & (sol <= self._upper), axis=1)
        q_new = np.where(inside[:, None], sol, np.clip(q + step / np.maximum(ratio, 1.0)[:, None],
                                                        self._lower, self._upper))
        if fk is None:
            new_tip, new_rot, _ = self.chain.forward(q_new)
        else:
            (new_tip, new_rot, new_jac), fresh = fk
            redo = np.flatnonzero(~(inside & fresh))
            if len(redo):
                t, r, j = forward_jacobian(self.chain, q_new[redo])
                new_tip[redo], new_rot[redo], new_jac[redo] = t, r, j
            assert self.jac is not None
            self.jac[idx] = new_jac
        self.q[idx], self.tip[idx], self.rot[idx] = q_new, new_tip, new_rot
        return new_tip.copy()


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
    return turn @ rot
