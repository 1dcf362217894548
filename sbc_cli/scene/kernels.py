"""Compiled per-arm loops of the MICO chain (numba): FK, Jacobian, the control-step rule, IK.

`sbc_cli.scene.kinematics` calls these for many arms at once: each kernel
loops over the arms and runs scalar code on each, so an arm's numbers depend
only on its own inputs, never on the batch (a test checks this bit for bit).
The arithmetic is IEEE double precision without fast-math (no reassociation,
no fused multiply-add), compiled once per machine and cached beside this file.
Each rule lives in one helper used by every kernel that needs it:

- `_fk`: the chain's forward kinematics (tip position, orientation, Jacobian);
- `_targets`: the step rule's aim (at most `max_step` toward the command) and
  orientation target (toward the tool-down orientation by at most `max_turn`);
- `_ik`: damped least squares, the iteration PyBullet's solver runs;
- `_limit`: the joint step scaled to the joint speed limits, clamped to the
  joint limits.

The constants and their reasons are in `sbc_cli.scene.kinematics`. This module
knows nothing of scenes, trials or logs.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

# numba compiles each kernel for the argument types it is called with; these
# annotations are what the callers in sbc_cli.scene.kinematics pass
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

__all__ = ["fk_batch", "targets_batch", "ik_batch", "limit_batch", "move_batch"]


@njit(cache=True)
def _fk(q: F64, po: F64, ro: F64, tip_p: F64, tip_r: F64, t_out: F64, r_out: F64, j_out: F64,
        jacobian: bool) -> None:
    """FK of one arm at joint angles q (6,): tip (3,), orientation (3, 3), Jacobian (6, 6).

    Joint j's frame is the parent frame times its origin (po[j], ro[j]) times
    Rz(q[j]); the tip is the last frame times (tip_p, tip_r). The Jacobian's
    rows are the tip's linear then angular velocity per joint rate.
    """
    r = np.empty((3, 3))
    m = np.empty((3, 3))
    pts = np.empty((6, 3))
    axs = np.empty((6, 3))
    px, py, pz = po[0, 0], po[0, 1], po[0, 2]
    for j in range(6):
        c, s = math.cos(q[j]), math.sin(q[j])
        for i in range(3):  # m = ro[j] @ Rz(q[j])
            a0, a1 = ro[j, i, 0], ro[j, i, 1]
            m[i, 0] = a0 * c + a1 * s
            m[i, 1] = a1 * c - a0 * s
            m[i, 2] = ro[j, i, 2]
        if j == 0:
            r[:, :] = m
        else:
            ox, oy, oz = po[j, 0], po[j, 1], po[j, 2]
            px, py, pz = (px + (r[0, 0] * ox + r[0, 1] * oy + r[0, 2] * oz),
                          py + (r[1, 0] * ox + r[1, 1] * oy + r[1, 2] * oz),
                          pz + (r[2, 0] * ox + r[2, 1] * oy + r[2, 2] * oz))
            for i in range(3):  # r = r @ m
                b0, b1, b2 = r[i, 0], r[i, 1], r[i, 2]
                for k in range(3):
                    r[i, k] = b0 * m[0, k] + b1 * m[1, k] + b2 * m[2, k]
        pts[j, 0], pts[j, 1], pts[j, 2] = px, py, pz
        axs[j, 0], axs[j, 1], axs[j, 2] = r[0, 2], r[1, 2], r[2, 2]
    tx, ty, tz = tip_p[0], tip_p[1], tip_p[2]
    for i in range(3):
        t_out[i] = (px, py, pz)[i] + (r[i, 0] * tx + r[i, 1] * ty + r[i, 2] * tz)
        for k in range(3):
            r_out[i, k] = r[i, 0] * tip_r[0, k] + r[i, 1] * tip_r[1, k] + r[i, 2] * tip_r[2, k]
    if jacobian:
        for j in range(6):
            vx, vy, vz = t_out[0] - pts[j, 0], t_out[1] - pts[j, 1], t_out[2] - pts[j, 2]
            ax, ay, az = axs[j, 0], axs[j, 1], axs[j, 2]
            j_out[0, j] = ay * vz - az * vy
            j_out[1, j] = az * vx - ax * vz
            j_out[2, j] = ax * vy - ay * vx
            j_out[3, j], j_out[4, j], j_out[5, j] = ax, ay, az


@njit(cache=True)
def _rotvec(a: F64, b: F64, out: F64, at: int) -> None:
    """The rotation vector (axis times angle) of a @ b^T into out[at:at + 3]."""
    m = np.empty((3, 3))
    for i in range(3):
        for k in range(3):
            m[i, k] = a[i, 0] * b[k, 0] + a[i, 1] * b[k, 1] + a[i, 2] * b[k, 2]
    cos = min(1.0, max(-1.0, (m[0, 0] + m[1, 1] + m[2, 2] - 1.0) / 2.0))
    angle = math.acos(cos)
    sin = math.sin(angle)
    f = 0.5 if sin < 1e-9 else angle / (2.0 * sin)
    out[at] = (m[2, 1] - m[1, 2]) * f
    out[at + 1] = (m[0, 2] - m[2, 0]) * f
    out[at + 2] = (m[1, 0] - m[0, 1]) * f


@njit(cache=True)
def _targets(tip: F64, cur: F64, target: F64, tool_rot: F64, max_step: float, max_turn: float,
             aim: F64, orient: F64) -> None:
    """The step rule's aim (3,) and orientation target (3, 3) for one arm."""
    dx, dy, dz = target[0] - tip[0], target[1] - tip[1], target[2] - tip[2]
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    scale = max_step / dist if dist > max_step else 1.0
    aim[0], aim[1], aim[2] = tip[0] + scale * dx, tip[1] + scale * dy, tip[2] + scale * dz
    w = np.empty(3)
    _rotvec(tool_rot, cur, w, 0)
    angle = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if not angle > max_turn:
        orient[:, :] = tool_rot
        return
    # turn `cur` by max_turn about w's axis (Rodrigues), toward the tool-down target
    kx, ky, kz = w[0] / angle, w[1] / angle, w[2] / angle
    s, c = math.sin(max_turn), 1.0 - math.cos(max_turn)
    k = np.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]])
    turn = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            kk = k[i, 0] * k[0, j] + k[i, 1] * k[1, j] + k[i, 2] * k[2, j]
            turn[i, j] = (1.0 if i == j else 0.0) + s * k[i, j] + c * kk
    for i in range(3):
        for j in range(3):
            orient[i, j] = turn[i, 0] * cur[0, j] + turn[i, 1] * cur[1, j] + turn[i, 2] * cur[2, j]


