"""Gripper alignment before a squeeze: turn both palms to face each other (collinear normals).

Each gripper keeps its position and turns by the smallest rotation that brings its palm normal
(axis ``palm_axis`` of its frame) onto the line to the other gripper: the left normal onto
``+n``, the right onto ``-n`` with ``n`` the unit vector from the left to the right gripper.
"""

from __future__ import annotations

import numpy as np

from ambidex.errors import SkillError
from skills.control.orientation import matrix_from_rotation_vector


def minimal_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3x3) taking unit vector ``a`` onto unit vector ``b``."""
    a = np.asarray(a, dtype=float) / np.linalg.norm(a)
    b = np.asarray(b, dtype=float) / np.linalg.norm(b)
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    c = float(a @ b)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return matrix_from_rotation_vector(np.pi * perp / np.linalg.norm(perp))
    return matrix_from_rotation_vector(axis / s * np.arctan2(s, c))


def aligned_gripper_targets(
    T_world_left: np.ndarray, T_world_right: np.ndarray, palm_axis: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """Target poses with the palms facing each other and the positions unchanged.

    Args:
        T_world_left: left gripper pose [m].
        T_world_right: right gripper pose [m].
        palm_axis: index (0, 1, 2) of the gripper-frame axis that is the palm's outward normal.

    Returns:
        ``(T_world_left_aligned, T_world_right_aligned)``.
    """
    if palm_axis not in (0, 1, 2):
        raise SkillError(f"palm_axis must be 0, 1 or 2, got {palm_axis}")
    d = T_world_right[:3, 3] - T_world_left[:3, 3]
    dist = float(np.linalg.norm(d))
    if dist < 1e-6:
        raise SkillError("alignment: the grippers coincide; the line between them is undefined")
    n = d / dist
    out = []
    for T, target in ((T_world_left, n), (T_world_right, -n)):
        T_new = np.array(T, dtype=float)
        T_new[:3, :3] = minimal_rotation(T[:3, palm_axis], target) @ T[:3, :3]
        out.append(T_new)
    return out[0], out[1]


def palm_misalignment_rad(
    T_world_left: np.ndarray, T_world_right: np.ndarray, palm_axis: int = 2
) -> float:
    """Largest angle between a palm normal and the line to the other gripper [rad]."""
    d = T_world_right[:3, 3] - T_world_left[:3, 3]
    n = d / np.linalg.norm(d)
    a_l = np.arccos(np.clip(T_world_left[:3, palm_axis] @ n, -1.0, 1.0))
    a_r = np.arccos(np.clip(-T_world_right[:3, palm_axis] @ n, -1.0, 1.0))
    return float(max(a_l, a_r))
