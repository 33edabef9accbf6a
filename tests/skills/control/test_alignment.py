"""Gripper alignment targets: palms facing each other with the smallest turn."""

from __future__ import annotations

import numpy as np

from skills.control.alignment import (
    aligned_gripper_targets,
    minimal_rotation,
    palm_misalignment_rad,
)
from skills.control.orientation import matrix_from_rotation_vector, rotation_vector


def test_minimal_rotation_takes_a_onto_b_by_the_angle_between_them() -> None:
    a, b = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.6, 0.8])
    R = minimal_rotation(a, b)
    np.testing.assert_allclose(R @ a, b, atol=1e-12)
    assert abs(np.linalg.norm(rotation_vector(R)) - np.pi / 2) < 1e-12
    np.testing.assert_allclose(minimal_rotation(a, -a) @ a, -a, atol=1e-12)


def test_aligned_targets_face_each_other_and_keep_positions() -> None:
    T_l, T_r = np.eye(4), np.eye(4)
    T_l[:3, 3], T_r[:3, 3] = [0.5, 0.2, 1.0], [0.5, -0.2, 1.05]
    T_l[:3, :3] = matrix_from_rotation_vector(
        np.array([0.3, -0.2, 0.1])
    ) @ matrix_from_rotation_vector(np.array([np.pi / 2, 0.0, 0.0]))
    T_r[:3, :3] = matrix_from_rotation_vector(
        np.array([-0.2, 0.1, 0.3])
    ) @ matrix_from_rotation_vector(np.array([-np.pi / 2, 0.0, 0.0]))
    assert palm_misalignment_rad(T_l, T_r) > 0.2
    A_l, A_r = aligned_gripper_targets(T_l, T_r)
    assert palm_misalignment_rad(A_l, A_r) < 1e-7  # arccos resolution near 0
    np.testing.assert_allclose(A_l[:3, 3], T_l[:3, 3])
    np.testing.assert_allclose(A_r[:3, 3], T_r[:3, 3])
    np.testing.assert_allclose(A_l[:3, 2], -A_r[:3, 2], atol=1e-12)  # collinear normals
