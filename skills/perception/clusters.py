"""Euclidean clustering of a point cloud (DBSCAN, open3d), largest cluster first."""

from __future__ import annotations

import numpy as np

from skills.perception.plane import to_o3d


def cluster_points(points: np.ndarray, eps_m: float, min_points: int) -> list[np.ndarray]:
    """Index arrays of the DBSCAN clusters of ``points`` (n, 3), largest first; noise dropped.

    Args:
        points: the cloud [m].
        eps_m: neighbourhood radius [m].
        min_points: points within ``eps_m`` that make a core point.
    """
    if len(points) == 0:
        return []
    labels = np.asarray(to_o3d(points).cluster_dbscan(eps_m, min_points, print_progress=False))
    clusters = [np.nonzero(labels == k)[0] for k in range(int(labels.max(initial=-1)) + 1)]
    return sorted(clusters, key=len, reverse=True)


def remove_outliers(points: np.ndarray, neighbours: int, std_ratio: float) -> np.ndarray:
    """Points (m, 3) left after statistical outlier removal (mean neighbour distance test)."""
    if len(points) <= neighbours:
        return points
    _, idx = to_o3d(points).remove_statistical_outlier(neighbours, std_ratio)
    return points[np.asarray(idx, dtype=int)]


def voxel_downsample(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """One point (the centroid) per occupied voxel of side ``voxel_m`` [m]."""
    if len(points) == 0:
        return points
    return np.asarray(to_o3d(points).voxel_down_sample(voxel_m).points)
