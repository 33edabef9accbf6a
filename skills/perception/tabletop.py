"""Table-top segmentation: drop the support plane and outliers, cluster what stands on it.

The shared middle of the cloud-box (system B) and grasp-point (system C) pipelines: both voxel
the cropped cloud, then call ``segment_tabletop`` and go on with their own object model.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from skills.perception.clusters import cluster_points, remove_outliers
from skills.perception.plane import PlaneFit, fit_support_plane
from skills.perception.stopwatch import StageTimer


class TabletopClusters(NamedTuple):
    """What stands on the table.

    Attributes:
        points_world: points above the table plane with outliers removed [m], shape (n, 3).
        clusters: DBSCAN index arrays into ``points_world``, largest first, noise dropped.
        table: the support plane, or None if no plane was found (then nothing was removed).
    """

    points_world: np.ndarray
    clusters: list[np.ndarray]
    table: PlaneFit | None


class TabletopParams(NamedTuple):
    """Settings of ``segment_tabletop`` (the pipelines' parameter records carry them).

    Attributes:
        up_world: world up direction, shape (3,).
        plane_distance_m: RANSAC inlier distance of the table plane [m].
        plane_iterations: RANSAC iterations.
        max_tilt_rad: the table's normal is within this of ``up_world`` [rad].
        outlier_neighbours: neighbours of the statistical outlier removal.
        outlier_std_ratio: standard deviations beyond which a point is an outlier.
        cluster_eps_m: DBSCAN neighbourhood radius [m].
        cluster_min_points: DBSCAN core-point count.
    """

    up_world: np.ndarray
    plane_distance_m: float
    plane_iterations: int
    max_tilt_rad: float
    outlier_neighbours: int
    outlier_std_ratio: float
    cluster_eps_m: float
    cluster_min_points: int


def segment_tabletop(
    points_world: np.ndarray, p: TabletopParams, timer: StageTimer
) -> TabletopClusters:
    """Remove the table plane (and everything below it), outliers, then cluster the rest.

    Args:
        points_world: voxel-downsampled cloud in the world frame [m], shape (n, 3).
        p: the settings.
        timer: gets one lap per stage (plane, outliers, dbscan).
    """
    table = fit_support_plane(
        points_world,
        p.up_world,
        p.plane_distance_m,
        p.plane_iterations,
        max_tilt_rad=p.max_tilt_rad,
    )
    pts = points_world
    if table is not None:
        pts = pts[~table.inliers & (table.signed_distance_m(pts) > 0)]
    timer.lap("plane")
    pts = remove_outliers(pts, p.outlier_neighbours, p.outlier_std_ratio)
    timer.lap("outliers")
    clusters = cluster_points(pts, p.cluster_eps_m, p.cluster_min_points)
    timer.lap("dbscan")
    return TabletopClusters(pts, clusters, table)
