"""The task-space DLS step's arithmetic, compiled (numba): kinematics, errors, solve, potentials.

:class:`skills.control.dls.TaskSpaceDls` hands one servo step to :func:`dls_step`, which does
all of it in one compiled call: forward kinematics of a chain of 1-DoF joints
(:class:`skills.kinematics.model.KinematicTree`) and the frames' poses, the task frames'
world-aligned Jacobians, the squeeze (eq. 6: the line between the F/T sensors, the projected
force, the generalized damper's integrator and the set-point shifts), the task error (saturated
position, quaternion vector part, ``J_rep``), the damped least-squares rates (eq. 3, Cholesky),
the joint-limit, wall and keep-in-view potentials (eq. 4) and the set-point integration. In
Python the same step took about 30 numpy and 10 pinocchio calls plus some 300 float operations.

The formulas are the numpy path's (``TaskSpaceDls(..., compiled=False)``, the reference the
tests compare against): the float arithmetic of the errors and the squeeze in the same order;
kinematics, the matrix products and the solve in index order, where pinocchio and BLAS sum in
their own order, so results agree to rounding (1e-15 relative), not bit for bit. No
``fastmath``. ``cache=True``: the machine code is written beside this file (``__pycache__``)
the first time a process compiles it (seconds) and loaded from there by later processes.

Potentials are rows of ``potentials`` (shape (m, 11)), evaluated in row order; column 0 is the
kind, 1 the gain gamma [1/s], 2 the frame row (walls, views):

- :data:`JOINT_LIMIT`: the band's inner edges are ``band_lo`` / ``band_hi`` (over ``q_full``);
- :data:`WALL`: centre 3-5 [m], inward unit normal 6-8, margin 9 [m], ``n . c`` 10 [m];
- :data:`VIEW`: target 3-5 [m], ``cos_max`` 6.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

JOINT_LIMIT, WALL, VIEW = 0, 1, 2
"""Potential kinds (column 0 of a ``potentials`` row)."""

GAINS = (
    "position_gain_per_s",
    "orientation_gain_per_s",
    "max_position_error_m",
    "damping",
    "max_joint_speed_rad_s",
    "dt_s",
)
"""The entries of :func:`dls_step`'s ``gains`` array, in order (``dt_s`` 0: rates only)."""

SQUEEZE = (
    "enabled",
    "have_wrenches",
    "force_n",
    "gain_m_per_n_s",
    "beta_in",
    "beta_out",
    "dead_zone_n",
    "max_offset_m",
    "frozen",
    "offset_m",
    "held_offset_m",
)
"""The entries of :func:`dls_step`'s ``squeeze`` array, in order (``offset_m`` is updated)."""


@njit(cache=True)
def forward_kinematics(
    q: np.ndarray,
    parents: np.ndarray,
    placements: np.ndarray,
    axes: np.ndarray,
    prismatic: np.ndarray,
    q_index: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
) -> None:
    """World rotation ``R[j]`` (3x3) and origin ``p[j]`` [m] of every joint frame at ``q``.

    ``T_world_j = T_world_parent placement_j motion_j(q)``, parents before children; a revolute
    joint's motion is the rotation by ``q`` about its unit axis (Rodrigues), a prismatic one's
    the translation ``q axis``.
    """
    nj = parents.shape[0]
    Rl = np.empty((3, 3))
    pl = np.empty(3)
    for j in range(nj):
        x = q[q_index[j]]
        P = placements[j]
        ux, uy, uz = axes[j, 0], axes[j, 1], axes[j, 2]
        if prismatic[j]:
            for r in range(3):
                for c in range(3):
                    Rl[r, c] = P[r, c]
                pl[r] = P[r, 3] + (P[r, 0] * ux + P[r, 1] * uy + P[r, 2] * uz) * x
        else:
            s, c1 = math.sin(x), math.cos(x)
            v = 1.0 - c1
            m00, m01, m02 = c1 + v * ux * ux, v * ux * uy - s * uz, v * ux * uz + s * uy
            m10, m11, m12 = v * ux * uy + s * uz, c1 + v * uy * uy, v * uy * uz - s * ux
            m20, m21, m22 = v * ux * uz - s * uy, v * uy * uz + s * ux, c1 + v * uz * uz
            for r in range(3):
                a, b, d = P[r, 0], P[r, 1], P[r, 2]
                Rl[r, 0] = a * m00 + b * m10 + d * m20
                Rl[r, 1] = a * m01 + b * m11 + d * m21
                Rl[r, 2] = a * m02 + b * m12 + d * m22
                pl[r] = P[r, 3]
        par = parents[j]
        if par < 0:
            for r in range(3):
                for c in range(3):
                    R[j, r, c] = Rl[r, c]
                p[j, r] = pl[r]
        else:
            for r in range(3):
                for c in range(3):
                    R[j, r, c] = (
                        R[par, r, 0] * Rl[0, c]
                        + R[par, r, 1] * Rl[1, c]
                        + (R[par, r, 2] * Rl[2, c])
                    )
                p[j, r] = p[par, r] + (
                    R[par, r, 0] * pl[0] + R[par, r, 1] * pl[1] + R[par, r, 2] * pl[2]
                )


