"""Grasp-point stages on synthetic clouds: PCA axis, normals, pair scores, hand frame."""

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.perception.grasp_points import (
    GraspPointParams,
    GraspPointRanker,
    contour_normals,
    grasp_frame,
    normals_and_curvature,
    principal_axis,
    refine_axis,
    score_pairs,
)


def half_cylinder(axis: np.ndarray, radius: float, length: float, step: float) -> np.ndarray:
    """The half of a cylinder's side facing -x (as seen by a camera on the -x side)."""
    axis = axis / np.linalg.norm(axis)
    u = np.cross(axis, [0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    pts = []
    for t in np.arange(-length / 2, length / 2, step):
        for phi in np.linspace(0, 2 * np.pi, int(2 * np.pi * radius / step), endpoint=False):
            p = t * axis + radius * (np.cos(phi) * u + np.sin(phi) * v)
            if p[0] < 0.0:
                pts.append(p)
    return np.array(pts)


def test_pca_finds_the_long_axis_of_a_box_cloud() -> None:
    pts = np.random.default_rng(0).uniform([-0.1, -0.02, -0.03], [0.1, 0.02, 0.03], (2000, 3))
    c, a = principal_axis(pts)
    assert np.linalg.norm(c) < 0.01 and abs(a[0]) > 0.99


def test_side_normals_refine_a_tilted_pca_axis() -> None:
    axis = np.array([0.0, 0.3, 1.0]) / np.linalg.norm([0.0, 0.3, 1.0])
    pts = half_cylinder(axis, 0.033, 0.12, 0.003)
    normals, curvature = normals_and_curvature(pts, 0.012, np.array([-1.0, 0.0, 0.0]))
    assert np.all(normals[:, 0] < 0.2)
    assert np.median(curvature) < 0.05
    tilted = axis + np.array([0.0, 0.0, 0.0]) + np.array([-0.2, 0.1, 0.0])
    refined = refine_axis(tilted / np.linalg.norm(tilted), normals)
    assert np.rad2deg(np.arccos(abs(refined @ axis))) < 2.0


def test_antipodal_pair_across_the_axis_scores_best() -> None:
    pts = np.array([[0.0, -0.03, 0.0], [0.0, 0.03, 0.0], [-0.02, 0.0, 0.0], [0.0, 0.03, 0.04]])
    normals = np.array([[0, -1.0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
    total, terms, pairs = score_pairs(
        pts, normals, np.zeros(4), np.zeros(3), np.array([0, 0, 1.0]), GraspPointParams()
    )
    best = pairs[int(np.argmin(total))]
    assert sorted(best.tolist()) == [0, 1]
    assert np.allclose(terms[int(np.argmin(total))], 0.0)


def test_contour_normals_are_perpendicular_to_the_axis_and_the_sight_line() -> None:
    pts = np.array([[0.0, 0.033, 0.0], [0.0, -0.033, 0.0]])
    est = np.array([[-0.5, 0.8, 0.1], [-0.5, -0.8, 0.0]])
    n = contour_normals(pts, est, np.array([0, 0, 1.0]), np.array([-1.0, 0.0, 0.3]))
    assert np.allclose(np.abs(n @ np.array([0, 0, 1.0])), 0.0)
    assert n[0, 1] > 0.9 and n[1, 1] < -0.9


def test_grasp_frame_has_the_fingers_across_and_the_palm_towards_the_object() -> None:
    T = grasp_frame(
        np.array([0.5, -0.03, 0.8]), np.array([0.5, 0.03, 0.8]), np.array([1.0, 0.0, -0.5])
    )
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3))
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    assert np.allclose(T[:3, 1], [0, 1, 0]) and T[0, 2] > 0.8
    assert np.allclose(T[:3, 3], [0.5, 0, 0.8])


def test_ranker_reports_why_an_empty_table_has_no_grasp() -> None:
    depth = np.zeros((48, 64), dtype=np.float32)
    K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
    res = GraspPointRanker().rank(depth, K, np.eye(4))
    assert res.objects == () and "no graspable object" in res.message


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("band_m", 0.0, "band_m > 0"),
        ("min_width_m", 0.2, r"0.2..0.15"),
        ("normal_radius_m", -0.01, "normal_radius_m > 0"),
        ("max_candidates", 1, "max_candidates >= 2"),
    ],
)
def test_grasp_point_params_reject_bad_values_naming_them(
    field: str, value: float, message: str
) -> None:
    with pytest.raises(SkillError, match=message):
        GraspPointParams(**{field: value})
