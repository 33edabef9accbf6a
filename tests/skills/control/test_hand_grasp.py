"""Wrap-grasp hand poses from a ranked antipodal pair (skills.control.hand_grasp)."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.control.hand_grasp import backed_off, wrap_grasp

ROBOT = np.array([0.0, 0.0, 0.333])
CAN_CENTROID = np.array([0.55, -0.15, 0.42])
UP = np.array([0.0, 0.0, 1.0])


def _ranked(approach: np.ndarray, pair: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """A ranked grasp frame as the perception writes it: y along the pair, z the approach."""
    z = approach / np.linalg.norm(approach)
    y = pair / np.linalg.norm(pair)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = np.cross(y, z), y, z, origin
    return T


def _camera_side_grasp() -> np.ndarray:
    # seen from a camera beyond the can: approach towards the robot and down, pair horizontal
    pair = np.array([0.55, -0.83, 0.0])
    approach = np.array([-0.72, -0.48, -0.51])
    approach -= pair * (approach @ pair) / (pair @ pair)
    return _ranked(approach, pair, CAN_CENTROID + np.array([0.02, 0.01, 0.003]))


@pytest.mark.parametrize("approach", ["pair", "robot"])
def test_wrap_grasp_faces_the_axis_from_the_robot_side_with_fingers_around_the_axis(
    approach: str,
) -> None:
    g = wrap_grasp(_camera_side_grasp(), CAN_CENTROID, -UP, ROBOT, approach=approach)  # type: ignore[arg-type]
    R, p = g.T_world_grasp[:3, :3], g.T_world_grasp[:3, 3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # centred on the axis at the pair's height
    np.testing.assert_allclose(p, [*CAN_CENTROID[:2], CAN_CENTROID[2] + 0.003], atol=1e-12)
    # approach perpendicular to the axis, from the robot's side; fingers perpendicular to both,
    # to the robot's left of the approach
    z, x = R[:, 2], R[:, 0]
    assert abs(z @ UP) < 1e-12 and abs(x @ UP) < 1e-12
    assert z @ (p - ROBOT) > 0
    assert x @ np.cross(UP, z) > 0.99
    if approach == "robot":
        towards = (p - ROBOT) * [1, 1, 0]
        np.testing.assert_allclose(z, towards / np.linalg.norm(towards), atol=1e-12)
    else:
        assert abs(z @ _camera_side_grasp()[:3, 1]) < 1e-12


def test_pregrasp_and_approach_poses_lie_back_along_the_approach() -> None:
    g = wrap_grasp(_camera_side_grasp(), CAN_CENTROID, UP, ROBOT, pregrasp_m=0.10, approach_m=0.05)
    z = g.T_world_grasp[:3, 2]
    np.testing.assert_allclose(g.T_world_pregrasp[:3, 3], g.T_world_grasp[:3, 3] - 0.10 * z)
    np.testing.assert_allclose(g.T_world_approach[:3, 3], g.T_world_grasp[:3, 3] - 0.05 * z)
    np.testing.assert_array_equal(g.T_world_pregrasp[:3, :3], g.T_world_grasp[:3, :3])
    np.testing.assert_allclose(backed_off(g.T_world_approach, -0.05), g.T_world_grasp, atol=1e-15)


def test_wrap_grasp_rejects_a_pair_along_the_axis_and_a_robot_on_the_axis() -> None:
    along_axis = _ranked(np.array([-1.0, 0.0, 0.0]), UP, CAN_CENTROID)
    with pytest.raises(SkillError, match="pair line along the main axis"):
        wrap_grasp(along_axis, CAN_CENTROID, UP, ROBOT)
    with pytest.raises(SkillError, match="robot point on the main axis"):
        wrap_grasp(_camera_side_grasp(), CAN_CENTROID, UP, CAN_CENTROID + UP, approach="robot")
    with pytest.raises(SkillError, match="pregrasp_m"):
        wrap_grasp(_camera_side_grasp(), CAN_CENTROID, UP, ROBOT, pregrasp_m=-0.1)
