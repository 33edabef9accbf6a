"""One box estimate from several cameras' tag estimates (system A's two wrist cameras).

Each camera's estimate places the faces it saw exactly, but the box centre only through the
layout's nominal extents. When two cameras see opposite faces, the centre is the midpoint of the
two measured faces and the extent between them is measured; each palm target comes from the
face its own camera saw.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ambidex.errors import SkillError
from skills.perception.tag_layout import FACES, GRASP_FACES, BoxTagLayout, Face, T_box_face
from skills.perception.tags import BoxTagEstimate, palm_pose

OPPOSITE_FACES: tuple[tuple[Face, Face], ...] = (("+x", "-x"), ("+y", "-y"), ("+z", "-z"))


@dataclass(frozen=True)
class FusedBoxEstimate:
    """The box from one or more cameras.

    Attributes:
        cameras: the cameras whose estimates were fused.
        T_world_box: box pose in the world [m].
        extents_m: box edge lengths (3,) [m]: the layout's, with the one between two opposite
            faces seen by different cameras measured.
        T_world_palm: palm target per grasp face in the world [m] (see ``palm_pose``), from the
            measured face where a camera saw it.
        faces_seen: the faces some camera localised.
        votes: agreeing tags over all estimates.
        reprojection_px: the largest RMS reprojection error of the estimates [px].
    """

    cameras: tuple[str, ...]
    T_world_box: np.ndarray
    extents_m: np.ndarray
    T_world_palm: dict[str, np.ndarray]
    faces_seen: tuple[Face, ...]
    votes: int
    reprojection_px: float


def mean_rotation(rotations: Sequence[np.ndarray]) -> np.ndarray:
    """Chordal mean of rotation matrices (the rotation nearest their sum)."""
    U, _, Vt = np.linalg.svd(np.sum(rotations, axis=0))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def fuse_box_estimates(
    estimates: Sequence[BoxTagEstimate], layout: BoxTagLayout, palm_standoff_m: float = 0.0
) -> FusedBoxEstimate:
    """Fuse per-camera estimates of one box (at least one)."""
    if not estimates:
        raise SkillError("fuse_box_estimates needs at least one estimate")
    ext = np.asarray(layout.extents_m, dtype=float)
    best_by_face: dict[Face, BoxTagEstimate] = {}
    for est in estimates:
        for face in est.faces_used:
            if face not in best_by_face or est.votes > best_by_face[face].votes:
                best_by_face[face] = est
    T_world_face = {f: e.T_world_box @ T_box_face(ext, f) for f, e in best_by_face.items()}
    best = max(estimates, key=lambda e: e.votes)
    T_world_box = best.T_world_box.copy()
    extents = ext.copy()
    for k, (plus, minus) in enumerate(OPPOSITE_FACES):
        if plus in T_world_face and minus in T_world_face:
            if best_by_face[plus] is best_by_face[minus]:
                continue  # one camera saw both: nothing new to measure
            R = mean_rotation(
                [best_by_face[plus].T_world_box[:3, :3], best_by_face[minus].T_world_box[:3, :3]]
            )
            p_plus, p_minus = T_world_face[plus][:3, 3], T_world_face[minus][:3, 3]
            T_world_box[:3, :3] = R
            T_world_box[:3, 3] = (p_plus + p_minus) / 2
            extents[k] = abs(float((p_plus - p_minus) @ R[:, k]))
            break
    palms: dict[str, np.ndarray] = {}
    for f in GRASP_FACES:
        T_bf = T_box_face(extents, f)
        T_face_palm = np.linalg.inv(T_bf) @ palm_pose(T_bf, palm_standoff_m)
        if f in T_world_face:
            palms[f] = T_world_face[f] @ T_face_palm
        else:
            palms[f] = T_world_box @ T_bf @ T_face_palm
    return FusedBoxEstimate(
        cameras=tuple(e.camera for e in estimates),
        T_world_box=T_world_box,
        extents_m=extents,
        T_world_palm=palms,
        faces_seen=tuple(f for f in FACES if f in T_world_face),
        votes=sum(e.votes for e in estimates),
        reprojection_px=max(e.reprojection_px for e in estimates),
    )
