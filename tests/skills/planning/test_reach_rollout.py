"""Kinematic roll-out of a planned reach: the arm's own DLS law on the arm_hand Panda model."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from drivers.descriptions.allegro import arm_hand
from skills.control.hand_grasp import backed_off, wrap_grasp
from skills.planning.clear_approach import ClearApproach, turned
from skills.planning.reach_rollout import ReachChecker, grasp_waypoints

HOME = np.array([0.0, -0.7854, 0.0, -2.35619, 0.0, 1.5708, 0.7854])
"""The arm's home configuration (drivers/robots/arm_hand.yaml) [rad]."""
JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
AXIS = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def checker() -> ReachChecker:
    return ReachChecker(arm_hand().arm_model("arm"), JOINTS, "hand_grasp")


def grasp_plan(
    checker: ReachChecker, can: tuple[float, float, float], yaw_deg: float
) -> ClearApproach:
    """The direct reach (no via) to a wrap grasp of a can, turned about its axis."""
    c = np.array(can)
    ranked = np.eye(4)
    ranked[:3, 3] = c
    g = wrap_grasp(ranked, c, AXIS, np.array([0.0, 0.0, 0.333]), approach="robot")
    G = turned(g.T_world_grasp, c, AXIS, np.deg2rad(yaw_deg))
    start = checker.frame_pose(HOME)
    return ClearApproach(
        np.deg2rad(yaw_deg),
        G,
        backed_off(G, 0.05),
        backed_off(G, 0.10),
        backed_off(G, 0.10),
        start,
        np.inf,
        True,
        1,
    )


def test_a_grasp_in_front_of_the_arm_is_reached_at_every_stop(checker: ReachChecker) -> None:
    plan = grasp_plan(checker, (0.55, 0.0, 0.42), 0.0)
    stops = grasp_waypoints(plan, 0.02, 0.10)
    out = checker.roll_out(HOME, stops, range(len(stops)))
    assert out.feasible and out.failed_stop == -1
    assert out.position_error_m <= 0.003 and out.min_singular_value > 0.05
    # the set point's hand is where the last stop asked (the lift, 10 cm up)
    T = checker.frame_pose(out.q_end)
    assert np.linalg.norm(T[:3, 3] - stops[-1][:3, 3]) <= 0.003


def test_the_grasp_turned_minus_40_deg_that_left_seed_61_short_is_refused(
    checker: ReachChecker,
) -> None:
    # seed 61's can (0.639, 0.084) m, grasped 4 cm up: turned -40 deg the final advance and the
    # retract stopped 9-15 mm short with the arm at a singularity; -30 deg arrived
    can = (0.6386, 0.0838, 0.4605)
    bad = grasp_waypoints(grasp_plan(checker, can, -40.0), 0.02, 0.10)
    out = checker.roll_out(HOME, bad, range(len(bad)))
    assert not out.feasible and out.failed_stop >= 4  # the grasp or after
    good = grasp_waypoints(grasp_plan(checker, can, -30.0), 0.02, 0.10)
    assert checker.roll_out(HOME, good, range(len(good))).feasible


def test_a_target_out_of_reach_is_not_reached(checker: ReachChecker) -> None:
    T = checker.frame_pose(HOME)
    T[0, 3] += 0.8
    out = checker.roll_out(HOME, [T], [0])
    assert not out.feasible and out.failed_stop == 0 and out.position_error_m > 0.1


def test_bad_inputs_raise(checker: ReachChecker) -> None:
    T = checker.frame_pose(HOME)
    with pytest.raises(SkillError, match="q_start"):
        checker.roll_out(HOME[:6], [T], [0])
    with pytest.raises(SkillError, match="no waypoints"):
        checker.roll_out(HOME, [], [])
    with pytest.raises(SkillError, match="outside"):
        checker.roll_out(HOME, [T], [1])
