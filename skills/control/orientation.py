"""Orientation error as the vector part of a unit quaternion, and its representation Jacobian.

Kruse et al. express the gripper orientation error as the vector part ``eps`` of the quaternion
of ``R_e = R R_d^T`` (current times desired transposed, world frame). With ``omega`` the angular
velocity of the frame in world axes and ``R_d`` constant, the quaternion kinematics give::

    d eps / dt = 1/2 (eta I - [eps]x) omega        (representation Jacobian J_rep)

so the analytic Jacobian of the task ``[p; eps]`` is ``[J_v; J_rep J_omega]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ambidex.errors import SkillError


def quaternion_wxyz(r: Sequence[Sequence[float]]) -> tuple[float, float, float, float]:
    """Shepperd's method on a nested-sequence rotation (plain floats: this runs every servo
    step)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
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


def quaternion_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` of a rotation matrix, with ``w >= 0``.

    Args:
        R: 3x3 rotation matrix.

    Returns:
        shape (4,), scalar first.
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise SkillError(f"rotation must be 3x3, got shape {R.shape}")
    return np.array(quaternion_wxyz(R.tolist()))


def matrix_from_quaternion(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion ``(w, x, y, z)`` (normalised first)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[v]x`` of a 3-vector."""
    x, y, z = np.asarray(v, dtype=float).tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def orientation_error(R: np.ndarray, R_desired: np.ndarray) -> tuple[np.ndarray, float]:
    """Vector part ``eps`` and scalar part ``eta >= 0`` of the quaternion of ``R R_desired^T``.

    ``eps`` is zero exactly when the orientations agree; its norm is ``sin(angle / 2)``.

    Returns:
        ``(eps, eta)``: eps shape (3,) in world axes, eta a float.
    """
    Re = np.asarray(R, dtype=float) @ np.asarray(R_desired, dtype=float).T
    if Re.shape != (3, 3):
        raise SkillError(f"rotations must be 3x3, got shapes {np.shape(R)}, {np.shape(R_desired)}")
    w, x, y, z = quaternion_wxyz(Re.tolist())
    return np.array([x, y, z]), w


def representation_jacobian(eps: np.ndarray, eta: float) -> np.ndarray:
    """``J_rep = 1/2 (eta I - [eps]x)`` (3x3): ``d eps/dt = J_rep omega`` for world-frame omega."""
    x, y, z = 0.5 * float(eps[0]), 0.5 * float(eps[1]), 0.5 * float(eps[2])
    h = 0.5 * eta
    return np.array([[h, z, -y], [-z, h, x], [y, -x, h]])


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """Axis times angle [rad] of a rotation matrix (angle in [0, pi])."""
    q = quaternion_from_matrix(R)
    s = np.linalg.norm(q[1:])
    if s < 1e-12:
        return 2.0 * q[1:]
    return 2.0 * np.arctan2(s, q[0]) * q[1:] / s


def rodrigues_rows(
    rx: float, ry: float, rz: float
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
    """Rows of the rotation matrix of the axis-angle vector ``(rx, ry, rz)`` [rad], on floats.

    ``R = I + sin(a) K + (1 - cos(a)) K^2`` with ``K = [r / a]x`` (Rodrigues), ``K^2 = u u^T - I``
    written out; ``I + [r]x`` below 1e-12 rad. A smoother converts its rotation vector every
    servo step: this costs a fraction of the same formula on 3x3 arrays.
    """
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-12:
        return ((1.0, -rz, ry), (rz, 1.0, -rx), (-ry, rx, 1.0))
    x, y, z = rx / angle, ry / angle, rz / angle
    s, c1 = math.sin(angle), 1.0 - math.cos(angle)
    sx, sy, sz = s * x, s * y, s * z
    cxy, cxz, cyz = c1 * x * y, c1 * x * z, c1 * y * z
    return (
        (1.0 - c1 * (y * y + z * z), cxy - sz, cxz + sy),
        (cxy + sz, 1.0 - c1 * (x * x + z * z), cyz - sx),
        (cxz - sy, cyz + sx, 1.0 - c1 * (x * x + y * y)),
    )


def matrix_from_rotation_vector(r: np.ndarray) -> np.ndarray:
    """Rotation matrix of an axis-angle vector [rad] (Rodrigues, :func:`rodrigues_rows`)."""
    rx, ry, rz = np.asarray(r, dtype=float).reshape(3).tolist()
    return np.array(rodrigues_rows(rx, ry, rz))


class PoseDistance(NamedTuple):
    """How far a pose is from another: position distance [m] and rotation angle [rad]."""

    position_m: float
    angle_rad: float


_POSE_SHAPES = ((4, 4), (3, 4))
"""The array shapes :func:`pose_distance` takes (a homogeneous transform, or its top rows)."""


def pose_distance(T: np.ndarray, T_desired: np.ndarray) -> PoseDistance:
    """Distance of the origins [m] and angle of ``R R_desired^T`` [rad] (from ``|eps| =
    sin(angle / 2)``), for arrival checks against a position and an angle tolerance.

    Leaves check arrival every tick: the 3-vector sums are written on floats, left to right as
    numpy's 3-element dot products add them (the same floats); the rotation product stays
    numpy's, as :func:`orientation_error` computes it."""
    T = np.asarray(T)
    T_desired = np.asarray(T_desired)
    if T.shape not in _POSE_SHAPES or T_desired.shape not in _POSE_SHAPES:
        raise SkillError(
            f"poses must be 4x4 (or 3x4) homogeneous transforms, got shapes {T.shape}, "
            f"{T_desired.shape}"
        )
    p0, p1, p2 = T[:3, 3].tolist()
    q0, q1, q2 = T_desired[:3, 3].tolist()
    d0, d1, d2 = p0 - q0, p1 - q1, p2 - q2
    Re = np.asarray(T[:3, :3], dtype=float) @ np.asarray(T_desired[:3, :3], dtype=float).T
    _, x, y, z = quaternion_wxyz(Re.tolist())
    return PoseDistance(
        math.sqrt(d0 * d0 + d1 * d1 + d2 * d2),
        2.0 * math.asin(min(1.0, math.sqrt(x * x + y * y + z * z))),
    )
