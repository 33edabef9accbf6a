"""Gripper target poses at a box's grasp faces, keeping each gripper's finger line.

For a face with outward normal ``n`` (box frame, at the face centre ``c``), the gripper target has
its origin at ``c + standoff n``, its approach axis (z) along ``-n`` (into the box) and its finger
axis (x) as close as possible to the gripper's current x axis: the smallest turn about the
approach that the palm needs.

A leaf that retargets every tick while the box estimate changes more slowly computes the faces'
target origins and normals once per estimate (:func:`face_frames`) and the targets for the
grippers' current poses from them (:func:`targets_at_faces`); :func:`nearest_face_targets` does
both at once. The per-tick part works on floats (a few 3-vectors: numpy's per-call overhead is
most of the cost) with the same IEEE operations, in the same order, as the array formulas
(numpy's 3-element dot products and norms sum left to right), so the poses are the same floats.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ambidex.errors import SkillError

FACE_NORMALS: dict[str, np.ndarray] = {
    "+x": np.array([1.0, 0.0, 0.0]),
    "-x": np.array([-1.0, 0.0, 0.0]),
    "+y": np.array([0.0, 1.0, 0.0]),
    "-y": np.array([0.0, -1.0, 0.0]),
    "+z": np.array([0.0, 0.0, 1.0]),
    "-z": np.array([0.0, 0.0, -1.0]),
}

_OPPOSITE = {"+x": "-x", "-x": "+x", "+y": "-y", "-y": "+y", "+z": "-z", "-z": "+z"}
_AXIS = {"+x": 0, "-x": 0, "+y": 1, "-y": 1, "+z": 2, "-z": 2}


class FaceFrame(NamedTuple):
    """Where a gripper's target on one face of the box goes (world frame).

    Attributes:
        face: the face, by outward normal in the box frame (``"+y"``).
        origin_m: the target's origin, ``standoff_m`` outside the face centre (3,) [m].
        normal: the face's outward unit normal (3,).
    """

    face: str
    origin_m: tuple[float, float, float]
    normal: tuple[float, float, float]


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
    (frame,) = face_frames(T_world_box, extents_m, (face,), standoff_m)
    return target_at_face(frame, T_world_gripper)


def face_frames(
    T_world_box: np.ndarray, extents_m: np.ndarray, faces: Sequence[str], standoff_m: float
) -> tuple[FaceFrame, ...]:
    """Each face's target origin and outward normal (world), for :func:`target_at_face`.

    Raises:
        SkillError: an unknown face.
    """
    out = []
    for face in faces:
        centre, n = _face_centre(T_world_box, extents_m, face, standoff_m)
        c0, c1, c2 = centre.tolist()
        n0, n1, n2 = n.tolist()
        out.append(FaceFrame(face, (c0, c1, c2), (n0, n1, n2)))
    return tuple(out)


def target_at_face(frame: FaceFrame, T_world_gripper: np.ndarray) -> np.ndarray:
    """Target pose (4x4) of a gripper on ``frame``'s face: approach (z) along the inward
    normal, finger line (x) the gripper's x axis with its part along z removed."""
    n0, n1, n2 = frame.normal
    z0, z1, z2 = -n0, -n1, -n2
    g0, g1, g2 = np.asarray(T_world_gripper)[:3, 0].tolist()
    d = g0 * z0 + g1 * z1 + g2 * z2
    x0, x1, x2 = g0 - d * z0, g1 - d * z1, g2 - d * z2
    norm = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if norm < 1e-6:  # finger line along the approach: pick any perpendicular
        z = np.array([z0, z1, z2])
        x = np.cross(z, [1.0, 0.0, 0.0])
        if np.linalg.norm(x) < 1e-6:
            x = np.cross(z, [0.0, 1.0, 0.0])
        x0, x1, x2 = x.tolist()
        norm = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    x0, x1, x2 = x0 / norm, x1 / norm, x2 / norm
    y0, y1, y2 = z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0  # z x x
    c0, c1, c2 = frame.origin_m
    return np.array([[x0, y0, z0, c0], [x1, y1, z1, c1], [x2, y2, z2, c2], [0.0, 0.0, 0.0, 1.0]])


def targets_at_faces(
    frames: Sequence[FaceFrame], T_world_grippers: Sequence[np.ndarray]
) -> list[np.ndarray]:
    """One target per gripper, each at a different face of ``frames``: in the grippers'
    order, each takes the remaining face whose target origin is nearest to it.

    Raises:
        SkillError: fewer faces than grippers.
    """
    if len(frames) < len(T_world_grippers):
        raise SkillError(f"need a face per gripper, got faces {[f.face for f in frames]}")
    remaining = list(frames)
    out = []
    for T_g in T_world_grippers:
        p0, p1, p2 = np.asarray(T_g)[:3, 3].tolist()
        best, best_d = 0, math.inf
        for i, frame in enumerate(remaining):
            c0, c1, c2 = frame.origin_m
            e0, e1, e2 = c0 - p0, c1 - p1, c2 - p2
            dist = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
            if dist < best_d:  # the first of equal distances, as argmin
                best, best_d = i, dist
        out.append(target_at_face(remaining.pop(best), T_g))
    return out


def nearest_face_targets(
    T_world_box: np.ndarray,
    extents_m: np.ndarray,
    faces: Sequence[str],
    T_world_grippers: Sequence[np.ndarray],
    standoff_m: float,
) -> list[np.ndarray]:
    """One target per gripper, each at a different face of ``faces`` (nearest first).

    Raises:
        SkillError: fewer faces than grippers, or an unknown face.
    """
    if len(faces) < len(T_world_grippers):
        raise SkillError(f"need a face per gripper, got faces {list(faces)}")
    return targets_at_faces(
        face_frames(T_world_box, extents_m, faces, standoff_m), T_world_grippers
    )


def grasp_axis(faces: Sequence[str]) -> int:
    """The box axis (0, 1, 2) between two opposite grasp faces.

    Raises:
        SkillError: the faces are unknown or not opposite.
    """
    if len(faces) != 2 or any(f not in FACE_NORMALS for f in faces):
        raise SkillError(f"need two faces of {sorted(FACE_NORMALS)}, got {list(faces)}")
    if _OPPOSITE[faces[0]] != faces[1]:
        raise SkillError(f"faces {list(faces)} are not opposite")
    return _AXIS[faces[0]]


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
    axis = grasp_axis(faces)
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
