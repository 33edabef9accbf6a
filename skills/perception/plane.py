"""Dominant plane of a point cloud (the table) by RANSAC, and the points off it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ambidex.errors import SkillError

if TYPE_CHECKING:
    import open3d as o3d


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
    import open3d as o3d  # on first use: importing open3d takes about 0.5 s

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
    import open3d as o3d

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


def fit_support_plane(
    points: np.ndarray,
    up: np.ndarray,
    distance_m: float = 0.01,
    iterations: int = 200,
    max_tilt_rad: float = np.deg2rad(15.0),
    max_planes: int = 3,
    min_fraction: float = 0.03,
    seed: int = 0,
) -> PlaneFit | None:
    """The table: the lowest of the largest planes facing ``up``, or None if there is none.

    RANSAC takes the largest plane, which on a small table under a large box is the box's top;
    so up to ``max_planes`` planes are peeled off one after another, and of those facing up
    (within ``max_tilt_rad``) and holding at least ``min_fraction`` of the points, the lowest
    is the support. Crop the floor away first: it would be lower still.
    """
    up = np.asarray(up, dtype=float)
    remaining = np.arange(len(points))
    best: PlaneFit | None = None
    best_height = np.inf
    for _ in range(max_planes):
        if len(remaining) < max(3, int(min_fraction * len(points))):
            break
        fit = fit_plane(points[remaining], distance_m, iterations, up, seed)
        n_in = int(fit.inliers.sum())
        if n_in < min_fraction * len(points):
            break
        if fit.normal @ up >= np.cos(max_tilt_rad):
            height = float(np.median(points[remaining[fit.inliers]] @ up))
            if height < best_height:
                distance = fit.signed_distance_m(points)
                mask = np.abs(distance) <= distance_m
                best, best_height = PlaneFit(fit.normal, fit.offset_m, mask), height
                if np.count_nonzero(distance < -distance_m) < min_fraction * len(points):
                    break  # nothing much lies below it: it is the lowest
        remaining = remaining[~fit.inliers]
    return best
