"""Gripper target poses at a box's grasp faces, keeping each gripper's finger line.

For a face with outward normal ``n`` (box frame, at the face centre ``c``), the gripper target has
its origin at ``c + standoff n``, its approach axis (z) along ``-n`` (into the box) and its finger
axis (x) as close as possible to the gripper's current x axis: the smallest turn about the
approach that the palm needs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ambidex.errors import SkillError
from skills.operator.vec3 import cross

FACE_NORMALS: dict[str, np.ndarray] = {
    "+x": np.array([1.0, 0.0, 0.0]),
    "-x": np.array([-1.0, 0.0, 0.0]),
    "+y": np.array([0.0, 1.0, 0.0]),
    "-y": np.array([0.0, -1.0, 0.0]),
    "+z": np.array([0.0, 0.0, 1.0]),
    "-z": np.array([0.0, 0.0, -1.0]),
}


def _face_centre(
    T_world_box: np.ndarray, extents_m: np.ndarray, face: str, standoff_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """``face_target``'s origin (3,) [m] and the face's outward world normal (3,)."""
    if face not in FACE_NORMALS:
        raise SkillError(f"unknown face {face!r}; faces are {sorted(FACE_NORMALS)}")
    n_box = FACE_NORMALS[face]
    R_wb = np.asarray(T_world_box)[:3, :3]
    n = R_wb @ n_box
    half = 0.5 * float(np.abs(n_box) @ np.asarray(extents_m, dtype=float))
    return np.asarray(T_world_box)[:3, 3] + (half + standoff_m) * n, n


def face_target(
    T_world_box: np.ndarray,
    extents_m: np.ndarray,
    face: str,
    T_world_gripper: np.ndarray,
    standoff_m: float,
) -> np.ndarray:
    """Target pose (4x4) of a gripper at ``standoff_m`` outside ``face`` of the box."""
    centre, n = _face_centre(T_world_box, extents_m, face, standoff_m)
    z = -n
    x = np.asarray(T_world_gripper)[:3, 0]
    x = x - (x @ z) * z
    if np.linalg.norm(x) < 1e-6:  # finger line along the approach: pick any perpendicular
        x = np.cross(z, [1.0, 0.0, 0.0])
        if np.linalg.norm(x) < 1e-6:
            x = np.cross(z, [0.0, 1.0, 0.0])
    x = x / np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, cross(z, x), z, centre
    return T


def nearest_face_targets(
    T_world_box: np.ndarray,
    extents_m: np.ndarray,
    faces: Sequence[str],
    T_world_grippers: Sequence[np.ndarray],
    standoff_m: float,
) -> list[np.ndarray]:
    """One target per gripper, each at a different face of ``faces`` (nearest first).

    Raises:
        SkillError: fewer faces than grippers.
    """
    if len(faces) < len(T_world_grippers):
        raise SkillError(f"need a face per gripper, got faces {list(faces)}")
    remaining = list(faces)
    out = []
    for T_g in T_world_grippers:
        # the distance to a face's target origin (the target's orientation is not needed)
        dists = [
            np.linalg.norm(_face_centre(T_world_box, extents_m, f, standoff_m)[0] - T_g[:3, 3])
            for f in remaining
        ]
        face = remaining.pop(int(np.argmin(dists)))
        out.append(face_target(T_world_box, extents_m, face, T_g, standoff_m))
    return out


def measured_extents(
    T_world_box: np.ndarray,
    extents_m: np.ndarray,
    faces: Sequence[str],
    p_world_a: np.ndarray,
    p_world_b: np.ndarray,
) -> np.ndarray:
    """Box extents with the one between two opposite ``faces`` measured from points on them.

    Args:
        T_world_box: box pose (4x4) [m].
        extents_m: nominal edge lengths (3,) [m].
        faces: the two grasp faces, opposite (e.g. ``("+y", "-y")``).
        p_world_a: a point on one of the faces (e.g. a palm target at zero standoff) (3,) [m].
        p_world_b: a point on the other face (3,) [m].

    Returns:
        A copy of ``extents_m`` whose entry along the faces' axis is the distance of the two
        points along that axis.

    Raises:
        SkillError: the faces are unknown or not opposite.
    """
    if len(faces) != 2 or any(f not in FACE_NORMALS for f in faces):
        raise SkillError(f"need two faces of {sorted(FACE_NORMALS)}, got {list(faces)}")
    n_a, n_b = FACE_NORMALS[faces[0]], FACE_NORMALS[faces[1]]
    if not np.allclose(n_a, -n_b):
        raise SkillError(f"faces {list(faces)} are not opposite")
    axis = int(np.argmax(np.abs(n_a)))
    n_world = np.asarray(T_world_box)[:3, axis]
    out = np.array(extents_m, dtype=float)
    out[axis] = abs(float((np.asarray(p_world_a) - np.asarray(p_world_b)) @ n_world))
    return out


def along_face(offset_m: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The part of a world offset (3,) [m] that lies in a face's plane (normal (3,), any length).

    Raises:
        SkillError: the normal is zero or not finite.
    """
    n = np.asarray(normal, dtype=float)
    norm = float(np.linalg.norm(n))
    if not np.isfinite(norm) or norm < 1e-9:
        raise SkillError(f"face normal must be nonzero and finite, got {n.tolist()}")
    n = n / norm
    d = np.asarray(offset_m, dtype=float)
    return d - float(d @ n) * n
