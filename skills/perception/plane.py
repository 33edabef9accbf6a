"""Dominant plane of a point cloud (the table) by RANSAC, and the points off it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from ambidex.errors import SkillError


@dataclass(frozen=True)
class PlaneFit:
    """A plane ``normal · p + offset_m = 0`` and the points that support it.

    Attributes:
        normal: unit normal (3,), oriented towards ``up_hint`` when one was given.
        offset_m: plane offset [m].
        inliers: boolean mask over the input points, shape (n,).
    """

    normal: np.ndarray
    offset_m: float
    inliers: np.ndarray

    def signed_distance_m(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (n,) of points above the plane (along the normal) [m]."""
        return points @ self.normal + self.offset_m


def to_o3d(points: np.ndarray) -> o3d.geometry.PointCloud:
    """An open3d cloud of points (n, 3)."""
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points)))


def fit_plane(
    points: np.ndarray,
    distance_m: float = 0.01,
    iterations: int = 200,
    up_hint: np.ndarray | None = None,
    seed: int = 0,
) -> PlaneFit:
    """The largest plane through the points (open3d RANSAC).

    Args:
        points: the cloud (n, 3) [m], n >= 3.
        distance_m: inlier distance [m].
        iterations: RANSAC iterations.
        up_hint: direction the normal should point to (e.g. world +z); None keeps RANSAC's.
        seed: RANSAC seed, for reproducible runs.
    """
    if len(points) < 3:
        raise SkillError(f"a plane needs at least 3 points, got {len(points)}")
    o3d.utility.random.seed(seed)
    model, idx = to_o3d(points).segment_plane(distance_m, 3, iterations)
    normal = np.asarray(model[:3], dtype=float)
    offset = float(model[3])
    scale = float(np.linalg.norm(normal))
    normal, offset = normal / scale, offset / scale
    if up_hint is not None and normal @ up_hint < 0:
        normal, offset = -normal, -offset
    mask = np.zeros(len(points), dtype=bool)
    mask[np.asarray(idx, dtype=int)] = True
    return PlaneFit(normal, offset, mask)
