"""Orientation error as the vector part of a unit quaternion, and its representation Jacobian.

Kruse et al. express the gripper orientation error as the vector part ``eps`` of the quaternion
of ``R_e = R R_d^T`` (current times desired transposed, world frame). With ``omega`` the angular
velocity of the frame in world axes and ``R_d`` constant, the quaternion kinematics give::

    d eps / dt = 1/2 (eta I - [eps]x) omega        (representation Jacobian J_rep)

so the analytic Jacobian of the task ``[p; eps]`` is ``[J_v; J_rep J_omega]``.
"""

from __future__ import annotations

import math

import numpy as np

from ambidex.errors import SkillError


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
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = np.array(
            [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
        )
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array(
            [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
        )
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array(
            [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
        )
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array(
            [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
        )
    q /= math.sqrt(float(q @ q))
    return q if q[0] >= 0.0 else -q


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


_I3 = np.eye(3)


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[v]x`` of a 3-vector."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def orientation_error(R: np.ndarray, R_desired: np.ndarray) -> tuple[np.ndarray, float]:
    """Vector part ``eps`` and scalar part ``eta >= 0`` of the quaternion of ``R R_desired^T``.

    ``eps`` is zero exactly when the orientations agree; its norm is ``sin(angle / 2)``.

    Returns:
        ``(eps, eta)``: eps shape (3,) in world axes, eta a float.
    """
    q = quaternion_from_matrix(np.asarray(R) @ np.asarray(R_desired).T)
    return q[1:].copy(), float(q[0])


def representation_jacobian(eps: np.ndarray, eta: float) -> np.ndarray:
    """``J_rep`` (3x3) with ``d eps/dt = J_rep omega`` for world-frame angular velocity omega."""
    return 0.5 * (eta * _I3 - skew(eps))


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """Axis times angle [rad] of a rotation matrix (angle in [0, pi])."""
    q = quaternion_from_matrix(R)
    s = np.linalg.norm(q[1:])
    if s < 1e-12:
        return 2.0 * q[1:]
    return 2.0 * np.arctan2(s, q[0]) * q[1:] / s


def matrix_from_rotation_vector(r: np.ndarray) -> np.ndarray:
    """Rotation matrix of an axis-angle vector [rad] (Rodrigues)."""
    r = np.asarray(r, dtype=float)
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return np.eye(3) + skew(r)
    K = skew(r / angle)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)
