"""Quaternion error and its representation Jacobian."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ambidex.errors import SkillError
from skills.control.orientation import (
    matrix_from_quaternion,
    matrix_from_rotation_vector,
    orientation_error,
    pose_distance,
    quaternion_from_matrix,
    representation_jacobian,
    rodrigues_rows,
    rotation_vector,
)

vec3 = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=50, deadline=None)
@given(vec3)
def test_quaternion_round_trips_through_the_matrix(r: np.ndarray) -> None:
    R = matrix_from_rotation_vector(r)
    q = quaternion_from_matrix(R)
    assert q[0] >= 0
    np.testing.assert_allclose(matrix_from_quaternion(q), R, atol=1e-12)
    np.testing.assert_allclose(matrix_from_rotation_vector(rotation_vector(R)), R, atol=1e-9)


def test_orientation_error_is_zero_only_at_the_target() -> None:
    R = matrix_from_rotation_vector(np.array([0.3, -0.2, 0.5]))
    eps, eta = orientation_error(R, R)
    np.testing.assert_allclose(eps, 0.0, atol=1e-15)
    assert eta == 1.0
    Rd = matrix_from_rotation_vector(np.array([0.0, 0.0, 0.4]))
    eps, _ = orientation_error(R, Rd)
    assert np.linalg.norm(eps) > 0.05


@settings(max_examples=30, deadline=None)
@given(vec3, vec3, vec3)
def test_representation_jacobian_matches_finite_differences(
    r: np.ndarray, rd: np.ndarray, omega: np.ndarray
) -> None:
    R = matrix_from_rotation_vector(r)
    Rd = matrix_from_rotation_vector(rd)
    eps, eta = orientation_error(R, Rd)
    if eta < 1e-3:  # the sign flip of the quaternion at 180 degrees
        return
    h = 1e-6
    R_plus = matrix_from_rotation_vector(h * omega) @ R  # world-frame angular velocity
    R_minus = matrix_from_rotation_vector(-h * omega) @ R
    fd = (orientation_error(R_plus, Rd)[0] - orientation_error(R_minus, Rd)[0]) / (2 * h)
    np.testing.assert_allclose(representation_jacobian(eps, eta) @ omega, fd, atol=1e-7)


@given(vec3, vec3)
@settings(max_examples=50)
def test_pose_distance_is_the_origin_distance_and_the_relative_rotation_angle(
    r: np.ndarray, p: np.ndarray
) -> None:
    angle = float(np.linalg.norm(r))
    T_d, T = np.eye(4), np.eye(4)
    T_d[:3, :3] = matrix_from_rotation_vector(np.array([0.3, -0.2, 0.1]))
    T[:3, :3] = matrix_from_rotation_vector(r) @ T_d[:3, :3]
    T[:3, 3] = p
    d = pose_distance(T, T_d)
    assert d.position_m == pytest.approx(float(np.linalg.norm(p)), abs=1e-12)
    wrapped = angle % (2 * np.pi)
    assert d.angle_rad == pytest.approx(min(wrapped, 2 * np.pi - wrapped), abs=1e-6)


@pytest.mark.parametrize(
    "r", [np.array([0.3, -1.2, 2.0]), np.array([1e-13, 0.0, -2e-13]), np.array([3.1, 0.0, 0.0])]
)
def test_rodrigues_on_floats_equals_scipy_rotation_to_rounding(r: np.ndarray) -> None:
    expected = Rotation.from_rotvec(r).as_matrix()
    np.testing.assert_allclose(np.array(rodrigues_rows(*r.tolist())), expected, atol=2e-15)
    np.testing.assert_allclose(matrix_from_rotation_vector(r), expected, atol=2e-15)


def test_pose_distance_on_floats_is_the_array_formula_to_the_bit() -> None:
    rng = np.random.default_rng(11)
    for _ in range(500):
        T, T_d = np.eye(4), np.eye(4)
        T[:3, :3] = matrix_from_rotation_vector(rng.normal(size=3))
        T_d[:3, :3] = matrix_from_rotation_vector(0.01 * rng.normal(size=3)) @ T[:3, :3]
        T[:3, 3] = rng.normal(size=3)
        T_d[:3, 3] = T[:3, 3] + 1e-3 * rng.normal(size=3)
        d = T[:3, 3] - T_d[:3, 3]
        eps, _ = orientation_error(T[:3, :3], T_d[:3, :3])
        expected = (math.sqrt(float(d @ d)), 2.0 * math.asin(min(1.0, math.sqrt(float(eps @ eps)))))
        assert tuple(pose_distance(T, T_d)) == expected


def test_pose_distance_names_a_pose_of_the_wrong_shape() -> None:
    with pytest.raises(SkillError, match=r"4x4 .* got shapes \(3, 3\), \(4, 4\)"):
        pose_distance(np.eye(3), np.eye(4))
