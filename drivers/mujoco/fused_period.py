"""The MuJoCo JointIO's servo-period arithmetic, compiled (numba): the sample and the drives.

Per servo period the JointIO samples the driven joints and the wrist F/T sensors
(:meth:`~drivers.mujoco.joint_io.MujocoJointIO.read`) and, after the servo manager's step,
turns the commands into actuator controls (:meth:`~drivers.mujoco.joint_io.MujocoJointIO.actuate`).
In numpy each was some 20-40 small calls (copies, clips, ``np.where``, the dead-time line's
deque); here each is one compiled call on preallocated arrays:

- :func:`sample_plain`: the noise- and dropout-free sample (``FaultOptions`` without noise and
  dropouts): q, dq, the actuator torques and every sensor's environment wrench
  (:meth:`~drivers.mujoco.ft_sensor.WristFtSensor.read`'s formula) into one fresh buffer;
- :func:`position_drive`: :class:`~drivers.mujoco.drives.PositionDrive` (velocity commands
  integrated, the limits' clip) followed by the
  :class:`~drivers.mujoco.industrial.DeadTimeLagGenerator` (its delay line an ``(d + 1, n)``
  ring) and the ``ctrl`` write;
- :func:`impedance_drive`: :class:`~drivers.mujoco.drives.ImpedanceDrive`'s joint impedance and
  torque pass-through, the torque clip and the ``ctrl`` write.

Bit for bit the numpy path's results (the tests compare them): element-wise IEEE operations in
the same order, no ``fastmath`` (so no fused multiply-adds), and :func:`np_max` /
:func:`np_min` with numpy's ``maximum`` / ``minimum`` semantics (a NaN in either operand
propagates; of two equal values, signed zeros included, the second is returned).
``cache=True``: the machine code is written beside this file the first time a process compiles
it and loaded from there later.
"""

from __future__ import annotations

import numpy as np
from numba import njit

POSITION, VELOCITY, TORQUE = 0, 1, 2
"""Command mode codes (``drivers.mujoco.drives.MODE_CODES``)."""


@njit(cache=True, inline="always")
def np_max(a: float, b: float) -> float:
    """``np.maximum(a, b)``: ``a`` when ``a > b`` or ``a`` is NaN, else ``b``."""
    return a if (a > b or a != a) else b


@njit(cache=True, inline="always")
def np_min(a: float, b: float) -> float:
    """``np.minimum(a, b)``: ``a`` when ``a < b`` or ``a`` is NaN, else ``b``."""
    return a if (a < b or a != a) else b


@njit(cache=True)
def sample_plain(
    qpos: np.ndarray,
    qvel: np.ndarray,
    qfrc: np.ndarray,
    qadr: np.ndarray,
    dofadr: np.ndarray,
    site_xmat: np.ndarray,
    sensordata: np.ndarray,
    ft_index: np.ndarray,
    ft_values: np.ndarray,
) -> np.ndarray:
    """One noise-free sample into a fresh buffer ``[q | dq | tau | wrench_0 | wrench_1 ...]``.

    Args:
        qpos: the simulation's positions ``data.qpos``.
        qvel: velocities ``data.qvel``.
        qfrc: actuator forces ``data.qfrc_actuator`` [N m].
        qadr: position address per driven joint, shape (n,).
        dofadr: velocity address per driven joint, shape (n,).
        site_xmat: ``data.site_xmat``, shape (nsite, 9).
        sensordata: ``data.sensordata``.
        ft_index: per sensor (site id, force address, torque address), shape (k, 3).
        ft_values: per sensor (centre of mass in the site frame [m], weight in world [N]),
            shape (k, 6).

    Returns:
        shape (3 n + 6 k,): q [rad], dq [rad/s], tau [N m], then each sensor's environment
        wrench (force [N], torque [N m], world axes at the sensor origin).
    """
    n = qadr.shape[0]
    k = ft_index.shape[0]
    out = np.empty(3 * n + 6 * k)
    for j in range(n):
        out[j] = qpos[qadr[j]]
        out[n + j] = qvel[dofadr[j]]
        out[2 * n + j] = qfrc[dofadr[j]]
    for s in range(k):
        R = site_xmat[ft_index[s, 0]]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = (
            R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8]
        )  # fmt: skip
        f0, t0 = ft_index[s, 1], ft_index[s, 2]
        fx, fy, fz = sensordata[f0], sensordata[f0 + 1], sensordata[f0 + 2]
        tx, ty, tz = sensordata[t0], sensordata[t0 + 1], sensordata[t0 + 2]
        cx, cy, cz = ft_values[s, 0], ft_values[s, 1], ft_values[s, 2]
        wx, wy, wz = ft_values[s, 3], ft_values[s, 4], ft_values[s, 5]
        ax = r00 * cx + r01 * cy + r02 * cz
        ay = r10 * cx + r11 * cy + r12 * cz
        az = r20 * cx + r21 * cy + r22 * cz
        o = 3 * n + 6 * s
        out[o] = -(r00 * fx + r01 * fy + r02 * fz) - wx
        out[o + 1] = -(r10 * fx + r11 * fy + r12 * fz) - wy
        out[o + 2] = -(r20 * fx + r21 * fy + r22 * fz) - wz
        out[o + 3] = -(r00 * tx + r01 * ty + r02 * tz) - (ay * wz - az * wy)
        out[o + 4] = -(r10 * tx + r11 * ty + r12 * tz) - (az * wx - ax * wz)
        out[o + 5] = -(r20 * tx + r21 * ty + r22 * tz) - (ax * wy - ay * wx)
    return out