@njit(cache=True)
def frame_poses_into(
    R: np.ndarray,
    p: np.ndarray,
    frame_joints: np.ndarray,
    frame_placements: np.ndarray,
    poses: np.ndarray,
) -> None:
    """``T_world_frame = T_world_joint placement`` (4x4) of every frame into ``poses``."""
    for f in range(frame_joints.shape[0]):
        j = frame_joints[f]
        P = frame_placements[f]
        T = poses[f]
        if j < 0:
            for r in range(3):
                for c in range(4):
                    T[r, c] = P[r, c]
        else:
            for r in range(3):
                for c in range(3):
                    T[r, c] = R[j, r, 0] * P[0, c] + R[j, r, 1] * P[1, c] + R[j, r, 2] * P[2, c]
                T[r, 3] = (
                    p[j, r] + (R[j, r, 0] * P[0, 3] + R[j, r, 1] * P[1, 3]) + (R[j, r, 2] * P[2, 3])
                )
        T[3, 0], T[3, 1], T[3, 2], T[3, 3] = 0.0, 0.0, 0.0, 1.0


@njit(cache=True)
def frame_jacobian_into(
    R: np.ndarray,
    p: np.ndarray,
    axes: np.ndarray,
    prismatic: np.ndarray,
    q_index: np.ndarray,
    moves: np.ndarray,
    origin: np.ndarray,
    J: np.ndarray,
) -> None:
    """World-aligned Jacobian (6, nv) at ``origin`` [m] of a frame moved by the joints
    ``moves`` (bool per joint) into ``J`` (rows 0-2 linear [m/s], 3-5 angular [rad/s])."""
    J[:, :] = 0.0
    for j in range(moves.shape[0]):
        if not moves[j]:
            continue
        ux, uy, uz = axes[j, 0], axes[j, 1], axes[j, 2]
        ax = R[j, 0, 0] * ux + R[j, 0, 1] * uy + R[j, 0, 2] * uz
        ay = R[j, 1, 0] * ux + R[j, 1, 1] * uy + R[j, 1, 2] * uz
        az = R[j, 2, 0] * ux + R[j, 2, 1] * uy + R[j, 2, 2] * uz
        col = q_index[j]
        if prismatic[j]:
            J[0, col], J[1, col], J[2, col] = ax, ay, az
        else:
            dx, dy, dz = origin[0] - p[j, 0], origin[1] - p[j, 1], origin[2] - p[j, 2]
            J[0, col] = ay * dz - az * dy
            J[1, col] = az * dx - ax * dz
            J[2, col] = ax * dy - ay * dx
            J[3, col], J[4, col], J[5, col] = ax, ay, az


@njit(cache=True)
def quaternion_wxyz(
    r00: float,
    r01: float,
    r02: float,
    r10: float,
    r11: float,
    r12: float,
    r20: float,
    r21: float,
    r22: float,
) -> tuple[float, float, float, float]:
    """``skills.control.orientation.quaternion_wxyz`` (Shepperd), the same float operations."""
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        n = -n
    return w / n, x / n, y / n, z / n