@njit(cache=True)
def _dls_step(jac: F64, err: F64, damping: float, dq: F64) -> None:
    """dq = (J^T J + damping I)^-1 J^T err, by Cholesky (symmetric positive definite)."""
    a = np.empty((6, 6))
    b = np.empty(6)
    for i in range(6):
        acc = 0.0
        for k in range(6):
            acc += jac[k, i] * err[k]
        b[i] = acc
        for j in range(i + 1):
            acc = 0.0
            for k in range(6):
                acc += jac[k, i] * jac[k, j]
            a[i, j] = acc + (damping if i == j else 0.0)
    low = np.zeros((6, 6))
    for i in range(6):
        for j in range(i + 1):
            acc = a[i, j]
            for k in range(j):
                acc -= low[i, k] * low[j, k]
            low[i, j] = math.sqrt(acc) if i == j else acc / low[j, j]
    y = np.empty(6)
    for i in range(6):
        acc = b[i]
        for k in range(i):
            acc -= low[i, k] * y[k]
        y[i] = acc / low[i, i]
    for i in range(5, -1, -1):
        acc = y[i]
        for k in range(i + 1, 6):
            acc -= low[k, i] * dq[k]
        dq[i] = acc / low[i, i]


@njit(cache=True)
def _ik(q: F64, tip: F64, rot: F64, jac: F64, aim: F64, orient: F64, po: F64, ro: F64, tip_p: F64,
        tip_r: F64, damping: float, iterations: int, residual: float, max_angle: float,
        sol: F64) -> bool:
    """Damped least squares from q (6,) with the FK (tip, rot, jac) at q, into sol (6,).

    At most `iterations` steps, each scaled to at most `max_angle` on any
    joint, stopping once the tip is within `residual` of the aim. tip, rot and
    jac are updated to each evaluated pose; returns whether they are the FK
    at sol (False when the last iteration moved sol without evaluating it).
    """
    err = np.empty(6)
    dq = np.empty(6)
    sol[:] = q
    for it in range(iterations):
        if it > 0:
            _fk(sol, po, ro, tip_p, tip_r, tip, rot, jac, True)
        ex, ey, ez = aim[0] - tip[0], aim[1] - tip[1], aim[2] - tip[2]
        if ex * ex + ey * ey + ez * ez < residual * residual:
            return True
        err[0], err[1], err[2] = ex, ey, ez
        _rotvec(orient, rot, err, 3)
        _dls_step(jac, err, damping, dq)
        big = 0.0
        for j in range(6):
            big = max(big, abs(dq[j]))
        f = max_angle / big if big > max_angle else 1.0
        for j in range(6):
            sol[j] = sol[j] + dq[j] * f
    return False


