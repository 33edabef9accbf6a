"""Point-cloud stages on synthetic arrays: depth to points, plane, clusters, boxes, contacts."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ambidex.errors import SkillError
from skills.perception.cloud_box import (
    CloudBoxParams,
    face_contacts,
    fit_extents,
    minimal_box,
    rest_on_plane,
    upright_box,
)
from skills.perception.clusters import cluster_points, remove_outliers, voxel_downsample
from skills.perception.depth_cloud import crop_box, depth_to_points, transform_points
from skills.perception.plane import fit_plane

K = np.array([[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]])
EXTENTS = np.array([0.405, 0.42, 0.31])


def box_surface(
    T_world_box: np.ndarray,
    extents: np.ndarray,
    step_m: float,
    faces: tuple[str, ...] = ("+z", "-x", "-y"),
) -> np.ndarray:
    """Points on some faces of a box (the ones a camera would see)."""
    pts = []
    for face in faces:
        k = "xyz".index(face[1])
        a, b = [i for i in range(3) if i != k]
        ua = np.arange(-extents[a] / 2, extents[a] / 2 + 1e-9, step_m)
        ub = np.arange(-extents[b] / 2, extents[b] / 2 + 1e-9, step_m)
        A, B = np.meshgrid(ua, ub)
        p = np.zeros((A.size, 3))
        p[:, a], p[:, b] = A.ravel(), B.ravel()
        p[:, k] = (1 if face[0] == "+" else -1) * extents[k] / 2
        pts.append(p)
    return transform_points(T_world_box, np.concatenate(pts))


def table_with_box(yaw: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.arange(-0.5, 1.5, 0.01), np.arange(-1.0, 1.0, 0.01))
    table = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, 0.75)])
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
    T[:3, 3] = [0.5, 0.05, 0.75 + EXTENTS[2] / 2]
    box = box_surface(T, EXTENTS, 0.008)
    box = box[box[:, 2] > 0.755]
    cloud = np.concatenate([table, box])
    return cloud + rng.normal(0.0, 0.001, cloud.shape), T


def test_depth_of_a_fronto_parallel_plane_back_projects_to_that_plane() -> None:
    depth = np.full((480, 640), 1.5, dtype=np.float32)
    depth[:10] = 0.0
    pts = depth_to_points(depth, K)
    assert len(pts) == 470 * 640
    assert np.allclose(pts[:, 2], 1.5)
    assert np.isclose(pts[:, 0].max(), (639 - 319.5) * 1.5 / 500)
    assert np.isclose(pts[:, 1].min(), (10 - 239.5) * 1.5 / 500)
    assert len(depth_to_points(depth, K, stride=2)) == 235 * 320


def test_crop_and_voxel_keep_points_inside_and_one_per_voxel() -> None:
    pts = np.random.default_rng(0).uniform(-1, 1, (5000, 3))
    inside = crop_box(pts, np.array([-0.5, -0.5, -0.5]), np.array([0.5, 0.5, 0.5]))
    assert np.all(np.abs(inside) <= 0.5) and 400 < len(inside) < 900
    assert len(voxel_downsample(pts, 0.5)) <= 125  # 2 m spans at most 5 voxels of 0.5 m


def test_ransac_finds_the_table_under_a_box_with_the_normal_up() -> None:
    cloud, _ = table_with_box(0.3)
    plane = fit_plane(cloud, 0.005, 200, up_hint=np.array([0.0, 0.0, 1.0]))
    assert np.rad2deg(np.arccos(plane.normal[2])) < 1.0
    assert abs(plane.offset_m + 0.75) < 0.002
    assert np.all(cloud[plane.inliers, 2] < 0.76)
    with pytest.raises(SkillError):
        fit_plane(cloud[:2])


def test_dbscan_separates_two_objects_largest_first_and_drops_noise() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal([0, 0, 0], 0.01, (300, 3))
    b = rng.normal([0.5, 0, 0], 0.01, (150, 3))
    noise = np.array([[2.0, 2.0, 2.0]])
    clusters = cluster_points(np.concatenate([a, b, noise]), 0.03, 5)
    assert [len(c) for c in clusters] == [300, 150]
    assert len(remove_outliers(np.concatenate([a, rng.uniform(1, 2, (5, 3))]), 20, 2.0)) <= 300


@pytest.mark.parametrize("yaw", [0.0, 0.4, 1.2, -2.5])
def test_box_on_the_table_gets_its_full_extents_from_three_visible_faces(yaw: float) -> None:
    cloud, T_true = table_with_box(yaw)
    plane = fit_plane(cloud, 0.005, 200, up_hint=np.array([0.0, 0.0, 1.0]))
    obj = cloud[~plane.inliers & (plane.signed_distance_m(cloud) > 0.005)]
    T, ext = upright_box(obj, plane)
    T, ext = fit_extents(obj, T, 0.0)
    T, ext = rest_on_plane(T, ext, plane, np.deg2rad(15))
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.005
    matched = np.abs(T_true[:3, :3].T @ T[:3, :3]) @ ext
    assert np.allclose(matched, EXTENTS, atol=0.006)
    T_obb, ext_obb = minimal_box(obj)
    assert np.linalg.det(T_obb[:3, :3]) > 0 and np.prod(ext_obb) > 0


def test_contacts_sit_on_the_faces_the_approach_directions_meet() -> None:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", np.pi / 2 + 0.1).as_matrix()
    T[:3, 3] = [0.5, 0.0, 0.4]
    contacts = face_contacts(
        T, EXTENTS, {"left": np.array([0, -1.0, 0]), "right": np.array([0, 1.0, 0])}
    )
    assert contacts["left"].face[1] == "x" and contacts["right"].face[1] == "x"
    assert contacts["left"].point_world[1] > 0.15 and contacts["right"].point_world[1] < -0.15
    assert contacts["left"].normal_world @ np.array([0, -1.0, 0]) > 0.99
    assert np.isclose(np.linalg.norm(contacts["left"].point_world - T[:3, 3]), EXTENTS[0] / 2)
    with pytest.raises(SkillError, match="two arms"):
        face_contacts(T, EXTENTS, {"left": np.array([0, -1.0, 0])})


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("voxel_m", 0.0, "must be positive"),
        ("stride", 0, "'stride': 0"),
        ("min_object_points", -1, "'min_object_points': -1"),
        ("extent_quantile", 0.5, r"\[0, 0.5\), got 0.5"),
    ],
)
def test_cloud_box_params_reject_bad_values_naming_them(
    field: str, value: float, message: str
) -> None:
    with pytest.raises(SkillError, match=message):
        CloudBoxParams(**{field: value})
