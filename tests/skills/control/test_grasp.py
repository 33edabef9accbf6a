"""Grasp matrix: G^T carries an object twist to rigidly attached grippers; the palm frame."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.control.grasp import grasp_matrix, palm_midpoint_frame
from skills.control.orientation import matrix_from_rotation_vector, orientation_error


def test_grasp_matrix_transpose_matches_finite_differences_of_rigid_grippers() -> None:
    T_o = np.eye(4)
    T_o[:3, 3] = [0.5, 0.0, 1.0]
    T_o[:3, :3] = matrix_from_rotation_vector(np.array([0.1, 0.2, 0.3]))
    offsets = [np.eye(4), np.eye(4)]
    offsets[0][:3, 3] = [0.0, 0.15, 0.02]
    offsets[1][:3, 3] = [0.01, -0.15, -0.03]
    grippers = [T_o @ T_off for T_off in offsets]
    G = grasp_matrix(T_o[:3, 3], [T[:3, 3] for T in grippers])
    assert G.shape == (6, 12)
    xi = np.array([0.3, -0.1, 0.2, 0.5, -0.4, 0.7])
    h = 1e-6
    D = np.eye(4)
    D[:3, :3] = matrix_from_rotation_vector(h * xi[3:])
    D[:3, 3] = h * xi[:3] + T_o[:3, 3] - D[:3, :3] @ T_o[:3, 3]  # twist about the object origin
    moved = [D @ T for T in grippers]
    twists = G.T @ xi
    for i, (T0, T1) in enumerate(zip(grippers, moved, strict=True)):
        np.testing.assert_allclose(
            (T1[:3, 3] - T0[:3, 3]) / h, twists[6 * i : 6 * i + 3], atol=1e-6
        )
        eps, _ = orientation_error(T1[:3, :3], T0[:3, :3])
        np.testing.assert_allclose(2 * eps / h, twists[6 * i + 3 : 6 * i + 6], atol=1e-6)


def test_grasp_matrix_sums_gripper_wrenches_into_the_object_wrench() -> None:
    G = grasp_matrix(np.zeros(3), [np.array([0.0, 0.2, 0.0]), np.array([0.0, -0.2, 0.0])])
    squeeze = np.r_[0.0, -10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(G @ squeeze, 0.0, atol=1e-12)  # internal force: no net wrench
    lift = np.r_[0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(G @ lift, [0, 0, 10.0, 0, 0, 0], atol=1e-12)


def test_palm_midpoint_frame_puts_y_from_right_to_left_and_z_nearest_up() -> None:
    left, right = np.array([0.5, 0.2, 1.05]), np.array([0.45, -0.2, 1.0])
    T = palm_midpoint_frame(left, right)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(T[:3, 3], 0.5 * (left + right), atol=1e-12)
    np.testing.assert_allclose(R[:, 1], (left - right) / np.linalg.norm(left - right), atol=1e-12)
    assert R[2, 2] > 0.99 and abs(R[:, 2] @ R[:, 1]) < 1e-12  # up, as far as the line allows
    with pytest.raises(SkillError, match="coincide"):
        palm_midpoint_frame(left, left)
    with pytest.raises(SkillError, match="vertical"):
        palm_midpoint_frame(left, left - np.array([0.0, 0.0, 0.3]))