@njit(cache=True)
def position_drive(
    codes: np.ndarray,
    values: np.ndarray,
    target: np.ndarray,
    limits: np.ndarray,
    dt_s: float,
    ring: np.ndarray,
    head: int,
    ref: np.ndarray,
    lag: np.ndarray,
    alpha: float,
    ctrl: np.ndarray,
    act: np.ndarray,
) -> int:
    """One period of the position drive (and the dead-time-lag generator when ``ring`` has rows).

    Args:
        codes: command mode code per joint (:data:`POSITION` or :data:`VELOCITY`), shape (n,).
        values: commanded position [rad] or velocity [rad/s] per joint, shape (n,).
        target: the drive's commanded position [rad], shape (n,): read and overwritten.
        limits: (q_min, q_max) [rad], shape (2, n).
        dt_s: servo period [s].
        ring: the generator's delay line, shape (d + 1, n) (0 rows: no generator).
        head: the ring row of the oldest command.
        ref: the generator's servo reference [rad], shape (n,): read and overwritten.
        lag: (step_min, step_max) per period [rad], shape (2, n).
        alpha: the lag's per-period gain ``1 - exp(-dt / T)``.
        ctrl: ``data.ctrl``.
        act: actuator per joint, shape (n,).

    Returns:
        the ring's new head (``head`` when there is no generator).
    """
    n = values.shape[0]
    for j in range(n):
        t = values[j] if codes[j] == POSITION else target[j] + values[j] * dt_s
        target[j] = np_min(np_max(t, limits[0, j]), limits[1, j])
    rows = ring.shape[0]
    if rows == 0:
        for j in range(n):
            ctrl[act[j]] = target[j]
        return head
    tail = (head + rows - 1) % rows  # the newest slot (deque: append, then popleft)
    for j in range(n):
        ring[tail, j] = target[j]
    for j in range(n):
        step = np_min(np_max(alpha * (ring[head, j] - ref[j]), lag[0, j]), lag[1, j])
        ref[j] = ref[j] + step
        ctrl[act[j]] = ref[j]
    return (head + 1) % rows


@njit(cache=True)
def impedance_drive(
    codes: np.ndarray,
    last: np.ndarray,
    values: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    target: np.ndarray,
    gains: np.ndarray,
    dt_s: float,
    tau: np.ndarray,
    ctrl: np.ndarray,
    act: np.ndarray,
) -> None:
    """One period of the impedance drive: ``tau = K (q_d - q) + D (dq_d - dq)`` or the torque.

    Args:
        codes: command mode code per joint, shape (n,).
        last: the previous period's codes (a joint leaving torque mode starts at ``q``), (n,).
        values: commanded position [rad], velocity [rad/s] or torque [N m] per joint, (n,).
        q: joint positions [rad], shape (n,).
        dq: joint velocities [rad/s], shape (n,).
        target: the impedance's position target [rad], shape (n,): read and overwritten.
        gains: (K [N m/rad], D [N m s/rad], tau_min, tau_max [N m]), shape (4, n).
        dt_s: servo period [s].
        tau: the commanded torque [N m], shape (n,): overwritten.
        ctrl: ``data.ctrl``.
        act: motor actuator per joint, shape (n,).
    """
    for j in range(values.shape[0]):
        c = codes[j]
        v = values[j]
        if c == POSITION:
            t = v
        elif c == VELOCITY:
            t = (q[j] if last[j] == TORQUE else target[j]) + v * dt_s
        else:
            t = q[j]
        target[j] = t
        dq_d = v if c == VELOCITY else 0.0
        u = v if c == TORQUE else gains[0, j] * (t - q[j]) + gains[1, j] * (dq_d - dq[j])
        tau[j] = np_min(np_max(u, gains[2, j]), gains[3, j])
        ctrl[act[j]] = tau[j]