@njit(cache=True)
def _limit(q: F64, sol: F64, step_limit: F64, lower: F64, upper: F64) -> bool:
    """q (6,) moved toward sol in place: the whole step scaled to the joint speed limits,
    clamped to the joint limits. Returns whether sol was taken as it is."""
    ratio = 0.0
    inside = True
    for j in range(6):
        ratio = max(ratio, abs(sol[j] - q[j]) / step_limit[j])
        inside = inside and sol[j] >= lower[j] and sol[j] <= upper[j]
    if inside and ratio <= 1.0:
        q[:] = sol
        return True
    div = max(ratio, 1.0)
    for j in range(6):
        q[j] = min(max(q[j] + (sol[j] - q[j]) / div, lower[j]), upper[j])
    return False


@njit(cache=True)
def fk_batch(q: F64, po: F64, ro: F64, tip_p: F64, tip_r: F64, tip: F64, rot: F64, jac: F64,
             jacobian: bool) -> None:
    """FK of every arm: q (n, 6) -> tip (n, 3), rot (n, 3, 3) and, if asked, jac (n, 6, 6)."""
    for a in range(q.shape[0]):
        _fk(q[a], po, ro, tip_p, tip_r, tip[a], rot[a], jac[a if jacobian else 0], jacobian)


@njit(cache=True)
def targets_batch(idx: I64, tip: F64, rot: F64, target: F64, tool_rot: F64, max_step: float,
                  max_turn: float, aim: F64, orient: F64) -> None:
    """The step rule's aims (A, 3) and orientation targets (A, 3, 3) of arms idx (A,)."""
    for r in range(idx.shape[0]):
        a = idx[r]
        _targets(tip[a], rot[a], target[r], tool_rot, max_step, max_turn, aim[r], orient[r])


@njit(cache=True)
def ik_batch(q: F64, tip: F64, rot: F64, jac: F64, aim: F64, orient: F64, po: F64, ro: F64,
             tip_p: F64, tip_r: F64, damping: float, iterations: int, residual: float,
             max_angle: float, sol: F64) -> None:
    """`_ik` of every arm (rows), from q with the FK (tip, rot, jac) there, into sol."""
    for a in range(q.shape[0]):
        _ik(q[a], tip[a], rot[a], jac[a], aim[a], orient[a], po, ro, tip_p, tip_r, damping,
            iterations, residual, max_angle, sol[a])


@njit(cache=True)
def limit_batch(idx: I64, sol: F64, q: F64, tip: F64, rot: F64, jac: F64, po: F64, ro: F64,
                tip_p: F64, tip_r: F64, step_limit: F64, lower: F64, upper: F64) -> None:
    """Arms idx (A,) moved toward their IK solutions sol (A, 6) within the limits, then FK."""
    for r in range(idx.shape[0]):
        a = idx[r]
        _limit(q[a], sol[r], step_limit, lower, upper)
        _fk(q[a], po, ro, tip_p, tip_r, tip[a], rot[a], jac[a], True)


@njit(cache=True)
def move_batch(idx: I64, target: F64, q: F64, tip: F64, rot: F64, jac: F64, tool_rot: F64,
               max_step: float, max_turn: float, po: F64, ro: F64, tip_p: F64, tip_r: F64,
               damping: float, iterations: int, residual: float, max_angle: float, step_limit: F64,
               lower: F64, upper: F64) -> None:
    """One control step of arms idx (A,) toward target (A, 3) with the DLS IK, in place."""
    aim = np.empty(3)
    orient = np.empty((3, 3))
    sol = np.empty(6)
    for r in range(idx.shape[0]):
        a = idx[r]
        _targets(tip[a], rot[a], target[r], tool_rot, max_step, max_turn, aim, orient)
        fresh = _ik(q[a], tip[a], rot[a], jac[a], aim, orient, po, ro, tip_p, tip_r, damping,
                    iterations, residual, max_angle, sol)
        if not (_limit(q[a], sol, step_limit, lower, upper) and fresh):
            _fk(q[a], po, ro, tip_p, tip_r, tip[a], rot[a], jac[a], True)
