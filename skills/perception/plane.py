"""Dominant plane of a point cloud (the table) by RANSAC, and the points off it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ambidex.errors import SkillError
from skills.perception import cloud_kernels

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
    """The largest plane through the points: RANSAC over planes through three points, then a
    least-squares refit on the winner's inliers.

    Written with numpy and a seeded ``np.random.Generator`` rather than open3d's
    ``segment_plane``: open3d 0.20's RANSAC runs its iterations on OpenMP threads and is not
    reproducible even seeded (isl-org/Open3D#7270; three different planes in 15 calls on one
    cloud), which made same-seed runs differ by a millimetre in a box estimate.

    Args:
        points: the cloud (n, 3) [m], n >= 3.
        distance_m: inlier distance [m].
        iterations: RANSAC iterations (candidate planes).
        up_hint: direction the normal should point to (e.g. world +z); None keeps RANSAC's.
        seed: RANSAC seed: the same points and seed give the same plane.

    Raises:
        SkillError: fewer than 3 points, or every sampled triple is degenerate (collinear).
    """
    points = np.asarray(points, dtype=float)
    n = len(points)
    if n < 3:
        raise SkillError(f"a plane needs at least 3 points, got {n}")
    rng = np.random.default_rng(seed)
    triples = rng.integers(0, n, size=(iterations, 3))
    p0 = points[triples[:, 0]]
    normals = np.cross(points[triples[:, 1]] - p0, points[triples[:, 2]] - p0)
    norms = np.linalg.norm(normals, axis=1)
    good = norms > 1e-12
    if not np.any(good):
        raise SkillError(f"no plane through {n} points: every sampled triple is collinear")
    normals = normals[good] / norms[good, None]
    offsets = -np.einsum("ij,ij->i", normals, p0[good])
    best_count, best = -1, 0
    all_counts = cloud_kernels.plane_inlier_counts(points, normals, offsets, distance_m)
    if all_counts is not None:  # the same counts on one thread, without the (n, m) blocks
        best = int(np.argmax(all_counts))  # the first of equal counts, as the chunks below
        best_count = int(all_counts[best])
    chunk = max(1, 4_000_000 // max(n, 1))  # bound the (n, chunk) distance block to ~32 MB
    for k in range(0, len(normals) if all_counts is None else 0, chunk):
        d = np.abs(points @ normals[k : k + chunk].T + offsets[k : k + chunk])
        counts = np.count_nonzero(d <= distance_m, axis=0)
        j = int(np.argmax(counts))  # the first of equal counts: deterministic
        if counts[j] > best_count:
            best_count, best = int(counts[j]), k + j
    inliers = np.abs(points @ normals[best] + offsets[best]) <= distance_m
    normal, offset = _least_squares_plane(points[inliers], normals[best])
    refit = np.abs(points @ normal + offset) <= distance_m
    if np.count_nonzero(refit) >= best_count:
        inliers = refit
    else:
        normal, offset = normals[best], float(offsets[best])
    if up_hint is not None and normal @ up_hint < 0:
        normal, offset = -normal, -offset
    return PlaneFit(normal, float(offset), inliers)


def _least_squares_plane(points: np.ndarray, hint: np.ndarray) -> tuple[np.ndarray, float]:
    """The plane (unit normal, offset) of least squared distances to ``points`` (m >= 3), its
    normal on the side of ``hint``: the smallest right singular vector of the centred points."""
    centre = points.mean(axis=0)
    normal = np.linalg.svd(points - centre, full_matrices=False)[2][-1]
    if normal @ hint < 0:
        normal = -normal
    return normal, -float(normal @ centre)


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
