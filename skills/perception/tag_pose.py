"""Both planar pose solutions of one square tag (IPPE, Collins and Bartoli 2014) and their errors.

A square seen from far away is ambiguous: its pose and the pose reflected about the plane
through the tag centre perpendicular to the line of sight project almost alike.
``cv2.solvePnPGeneric`` with ``SOLVEPNP_IPPE_SQUARE`` returns both, best first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ambidex.errors import SkillError
from skills.perception.tag_layout import tag_object_points


@dataclass(frozen=True)
class TagPoseCandidates:
    """The two pose hypotheses of one tag, best reprojection first.

    Attributes:
        tag_id: AprilTag id.
        T_camera_tag: the solutions, shape (k, 4, 4) with k in {1, 2}, optical frame [m].
        reprojection_px: RMS corner reprojection error of each solution [px], shape (k,).
    """

    tag_id: int
    T_camera_tag: np.ndarray
    reprojection_px: np.ndarray


def rvec_tvec_to_T(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    """A 4x4 pose from an OpenCV rotation vector and translation."""
    import cv2  # on first use, so that discovering node types does not load OpenCV

    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3))[0]
    T[:3, 3] = np.asarray(tvec, dtype=float).reshape(3)
    return T


def T_to_rvec_tvec(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV rotation vector and translation of a 4x4 pose."""
    import cv2

    return cv2.Rodrigues(np.ascontiguousarray(T[:3, :3]))[0].reshape(3), T[:3, 3].copy()


def project_points(
    points: np.ndarray, T_camera_points: np.ndarray, K: np.ndarray, dist: np.ndarray
) -> np.ndarray:
    """Pixel coordinates (n, 2) of points (n, 3) given in a frame posed at ``T_camera_points``."""
    import cv2

    rvec, tvec = T_to_rvec_tvec(T_camera_points)
    uv, _ = cv2.projectPoints(np.asarray(points, dtype=float), rvec, tvec, K, dist)
    return uv.reshape(-1, 2)


def estimate_tag_pose(
    tag_id: int, corners_px: np.ndarray, size_m: float, K: np.ndarray, dist: np.ndarray
) -> TagPoseCandidates:
    """Both IPPE solutions for a tag of side ``size_m`` [m] seen at ``corners_px`` (4, 2)."""
    import cv2

    if corners_px.shape != (4, 2):
        raise SkillError(f"tag {tag_id}: need 4 corners (4, 2) [px], got {corners_px.shape}")
    obj = tag_object_points(size_m)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
        obj, corners_px.astype(float), K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    if n == 0:
        raise SkillError(f"tag {tag_id}: IPPE found no pose for corners {corners_px.tolist()}")
    Ts = np.stack([rvec_tvec_to_T(r, t) for r, t in zip(rvecs, tvecs, strict=True)])
    return TagPoseCandidates(tag_id, Ts, np.asarray(errs, dtype=float).reshape(-1))
