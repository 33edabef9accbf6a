"""Box-pose command: exact midpoint and 5-DoF orientation, mapping, clamp, rate limit, hold."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ambidex.errors import SkillError
from skills.operator.box_pose import BoxPoseCommander, BoxPoseParams, compute_box_pose_operator

coords = st.floats(-1.0, 1.0)
vec3 = st.tuples(coords, coords, coords).map(np.array)


def _unit_not_vertical(v: np.ndarray) -> bool:
    n = np.linalg.norm(v)
    return n > 0.1 and abs(v[2]) / n < 0.9


@settings(max_examples=100, deadline=None)
@given(mid=vec3, ray=vec3.filter(_unit_not_vertical), width=st.floats(0.1, 1.0))
def test_box_pose_is_the_midpoint_with_y_along_the_ray_and_z_nearest_up(mid, ray, width):
    y = ray / np.linalg.norm(ray)
    left, right = mid + 0.5 * width * y, mid - 0.5 * width * y
    T = compute_box_pose_operator(left, right, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(T[:3, 3], mid, atol=1e-12)
    np.testing.assert_allclose(T[:3, 1], y, atol=1e-12)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # roll held level: z is up with its component along the ray removed
    up = np.array([0.0, 0.0, 1.0])
    z = up - (up @ y) * y
    np.testing.assert_allclose(T[:3, 2], z / np.linalg.norm(z), atol=1e-12)
    assert T[2, 0] == pytest.approx(0.0, abs=1e-12)  # x stays horizontal: no roll


@settings(max_examples=50, deadline=None)
@given(angle=st.floats(-np.pi, np.pi), width=st.floats(0.2, 0.8))
def test_yawing_the_hands_yaws_the_box_by_the_same_angle(angle, width):
    c, s = np.cos(angle), np.sin(angle)
    y = np.array([-s, c, 0.0])  # the ray rotated by `angle` from the world y axis
    mid = np.array([0.4, 0.0, 1.1])
    T = compute_box_pose_operator(mid + width / 2 * y, mid - width / 2 * y, np.array([0, 0, 1.0]))
    expected = Rotation.from_euler("z", angle).as_matrix()
    np.testing.assert_allclose(T[:3, :3], expected, atol=1e-12)


def test_coincident_hands_are_refused():
    with pytest.raises(SkillError, match="coincide"):
        compute_box_pose_operator(np.ones(3), np.ones(3), np.array([0, 0, 1.0]))


def test_mapping_applies_rotation_scale_and_offset():
    R = Rotation.from_euler("z", 180, degrees=True).as_matrix()
    params = BoxPoseParams(
        scale=0.5,
        R_world_operator=R,
        offset_m=np.array([1.0, 0.0, 0.2]),
        workspace_min_m=np.array([-5.0, -5.0, -5.0]),
        workspace_max_m=np.array([5.0, 5.0, 5.0]),
    )
    cmd = BoxPoseCommander(params).update(
        0.0, np.array([0.4, 0.2, 1.0]), np.array([0.4, -0.2, 1.0])
    )
    assert cmd is not None and cmd.fresh
    np.testing.assert_allclose(cmd.T_world_box[:3, 3], [1.0 - 0.2, 0.0, 0.2 + 0.5], atol=1e-12)
    np.testing.assert_allclose(cmd.T_world_box[:3, 1], [0.0, -1.0, 0.0], atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(left=vec3.map(lambda v: 3 * v), right=vec3.map(lambda v: 3 * v))
def test_commands_always_stay_inside_the_workspace(left, right):
    lo, hi = np.array([0.2, -0.4, 0.7]), np.array([0.9, 0.4, 1.4])
    cmdr = BoxPoseCommander(BoxPoseParams(workspace_min_m=lo, workspace_max_m=hi))
    cmd = cmdr.update(0.0, left, right)
    if cmd is None:
        assert np.linalg.norm(left - right) < cmdr.params.min_hand_distance_m
        return
    p = cmd.T_world_box[:3, 3]
    assert np.all(p >= lo - 1e-12) and np.all(p <= hi + 1e-12)
    assert cmd.clamped == bool(np.any((0.5 * (left + right) < lo) | (0.5 * (left + right) > hi)))


@settings(max_examples=30, deadline=None)
@given(
    steps=st.lists(
        st.tuples(vec3, st.floats(-np.pi, np.pi), st.floats(0.01, 0.2)), min_size=2, max_size=20
    )
)
def test_rate_limit_bounds_every_step(steps):
    params = BoxPoseParams(max_speed_m_s=0.2, max_angular_speed_rad_s=0.4)
    cmdr = BoxPoseCommander(params)
    t, prev = 0.0, None
    for mid, yaw, dt in steps:
        t += dt
        y = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
        cmd = cmdr.update(t, mid + 0.2 * y, mid - 0.2 * y)
        assert cmd is not None
        if prev is not None:
            credited = min(dt, params.max_step_dt_s)
            moved = np.linalg.norm(cmd.T_world_box[:3, 3] - prev.T_world_box[:3, 3])
            turned = Rotation.from_matrix(
                prev.T_world_box[:3, :3].T @ cmd.T_world_box[:3, :3]
            ).magnitude()
            assert moved <= params.max_speed_m_s * credited + 1e-9
            assert turned <= params.max_angular_speed_rad_s * credited + 1e-9
        prev = cmd


def test_rate_limited_command_converges_on_a_still_target():
    cmdr = BoxPoseCommander(BoxPoseParams(max_speed_m_s=0.25))
    cmdr.reset(np.eye(4) @ np.diag([1.0, 1.0, 1.0, 1.0]))
    left, right = np.array([0.5, 0.2, 1.0]), np.array([0.5, -0.2, 1.0])
    cmd = None
    for k in range(1, 200):
        cmd = cmdr.update(k / 30, left, right)
    assert cmd is not None and not cmd.rate_limited
    np.testing.assert_allclose(cmd.T_world_box[:3, 3], [0.5, 0.0, 1.0], atol=1e-9)


def test_lost_hands_hold_the_last_command_with_its_stamp():
    cmdr = BoxPoseCommander()
    first = cmdr.update(1.0, np.array([0.4, 0.2, 1.0]), np.array([0.4, -0.2, 1.0]))
    held = cmdr.update(1.5, None, None)
    low = cmdr.update(1.6, np.array([0.9, 0.2, 1.0]), np.array([0.9, -0.2, 1.0]), confidence=0.2)
    assert first is not None and held is not None and low is not None
    assert not held.fresh and not low.fresh
    assert held.stamp_s == low.stamp_s == 1.0
    np.testing.assert_array_equal(held.T_world_box, first.T_world_box)
    np.testing.assert_array_equal(low.T_world_box, first.T_world_box)


def test_nothing_is_commanded_before_the_first_fresh_frame():
    assert BoxPoseCommander().update(0.0, None, None) is None


def test_vertical_ray_keeps_the_previous_roll():
    cmdr = BoxPoseCommander(BoxPoseParams(max_angular_speed_rad_s=100.0, max_speed_m_s=100.0))
    mid = np.array([0.5, 0.0, 1.0])
    tilt = np.array([0.0, np.cos(1.2), np.sin(1.2)])  # 69 deg up from horizontal
    a = cmdr.update(0.0, mid + 0.2 * tilt, mid - 0.2 * tilt)
    b = cmdr.update(0.1, mid + np.array([0, 0, 0.2]), mid - np.array([0, 0, 0.2]))
    assert a is not None and b is not None
    np.testing.assert_allclose(b.T_world_box[:3, 1], [0, 0, 1.0], atol=1e-12)
    # x keeps pointing where it did: the unobservable roll was not invented
    np.testing.assert_allclose(b.T_world_box[:3, 0], a.T_world_box[:3, 0], atol=1e-12)


def test_bad_mapping_is_refused():
    with pytest.raises(SkillError, match="rotation"):
        BoxPoseParams(R_world_operator=np.diag([1.0, 1.0, 2.0]))
    with pytest.raises(SkillError, match="exceeds"):
        BoxPoseParams(workspace_min_m=np.array([1.0, 0, 0]), workspace_max_m=np.array([0.0, 1, 1]))
