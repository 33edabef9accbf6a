"""Minimum-jerk and guarded-approach plans, and the planned velocities the servo loops read."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.control.orientation import matrix_from_rotation_vector, rotation_vector
from skills.planning.human_like import GuardedApproachPlan, HumanLikePlanner, MinimumJerkPlan


def _pose(rotvec: tuple[float, float, float], p_m: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = matrix_from_rotation_vector(np.array(rotvec))
    T[:3, 3] = p_m
    return T


T_START = _pose((0.1, -0.2, 0.3), (0.4, 0.1, 0.9))
T_GOAL = _pose((-0.3, 0.4, 0.1), (0.55, -0.05, 1.1))


def _fd_velocity(plan, t_s: float, h: float = 1e-6) -> np.ndarray:
    return (plan.pose_at(t_s + h)[:3, 3] - plan.pose_at(t_s - h)[:3, 3]) / (2 * h)


def test_minimum_jerk_plan_rests_at_both_ends_and_peaks_at_1_875_times_the_mean_speed() -> None:
    plan = MinimumJerkPlan(T_START, T_GOAL, 2.0)
    np.testing.assert_allclose(plan.pose_at(0.0), T_START, atol=1e-12)
    np.testing.assert_allclose(plan.pose_at(2.0), T_GOAL, atol=1e-12)
    np.testing.assert_allclose(plan.pose_at(-1.0), T_START, atol=1e-12)  # clamped
    np.testing.assert_allclose(plan.pose_at(5.0), T_GOAL, atol=1e-12)
    d = T_GOAL[:3, 3] - T_START[:3, 3]
    np.testing.assert_allclose(plan.velocity_at(1.0), 1.875 * d / 2.0, atol=1e-12)
    for t in (0.0, 2.0, -0.1, 2.1):
        assert not plan.velocity_at(t).any()


@pytest.mark.parametrize("t_s", [0.1, 0.5, 0.9, 1.3, 1.9])
def test_minimum_jerk_velocity_is_the_derivative_of_the_path_along_a_straight_line(
    t_s: float,
) -> None:
    plan = MinimumJerkPlan(T_START, T_GOAL, 2.0)
    np.testing.assert_allclose(plan.velocity_at(t_s), _fd_velocity(plan, t_s), atol=1e-7)
    p = plan.pose_at(t_s)[:3, 3] - T_START[:3, 3]
    d = T_GOAL[:3, 3] - T_START[:3, 3]
    np.testing.assert_allclose(np.cross(p, d), 0.0, atol=1e-12)
    # the orientation turns about one fixed axis (the geodesic)
    turn = rotation_vector(T_START[:3, :3].T @ plan.pose_at(t_s)[:3, :3])
    full = rotation_vector(T_START[:3, :3].T @ T_GOAL[:3, :3])
    np.testing.assert_allclose(np.cross(turn, full), 0.0, atol=1e-9)


def test_minimum_jerk_plan_rejects_a_nonpositive_duration() -> None:
    with pytest.raises(SkillError, match=r"-1\.0"):
        MinimumJerkPlan(T_START, T_GOAL, -1.0)


def test_guarded_approach_stops_short_then_creeps_along_the_contact_normal_past_it() -> None:
    T_contact = _pose((0.0, np.pi / 2, 0.0), (0.6, 0.0, 1.0))  # z along world +x
    z = T_contact[:3, 2]
    plan = GuardedApproachPlan(
        T_START, T_contact, 1.0, near_m=0.015, speed_m_s=0.02, overshoot_m=0.03
    )
    assert plan.creep_start_s == 1.0
    assert plan.duration_s == pytest.approx(1.0 + 0.045 / 0.02)
    np.testing.assert_allclose(plan.pose_at(0.0), T_START, atol=1e-12)
    near = plan.pose_at(1.0)
    np.testing.assert_allclose(near[:3, 3], T_contact[:3, 3] - 0.015 * z, atol=1e-12)
    np.testing.assert_allclose(near[:3, :3], T_contact[:3, :3], atol=1e-12)
    # the creep touches the contact 0.75 s later and ends 3 cm past it, then stays
    np.testing.assert_allclose(plan.pose_at(1.75)[:3, 3], T_contact[:3, 3], atol=1e-12)
    end = T_contact[:3, 3] + 0.03 * z
    np.testing.assert_allclose(plan.pose_at(plan.duration_s)[:3, 3], end, atol=1e-12)
    np.testing.assert_allclose(plan.pose_at(plan.duration_s + 1.0)[:3, 3], end, atol=1e-12)
    for t in (0.3, 0.7, 1.2, 2.5):
        np.testing.assert_allclose(plan.velocity_at(t), _fd_velocity(plan, t), atol=1e-7)
    np.testing.assert_allclose(plan.velocity_at(2.0), 0.02 * z, atol=1e-15)
    assert not plan.velocity_at(plan.duration_s).any()


def test_guarded_approach_rejects_a_zero_speed_and_negative_distances() -> None:
    for kwargs in ({"speed_m_s": 0.0}, {"near_m": -0.01}, {"overshoot_m": -0.01}):
        with pytest.raises(SkillError, match="guarded approach"):
            GuardedApproachPlan(T_START, T_GOAL, 1.0, **kwargs)


def test_human_like_velocity_lookup_matches_the_exact_plan_and_is_zero_outside() -> None:
    v1 = np.array([0.0, 0.05, -0.02])
    plan = HumanLikePlanner().plan(T_START, T_GOAL, 1.5, goal_velocity=v1)
    for t in np.linspace(0.0, 1.5, 31):
        np.testing.assert_allclose(plan.velocity_at(t), plan.sample(t).velocity, atol=1e-5)
    np.testing.assert_allclose(plan.velocity_at(1.5), v1, atol=1e-9)
    assert not plan.velocity_at(-0.01).any() and not plan.velocity_at(1.51).any()
