"""Box pose, size and per-arm contact points from one depth image (system B, dual-arm pick).

Pipeline: depth to points (intrinsics, every ``stride``-th pixel) → world frame → crop to the
workspace → voxel downsampling → table plane removal (RANSAC, ``fit_support_plane``) →
statistical outlier removal → DBSCAN → the largest cluster is the object → minimal oriented
bounding box (open3d); on a table, when no axis of that box is near the table normal, the
smallest box standing on the table instead (one view sees an L of top and front faces, whose
minimal box may lie along the diagonal) → faces placed at robust quantiles of the cropped depth
points near that box (voxel centroids sit up to half a voxel inside the faces) → a box resting
on the table extended down to the table plane (the lowest ``plane_distance_m`` of its sides
went with the plane) → one contact per arm at the centre of the face the arm's approach
direction meets, on two opposite faces, with the approach normal into the box.

The estimate rests on the paper's two premises, which this module does not check:
1. homogeneous density: the box centroid is its centre of mass, so contacts through the
   centroid carry the weight without a moment;
2. a known squeeze force: the contacts need no friction estimate, the force controller
   squeezes with the force the task sets.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ambidex.errors import SkillError
from skills.perception.clusters import voxel_downsample
from skills.perception.depth_cloud import crop_box, depth_to_points, transform_points
from skills.perception.plane import PlaneFit, to_o3d
from skills.perception.stopwatch import StageTimer
from skills.perception.tabletop import TabletopParams, segment_tabletop

PREMISES = (
    "homogeneous density: the centroid is the centre of mass",
    "known squeeze force: the force controller squeezes with the force the task sets",
)


@dataclass(frozen=True)
class CloudBoxParams:
    """Settings of the cloud-to-box pipeline (defaults for a 640 x 480 camera 1-2 m away).

    Attributes:
        workspace_lower_m: lower corner of the world-frame crop box [m], shape (3,).
        workspace_upper_m: upper corner of the world-frame crop box [m], shape (3,).
        stride: keep every ``stride``-th depth row and column before anything else.
        voxel_m: voxel side of the downsampling [m].
        plane_distance_m: RANSAC inlier distance of the table plane [m].
        plane_iterations: RANSAC iterations.
        outlier_neighbours: neighbours of the statistical outlier removal.
        outlier_std_ratio: points whose mean neighbour distance exceeds the mean by this many
            standard deviations are removed.
        cluster_eps_m: DBSCAN neighbourhood radius [m].
        cluster_min_points: DBSCAN core-point count.
        min_object_points: a cluster smaller than this is not an object.
        rest_angle_rad: a box axis this close to the table normal makes the box "resting":
            its bottom face is moved down to the table plane [rad].
        extent_quantile: the box faces sit at this quantile of the object points along each
            axis (and its complement), so depth noise does not inflate the box.
        extent_subsample: every n-th cropped depth point is used to place the faces.
        up_world: world up direction, shape (3,).
    """

    workspace_lower_m: tuple[float, float, float] = (-2.0, -2.0, -0.5)
    workspace_upper_m: tuple[float, float, float] = (2.0, 2.0, 2.5)
    stride: int = 2
    voxel_m: float = 0.01
    plane_distance_m: float = 0.01
    plane_iterations: int = 200
    outlier_neighbours: int = 20
    outlier_std_ratio: float = 2.0
    cluster_eps_m: float = 0.025
    cluster_min_points: int = 10
    min_object_points: int = 50
    rest_angle_rad: float = np.deg2rad(15.0)
    extent_quantile: float = 0.005
    extent_subsample: int = 1
    up_world: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if self.voxel_m <= 0 or self.cluster_eps_m <= 0 or self.plane_distance_m <= 0:
            raise SkillError(
                f"voxel_m, cluster_eps_m, plane_distance_m must be positive [m], got "
                f"{self.voxel_m}, {self.cluster_eps_m}, {self.plane_distance_m}"
            )
        counts = {
            "stride": self.stride,
            "plane_iterations": self.plane_iterations,
            "outlier_neighbours": self.outlier_neighbours,
            "cluster_min_points": self.cluster_min_points,
            "min_object_points": self.min_object_points,
            "extent_subsample": self.extent_subsample,
        }
        low = {k: v for k, v in counts.items() if v < 1}
        if low:
            raise SkillError(f"counts must be at least 1, got {low}")
        if not 0.0 <= self.extent_quantile < 0.5:
            raise SkillError(f"extent_quantile must be in [0, 0.5), got {self.extent_quantile}")


class OrientedBox(NamedTuple):
    """An oriented box in the world.

    Attributes:
        T_world_box: box pose (4x4, right-handed) [m]: origin at the box centre, axes along its
            edges.
        extents_m: full edge lengths along the box axes [m], shape (3,).
    """

    T_world_box: np.ndarray
    extents_m: np.ndarray


@dataclass(frozen=True)
class BoxContact:
    """Where one arm touches the box.

    Attributes:
        arm: the arm's name.
        point_world: contact point at the face centre [m], shape (3,).
        normal_world: approach normal, unit (3,), pointing into the box (against the face's
            outward normal).
        face: the box face, by its outward normal in the box frame (``"+x"``...).
    """

    arm: str
    point_world: np.ndarray
    normal_world: np.ndarray
    face: str


@dataclass(frozen=True)
class CloudBoxEstimate:
    """A box found in a depth image.

    Attributes:
        T_world_box: box pose [m]: origin at the centroid, axes along the box edges.
        extents_m: full edge lengths along the box axes [m], shape (3,).
        contacts: one contact per arm, by arm name.
        points: object points used [m], world frame, shape (n, 3).
        table: the table plane (world frame), or None if none was found.
        stages_ms: wall time per pipeline stage [ms].
        premises: the assumptions the estimate rests on (``PREMISES``).
    """

    T_world_box: np.ndarray
    extents_m: np.ndarray
    contacts: dict[str, BoxContact]
    points: np.ndarray
    table: PlaneFit | None
    stages_ms: dict[str, float]
    premises: tuple[str, ...] = PREMISES

    @property
    def centroid_world(self) -> np.ndarray:
        """Box centre [m], shape (3,)."""
        return self.T_world_box[:3, 3]


@dataclass(frozen=True)
class BoxNotFound:
    """No object in view; ``message`` says which stage ran out of points."""

    message: str
    stages_ms: dict[str, float] = field(default_factory=dict)


def minimal_box(points: np.ndarray) -> OrientedBox:
    """Minimal oriented bounding box (open3d) of points (n, 3) [m].

    Falls back to open3d's PCA box when the minimal box comes back empty.
    """
    cloud = to_o3d(points)
    obb = cloud.get_minimal_oriented_bounding_box()
    if np.min(obb.extent) <= 1e-6:  # qhull gives up on some clean, axis-aligned clouds
        obb = cloud.get_oriented_bounding_box()
    R = np.array(obb.R, dtype=float)
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(obb.center)
    return OrientedBox(T, np.array(obb.extent, dtype=float))


def upright_box(points: np.ndarray, plane: PlaneFit) -> OrientedBox:
    """Smallest box standing on ``plane``: z along its normal, footprint by a min-area rectangle.

    The bottom face of the box lies on the plane.
    """
    import cv2  # on first use, so that discovering node types does not load OpenCV

    n = plane.normal
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    uv = np.column_stack([points @ u, points @ v]).astype(np.float32)
    (cu, cv), (w, h), angle_deg = cv2.minAreaRect(uv)
    a = np.deg2rad(angle_deg)
    x = np.cos(a) * u + np.sin(a) * v
    height = float(plane.signed_distance_m(points).max())
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(n, x), n])
    foot = cu * u + cv * v - plane.offset_m * n
    T[:3, 3] = foot + n * height / 2
    return OrientedBox(T, np.array([w, h, height], dtype=float))


def _has_axis_near(T_world_box: np.ndarray, direction: np.ndarray, angle_rad: float) -> bool:
    return bool(np.max(np.abs(T_world_box[:3, :3].T @ direction)) >= np.cos(angle_rad))


def _points_near_box(
    points: np.ndarray, T_world_box: np.ndarray, extents_m: np.ndarray, margin_m: float
) -> np.ndarray:
    local = (points - T_world_box[:3, 3]) @ T_world_box[:3, :3]
    return points[np.all(np.abs(local) <= extents_m / 2 + margin_m, axis=1)]


def fit_extents(points: np.ndarray, T_world_box: np.ndarray, quantile: float) -> OrientedBox:
    """Re-centre a box on its axes and size it from point quantiles (robust to depth noise)."""
    R = T_world_box[:3, :3]
    local = points @ R
    lo = np.quantile(local, quantile, axis=0)
    hi = np.quantile(local, 1.0 - quantile, axis=0)
    T = T_world_box.copy()
    T[:3, 3] = R @ ((lo + hi) / 2)
    return OrientedBox(T, hi - lo)


def rest_on_plane(
    T_world_box: np.ndarray, extents_m: np.ndarray, plane: PlaneFit, max_angle_rad: float
) -> OrientedBox:
    """Extend a box whose axis is within ``max_angle_rad`` of the plane normal down to the plane.

    The box axis nearest the normal becomes its +z (the others are permuted to stay
    right-handed), and the bottom face moves onto the plane.
    """
    R = T_world_box[:3, :3]
    cosines = R.T @ plane.normal
    k = int(np.argmax(np.abs(cosines)))
    if np.arccos(min(1.0, abs(cosines[k]))) > max_angle_rad:
        return OrientedBox(T_world_box, extents_m)
    order = [(k + 1) % 3, (k + 2) % 3, k]
    R = R[:, order]
    ext = extents_m[order].copy()
    if R[:, 2] @ plane.normal < 0:
        R[:, 1:] = -R[:, 1:]
    c = T_world_box[:3, 3]
    bottom_height = float(plane.signed_distance_m(c[None, :] - R[:, 2] * ext[2] / 2)[0])
    drop = bottom_height / float(R[:, 2] @ plane.normal)
    ext[2] += drop
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = c - R[:, 2] * drop / 2
    return OrientedBox(T, ext)


def face_contacts(
    T_world_box: np.ndarray, extents_m: np.ndarray, approach_world: Mapping[str, np.ndarray]
) -> dict[str, BoxContact]:
    """One contact per arm on two opposite faces that the approach directions meet.

    The box axis most aligned with the difference of the two approach directions carries the
    pair; each arm gets the face that looks back at it.

    Args:
        T_world_box: box pose [m].
        extents_m: box edge lengths [m].
        approach_world: unit direction each arm moves along towards the box, two arms.
    """
    if len(approach_world) != 2:
        raise SkillError(
            f"contacts need exactly two arms' approach directions, got {sorted(approach_world)}"
        )
    (arm_a, a), (arm_b, b) = (
        (n, np.asarray(d, float) / np.linalg.norm(d)) for n, d in approach_world.items()
    )
    R = T_world_box[:3, :3]
    k = int(np.argmax(np.abs(R.T @ (a - b))))
    out: dict[str, BoxContact] = {}
    for arm, d in ((arm_a, a), (arm_b, b)):
        sign = -1.0 if R[:, k] @ d > 0 else 1.0
        n_out = sign * R[:, k]
        point = T_world_box[:3, 3] + n_out * extents_m[k] / 2
        face = ("+" if sign > 0 else "-") + "xyz"[k]
        out[arm] = BoxContact(arm, point, -n_out, face)
    return out


class CloudBoxEstimator:
    """Finds the box in a depth image and the contacts of two arms on it."""

    def __init__(self, params: CloudBoxParams | None = None) -> None:
        self.params = params or CloudBoxParams()

    def estimate(
        self,
        depth_m: np.ndarray,
        K: np.ndarray,
        T_world_camera: np.ndarray,
        approach_world: Mapping[str, np.ndarray],
    ) -> CloudBoxEstimate | BoxNotFound:
        """The box in one depth image (optical-frame depth [m], 3x3 ``K`` [px]).

        Args:
            depth_m: depth along the optical axis [m], 0 where invalid, shape (H, W).
            K: 3x3 camera matrix [px].
            T_world_camera: optical frame pose at capture [m].
            approach_world: unit approach direction per arm (two arms), world frame.
        """
        p = self.params
        up = np.asarray(p.up_world, dtype=float)
        clock = StageTimer()
        pts = transform_points(T_world_camera, depth_to_points(depth_m, K, p.stride))
        clock.lap("cloud")
        pts = crop_box(pts, np.asarray(p.workspace_lower_m), np.asarray(p.workspace_upper_m))
        clock.lap("crop")
        dense = pts[:: p.extent_subsample]
        pts = voxel_downsample(pts, p.voxel_m)
        clock.lap("voxel")
        if len(pts) < p.min_object_points:
            return BoxNotFound(
                f"only {len(pts)} depth points in the workspace {p.workspace_lower_m} to "
                f"{p.workspace_upper_m} m",
                clock.stages_ms,
            )
        tabletop = TabletopParams(
            up,
            p.plane_distance_m,
            p.plane_iterations,
            p.rest_angle_rad,
            p.outlier_neighbours,
            p.outlier_std_ratio,
            p.cluster_eps_m,
            p.cluster_min_points,
        )
        pts, clusters, plane = segment_tabletop(pts, tabletop, clock)
        if not clusters or len(clusters[0]) < p.min_object_points:
            size = len(clusters[0]) if clusters else 0
            return BoxNotFound(
                f"no object on the table: largest cluster has {size} points, need "
                f"{p.min_object_points}",
                clock.stages_ms,
            )
        obj = pts[clusters[0]]
        T_world_box, extents = minimal_box(obj)
        if plane is not None and not _has_axis_near(T_world_box, plane.normal, p.rest_angle_rad):
            T_world_box, extents = upright_box(obj, plane)
        near = _points_near_box(dense, T_world_box, extents, 2.0 * p.voxel_m)
        if plane is not None:
            near = near[plane.signed_distance_m(near) > p.plane_distance_m]
        T_world_box, extents = fit_extents(
            near if len(near) >= len(obj) else obj, T_world_box, p.extent_quantile
        )
        if plane is not None:
            T_world_box, extents = rest_on_plane(T_world_box, extents, plane, p.rest_angle_rad)
        clock.lap("obb")
        contacts = face_contacts(T_world_box, extents, approach_world)
        clock.lap("contacts")
        return CloudBoxEstimate(T_world_box, extents, contacts, obj, plane, clock.stages_ms)