@njit(cache=True)
def _solve_spd(A: np.ndarray, b: np.ndarray) -> bool:
    """Solve ``A x = b`` for SPD ``A`` (lower triangle read) by Cholesky, ``x`` into ``b``.
    False (``b`` partly written) when ``A`` is not positive definite.

    ``skills.control.hybrid_kernel._cholesky_solve`` is its twin (upper triangle, matrix
    right-hand side), kept in each kernel's own file on purpose: numba's ``cache=True`` does not
    notice a change in a jitted function imported from another file (the caller's cached machine
    code keeps the old callee), so each cached kernel calls only functions of its own file."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    for i in range(n):
        t = b[i]
        for k in range(i):
            t -= L[i, k] * b[k]
        b[i] = t / L[i, i]
    for i in range(n - 1, -1, -1):
        t = b[i]
        for k in range(i + 1, n):
            t -= L[k, i] * b[k]
        b[i] = t / L[i, i]
    return True


@njit(cache=True)
def dls_step(
    q: np.ndarray,
    q_full: np.ndarray,
    cols: np.ndarray,
    parents: np.ndarray,
    placements: np.ndarray,
    axes: np.ndarray,
    prismatic: np.ndarray,
    q_index: np.ndarray,
    frame_joints: np.ndarray,
    frame_placements: np.ndarray,
    moves: np.ndarray,
    n_task: int,
    targets: np.ndarray,
    gains: np.ndarray,
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    squeeze: np.ndarray,
    sensor_rows: np.ndarray,
    wrenches: np.ndarray,
    potentials: np.ndarray,
    band_lo: np.ndarray,
    band_hi: np.ndarray,
    status: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """One servo step of the task-space DLS (``skills.control.dls`` module docstring).

    Args:
        q: the group's joints (n) [rad]: the set point the kinematics are evaluated at.
        q_full: the model's configuration (nq); the group's entries ``cols`` are set to ``q``.
        parents .. q_index: the chain (``KinematicTree``); frame_joints, frame_placements,
            moves: its frames (task frames first, then the sensors', walls' and cameras').
        n_task: k, the task frames. targets: their targets (k, 4, 4), without squeeze shifts.
        gains: :data:`GAINS`. q_lo, q_hi: the group's limits [rad] (used when ``dt_s`` > 0).
        squeeze: :data:`SQUEEZE` (``offset_m`` updated). sensor_rows: the frame rows of the
            left and right F/T sensors. wrenches: their wrenches (2, 6) [N, N m] (read when
            ``have_wrenches``).
        potentials: rows as in the module docstring (m, 11); band_lo, band_hi: the
            joint-limit band's inner edges over ``q_full`` [rad].
        status: written: per task frame the unsaturated position error [m], then per frame
            the orientation error angle [rad], then squeeze force, left and right palm forces
            [N], the squeeze offset [m] and the squeeze line (3).

    Returns:
        (the task frames' poses (k, 4, 4), fresh; the rates (n) [rad/s] when ``dt_s`` is 0,
        else the new set point ``clip(q + dt_s rates, q_lo, q_hi)`` [rad], fresh).
    """
    n = cols.shape[0]
    nv = q_full.shape[0]
    nj = parents.shape[0]
    nf = frame_joints.shape[0]
    k = n_task
    for i in range(n):
        q_full[cols[i]] = q[i]
    R = np.empty((nj, 3, 3))
    p = np.empty((nj, 3))
    forward_kinematics(q_full, parents, placements, axes, prismatic, q_index, R, p)
    poses = np.empty((nf, 4, 4))
    frame_poses_into(R, p, frame_joints, frame_placements, poses)
    J_full = np.empty((k, 6, nv))
    for i in range(k):
        frame_jacobian_into(R, p, axes, prismatic, q_index, moves[i], poses[i, :3, 3], J_full[i])
    kp, ko, max_e = gains[0], gains[1], gains[2]
    damping, v_max, dt = gains[3], gains[4], gains[5]
    # the squeeze (eq. 6): line, projected forces, the damper's integrator, the shifts
    shifts = np.zeros((k, 3))
    status_k = 2 * k
    if squeeze[0] != 0.0:
        il, ir = sensor_rows[0], sensor_rows[1]
        ax = poses[ir, 0, 3] - poses[il, 0, 3]
        ay = poses[ir, 1, 3] - poses[il, 1, 3]
        az = poses[ir, 2, 3] - poses[il, 2, 3]
        nrm = math.sqrt(ax * ax + ay * ay + az * az)
        if nrm < 1e-9:
            raise ValueError("squeeze: the two F/T sensors coincide; the squeeze line is undefined")
        ax, ay, az = ax / nrm, ay / nrm, az / nrm
        f = f_l = f_r = math.nan
        if squeeze[1] != 0.0:
            f_l = abs(wrenches[0, 0] * ax + wrenches[0, 1] * ay + wrenches[0, 2] * az)
            f_r = abs(wrenches[1, 0] * ax + wrenches[1, 1] * ay + wrenches[1, 2] * az)
            f = 0.5 * (f_l + f_r)
            if squeeze[8] == 0.0:  # not frozen: GeneralizedDamperSqueeze.update
                err = squeeze[2] - f
                rate = 0.0
                if not abs(err) <= squeeze[6]:
                    beta = squeeze[4] if err > 0 else squeeze[5]
                    rate = beta * squeeze[3] * err
                lim = squeeze[7]
                squeeze[9] = min(lim, max(-lim, squeeze[9] + rate * dt))
        s = squeeze[9] - squeeze[10]
        shifts[0, 0], shifts[0, 1], shifts[0, 2] = s * ax, s * ay, s * az
        shifts[1, 0], shifts[1, 1], shifts[1, 2] = -s * ax, -s * ay, -s * az
        status[status_k] = f
        status[status_k + 1] = f_l
        status[status_k + 2] = f_r
        status[status_k + 3] = squeeze[9]
        status[status_k + 4] = ax
        status[status_k + 5] = ay
        status[status_k + 6] = az
    # the task error -K e and J_a = blockdiag(I, J_rep) J over the group's columns (eq. 3)
    m = 6 * k
    b = np.empty(m)
    Ja = np.empty((m, n))
    for i in range(k):
        T = poses[i]
        D = targets[i]
        dx = T[0, 3] - (D[0, 3] + shifts[i, 0])
        dy = T[1, 3] - (D[1, 3] + shifts[i, 1])
        dz = T[2, 3] - (D[2, 3] + shifts[i, 2])
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dist > max_e:
            scale = max_e / dist
            dx, dy, dz = dx * scale, dy * scale, dz * scale
        e = np.empty((3, 3))  # R R_d^T
        for r in range(3):
            for c in range(3):
                e[r, c] = T[r, 0] * D[c, 0] + T[r, 1] * D[c, 1] + T[r, 2] * D[c, 2]
        eta, ex, ey, ez = quaternion_wxyz(
            e[0, 0], e[0, 1], e[0, 2], e[1, 0], e[1, 1], e[1, 2], e[2, 0], e[2, 1], e[2, 2]
        )
        b[6 * i], b[6 * i + 1], b[6 * i + 2] = -kp * dx, -kp * dy, -kp * dz
        b[6 * i + 3], b[6 * i + 4], b[6 * i + 5] = -ko * ex, -ko * ey, -ko * ez
        hx, hy, hz, h = 0.5 * ex, 0.5 * ey, 0.5 * ez, 0.5 * eta
        Jf = J_full[i]
        for c in range(n):
            col = cols[c]
            Ja[6 * i, c] = Jf[0, col]
            Ja[6 * i + 1, c] = Jf[1, col]
            Ja[6 * i + 2, c] = Jf[2, col]
            wx, wy, wz = Jf[3, col], Jf[4, col], Jf[5, col]
            Ja[6 * i + 3, c] = h * wx + hz * wy - hy * wz
            Ja[6 * i + 4, c] = -hz * wx + h * wy + hx * wz
            Ja[6 * i + 5, c] = hy * wx - hx * wy + h * wz
        status[i] = dist
        status[k + i] = 2.0 * math.asin(min(1.0, math.sqrt(ex * ex + ey * ey + ez * ez)))
    A = np.empty((m, m))
    for r in range(m):
        for c in range(r + 1):
            t = 0.0
            for j in range(n):
                t += Ja[r, j] * Ja[c, j]
            A[r, c] = t
            A[c, r] = t
        A[r, r] += damping
    x = b.copy()
    if not _solve_spd(A, x):  # semi-definite (no damping at a singularity): a general solve
        x[:] = np.linalg.solve(A, b)
    dq = np.empty(n)
    for c in range(n):
        t = 0.0
        for r in range(m):
            t += x[r] * Ja[r, c]
        dq[c] = t
    # potentials (eq. 4), in their order: dq -= gamma grad U over the group's columns
    J_pot = np.empty((6, nv))
    for row in range(potentials.shape[0]):
        kind = int(potentials[row, 0])
        gain = potentials[row, 1]
        if kind == JOINT_LIMIT:
            value = 0.0
            for i in range(nv):
                u = max(0.0, q_full[i] - band_hi[i])
                lo = max(0.0, band_lo[i] - q_full[i])
                value += u * u + lo * lo
            if value > 0.0:
                for c in range(n):
                    i = cols[c]
                    g = max(0.0, q_full[i] - band_hi[i]) - max(0.0, band_lo[i] - q_full[i])
                    dq[c] -= gain * g
            continue
        fr = int(potentials[row, 2])
        T = poses[fr]
        if fr < k:
            Jp = J_full[fr]
        else:
            frame_jacobian_into(R, p, axes, prismatic, q_index, moves[fr], T[:3, 3], J_pot)
            Jp = J_pot
        if kind == WALL:
            px, py, pz = T[0, 3], T[1, 3], T[2, 3]
            nx, ny, nz = potentials[row, 6], potentials[row, 7], potentials[row, 8]
            margin = potentials[row, 9]
            if nx * px + ny * py + nz * pz - potentials[row, 10] >= margin:
                continue  # the feasible side, off the band (VirtualWall.compute's test)
            cx, cy, cz = potentials[row, 3], potentials[row, 4], potentials[row, 5]
            depth = max(0.0, margin - (nx * (px - cx) + ny * (py - cy) + nz * (pz - cz)))
            if depth == 0.0:
                continue
            gx, gy, gz = -depth * nx, -depth * ny, -depth * nz
            for c in range(n):
                col = cols[c]
                dq[c] -= gain * (Jp[0, col] * gx + Jp[1, col] * gy + Jp[2, col] * gz)
        else:  # VIEW
            tx, ty, tz, cos_max = (
                potentials[row, 3],
                potentials[row, 4],
                potentials[row, 5],
                potentials[row, 6],
            )
            zx, zy, zz = T[0, 2], T[1, 2], T[2, 2]
            dx, dy, dz = tx - T[0, 3], ty - T[1, 3], tz - T[2, 3]
            range_m = math.sqrt(dx * dx + dy * dy + dz * dz)
            if range_m < 1e-9:
                continue
            ux, uy, uz = dx / range_m, dy / range_m, dz / range_m
            fz = zx * ux + zy * uy + zz * uz
            depth = max(0.0, cos_max - fz)
            if depth == 0.0:
                continue
            grad = np.empty(6)
            grad[0] = depth * ((zx - fz * ux) / range_m)
            grad[1] = depth * ((zy - fz * uy) / range_m)
            grad[2] = depth * ((zz - fz * uz) / range_m)
            grad[3] = -depth * (zy * uz - zz * uy)
            grad[4] = -depth * (zz * ux - zx * uz)
            grad[5] = -depth * (zx * uy - zy * ux)
            for c in range(n):
                col = cols[c]
                t = 0.0
                for a in range(6):
                    t += Jp[a, col] * grad[a]
                dq[c] -= gain * t
    out = np.empty(n)
    for c in range(n):  # comparisons, not min/max: a NaN rate stays NaN (the manager holds)
        v = dq[c]
        if v > v_max:
            v = v_max
        elif v < -v_max:
            v = -v_max
        if dt > 0.0:
            v = v * dt + q[c]
            if v < q_lo[c]:
                v = q_lo[c]
            elif v > q_hi[c]:
                v = q_hi[c]
        out[c] = v
    return poses[:k].copy(), out


def warm_up() -> None:
    """Load (or compile, the first time on a machine) :func:`dls_step` for the argument types
    ``TaskSpaceDls`` passes (C-ordered float64, int64 and bool arrays, an int).

    Runs on import, so the cost (the first numba call of a process initialises its compiler,
    about a CPU-second; the cached code then loads in milliseconds) is paid where the module is
    imported (a servo manager's build, a sweep's warm server), not in a servo step.
    """
    q = np.zeros(2)
    placements = np.zeros((2, 3, 4))
    placements[:, :, :3] = np.eye(3)
    axes = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    frame_placements = np.zeros((2, 3, 4))
    frame_placements[:, :, :3] = np.eye(3)
    frame_placements[:, 0, 3] = (0.5, 0.6)
    potentials = np.zeros((3, 11))
    potentials[:, 0] = (JOINT_LIMIT, WALL, VIEW)
    potentials[1:, 6] = 1.0
    squeeze = np.zeros(len(SQUEEZE))
    squeeze[[0, 1, 7]] = (1.0, 1.0, 0.1)
    for dt_s in (0.0, 1e-3):
        dls_step(
            q, np.zeros(2), np.arange(2), np.array([-1, 0]), placements, axes,
            np.zeros(2, dtype=np.bool_), np.arange(2), np.array([1, 1]), frame_placements,
            np.ones((2, 2), dtype=np.bool_), 2, np.stack([np.eye(4), np.eye(4)]),
            np.array([1.0, 1.0, 0.05, 1e-3, 0.5, dt_s]), q - 1.0, q + 1.0, squeeze,
            np.array([0, 1]), np.zeros((2, 6)), potentials, q - 1.0, q + 1.0,
            np.zeros(2 * 2 + 7),
        )  # fmt: skip


warm_up()
