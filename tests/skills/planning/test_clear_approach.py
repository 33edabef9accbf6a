"""Clear-approach planner: box distances, the smallest clear turn, raises, tilts, vias, fallbacks,
the arm's reach check."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.control.hand_grasp import wrap_grasp
from skills.planning.clear_approach import (
    ClearApproach,
    ClearApproachParams,
    box_distance,
    forearm_clearance,
    path_clearance,
    plan_clear_approach,
    sample_path,
)

CAN = np.array([0.6, 0.0, 0.415])
AXIS = np.array([0.0, 0.0, 1.0])
ROBOT = np.array([0.0, 0.0, 0.333])
RANKED = np.eye(4)
RANKED[:3, 3] = CAN
START = np.array(
    [[0.0, 0.0, 1.0, 0.387], [0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.475], [0.0, 0.0, 0.0, 1.0]]
)


def box_points(centre: tuple[float, float, float], half: tuple[float, float, float]) -> np.ndarray:
    """Points on a grid filling an axis-aligned box [m] (a perceived distractor)."""
    axes = [np.linspace(c - h, c + h, 7) for c, h in zip(centre, half, strict=True)]
    return np.stack(np.meshgrid(*axes), axis=-1).reshape(-1, 3)


def plan(obstacles: np.ndarray, **kw: float):  # type: ignore[no-untyped-def]
    g = wrap_grasp(RANKED, CAN, AXIS, ROBOT, 0.10, 0.05, approach="robot")
    return plan_clear_approach(
        START,
        g.T_world_grasp,
        g.T_world_approach,
        g.T_world_pregrasp,
        CAN,
        AXIS,
        obstacles,
        ClearApproachParams(**kw),
        extent_m=0.23,
    )


def test_box_distance_is_signed_and_exact_on_faces_and_corners() -> None:
    lo, hi = np.zeros(3), np.ones(3)
    pts = np.array([[0.5, 0.5, 0.5], [2.0, 0.5, 0.5], [2.0, 2.0, 0.5], [0.5, 0.5, 0.9]])
    assert box_distance(pts, lo, hi) == pytest.approx([-0.5, 1.0, np.sqrt(2.0), -0.1])


def test_without_obstacles_the_grasp_is_kept_and_reached_directly() -> None:
    p = plan(np.zeros((0, 3)))
    g = wrap_grasp(RANKED, CAN, AXIS, ROBOT, 0.10, 0.05, approach="robot")
    assert p.clear and p.yaw_rad == 0.0 and p.raise_m == 0.0
    assert np.allclose(p.T_world_grasp, g.T_world_grasp)
    assert np.allclose(p.T_world_above, p.T_world_pregrasp)  # no via
    assert np.allclose(p.T_world_rise, START)


def test_a_box_in_front_of_the_can_turns_the_approach_and_keeps_the_margin() -> None:
    # a 6 x 6 x 12 cm box 15 cm in front of the can (towards the robot) and 14 cm to its right,
    # on the table (top at 0.30 m), where the open fingers sweep
    box = box_points((0.45, -0.14, 0.36), (0.03, 0.03, 0.06))
    p = plan(box)
    assert p.clear and abs(p.yaw_rad) > 0.0
    assert p.clearance_m >= 0.02
    # the turned path really clears the box by the margin
    path = sample_path(
        [START, p.T_world_rise, p.T_world_above, p.T_world_pregrasp, p.T_world_grasp], 0.005
    )
    clearance, _ = path_clearance(path, box, ClearApproachParams(voxel_m=0.0))
    assert clearance >= 0.02 - 0.005
    # the grasp stays on the can's axis at the same height, turned about it
    assert np.linalg.norm(p.T_world_grasp[:2, 3] - CAN[:2]) < 1e-9
    assert p.T_world_grasp[2, 3] == pytest.approx(CAN[2])
    # the unturned approach would have hit it
    straight = plan(box, max_yaw_rad=0.0, raise_step_m=0.0)
    assert not straight.clear and straight.clearance_m < 0.0


def ring(height_m: float) -> np.ndarray:
    """Eight 5 x 5 cm boxes ``height_m`` tall standing 12 cm around the can."""
    return np.concatenate(
        [
            box_points(
                (0.6 + 0.12 * np.cos(t), 0.12 * np.sin(t), 0.30 + height_m / 2),
                (0.025, 0.025, height_m / 2),
            )
            for t in np.linspace(0, 2 * np.pi, 8, endpoint=False)
        ]
    )


def test_low_boxes_on_every_side_raise_the_grasp_above_them() -> None:
    p = plan(ring(0.04))
    assert p.clear and p.raise_m == pytest.approx(0.04) and p.yaw_rad == 0.0
    assert p.T_world_grasp[2, 3] == pytest.approx(CAN[2] + 0.04)


def test_tall_boxes_on_every_side_give_the_clearest_plan_not_clear() -> None:
    p = plan(ring(0.08))
    assert not p.clear and p.clearance_m < 0.02 and p.candidates == 51


def test_bad_inputs_raise() -> None:
    with pytest.raises(SkillError, match="degenerate object axis"):
        plan_clear_approach(START, START, START, START, CAN, np.zeros(3), np.zeros((0, 3)))
    with pytest.raises(SkillError, match="not finite"):
        plan_clear_approach(START, START, START, START, CAN, AXIS, np.full((1, 3), np.nan))


def test_when_no_approach_is_clear_the_reach_still_goes_over_the_boxes_in_its_way() -> None:
    # tall boxes on every side: no turn or raise keeps the approach clear; a box on the way
    # from the start: the reach to the pre-grasp still passes over it (it used to be the
    # unchecked straight line: seed 40's wrist rested on a box, seeds 7 and 13's fingers
    # pushed one)
    boxes = np.concatenate([ring(0.08), box_points((0.42, 0.0, 0.36), (0.03, 0.03, 0.06))])
    p = plan(boxes)
    assert not p.clear
    exact = ClearApproachParams(voxel_m=0.0)
    assert p.T_world_above[2, 3] > p.T_world_pregrasp[2, 3]  # the via is used
    across = sample_path([START, p.T_world_rise, p.T_world_above], 0.005)
    assert path_clearance(across, boxes, exact)[0] > 0.0  # over the box, not through it
    reach = sample_path([START, p.T_world_rise, p.T_world_above, p.T_world_pregrasp], 0.005)
    direct = sample_path([START, p.T_world_pregrasp], 0.005)
    assert path_clearance(direct, boxes, exact)[0] < 0.0
    assert path_clearance(reach, boxes, exact)[0] > path_clearance(direct, boxes, exact)[0]


def test_the_forearm_is_a_segment_from_the_wrist_towards_the_shoulder() -> None:
    g = wrap_grasp(RANKED, CAN, AXIS, ROBOT, 0.10, 0.05, approach="robot")
    p = ClearApproachParams(voxel_m=0.0)
    wrist = g.T_world_grasp[:3, :3] @ np.array(p.wrist_m) + g.T_world_grasp[:3, 3]
    towards = (np.array(p.shoulder_m) - wrist) / np.linalg.norm(np.array(p.shoulder_m) - wrist)
    # a point on the line 20 cm from the wrist, 5 cm across it (below): inside the 6 cm radius;
    # none of the hand's boxes reaches it
    across = np.cross(towards, [0.0, 1.0, 0.0])
    across /= np.linalg.norm(across)
    point = (wrist + 0.2 * towards + 0.05 * across)[None]
    boxes, _ = path_clearance(
        [g.T_world_grasp], point, p.model_copy(update={"forearm_length_m": 0})
    )
    assert boxes > 0.05
    assert forearm_clearance([g.T_world_grasp], point, p) == pytest.approx(-0.01)
    assert path_clearance([g.T_world_grasp], point, p) == (pytest.approx(-0.01), "forearm")
    # beyond the segment's end the distance is to its end point
    far = (wrist + 0.5 * towards)[None]
    assert forearm_clearance([g.T_world_grasp], far, p) == pytest.approx(0.2 - 0.06)


def test_a_box_right_in_front_tilts_the_approach_down_over_it() -> None:
    # a 6 x 6 x 12 cm box 15 cm straight in front of the can (seeds 33, 35, 71, 81): no level
    # turn or raise clears it (the hand and wrist span 45 cm across the approach), an approach
    # tilted down 45 deg about the fingers' axis passes over it
    box = box_points((0.45, 0.0, 0.36), (0.03, 0.03, 0.06))
    level = plan(box)
    assert not level.clear and level.pitch_rad == 0.0
    p = plan(box, max_pitch_rad=0.79)
    assert p.clear and p.pitch_rad == pytest.approx(np.deg2rad(45.0), abs=1e-3)
    z = p.T_world_grasp[:3, 2]
    assert z[2] == pytest.approx(-np.sin(np.deg2rad(45.0)), abs=1e-3)  # coming down
    # still a wrap: the fingers across the can's axis, the grasp origin on the axis
    assert abs(p.T_world_grasp[:3, 0] @ AXIS) < 1e-9
    assert np.linalg.norm(p.T_world_grasp[:2, 3] - CAN[:2]) < 1e-9
    # the pre-grasp backs off along the tilted approach: up and away from the box
    assert p.T_world_pregrasp[2, 3] == pytest.approx(
        p.T_world_grasp[2, 3] + 0.1 * np.sin(np.pi / 4)
    )


def test_a_candidate_the_arm_cannot_reach_is_passed_over() -> None:
    # no obstacles: every candidate is clear; the arm's check refuses the untuned one
    seen: list[float] = []

    def reachable(c: ClearApproach) -> bool:
        seen.append(c.yaw_rad)
        return c.yaw_rad != 0.0

    g = wrap_grasp(RANKED, CAN, AXIS, ROBOT, 0.10, 0.05, approach="robot")
    args = (START, g.T_world_grasp, g.T_world_approach, g.T_world_pregrasp, CAN, AXIS)
    p = plan_clear_approach(*args, np.zeros((0, 3)), None, 0.23, None, reachable)
    assert p.clear and p.reachable and p.yaw_rad == pytest.approx(np.deg2rad(5.0), abs=1e-3)
    assert p.reach_checks == 2 and seen[0] == 0.0
    # none reachable: the cheapest clear one, said to be unreachable
    p = plan_clear_approach(*args, np.zeros((0, 3)), None, 0.23, None, lambda c: False)
    assert p.clear and not p.reachable and p.yaw_rad == 0.0 and p.reach_checks == 51


def test_when_nothing_is_clear_the_clearest_reachable_candidate_is_taken() -> None:
    boxes = ring(0.08)
    few = ClearApproachParams(max_yaw_rad=0.2)  # turns of 0, +-5, +-10 deg: 15 candidates
    clearest = plan(boxes, max_yaw_rad=0.2)
    g = wrap_grasp(RANKED, CAN, AXIS, ROBOT, 0.10, 0.05, approach="robot")
    args = (START, g.T_world_grasp, g.T_world_approach, g.T_world_pregrasp, CAN, AXIS, boxes)
    refused = (clearest.yaw_rad, clearest.raise_m)
    p = plan_clear_approach(*args, few, 0.23, None, lambda c: (c.yaw_rad, c.raise_m) != refused)
    assert not p.clear and p.reachable and (p.yaw_rad, p.raise_m) != refused
    assert p.clearance_m <= clearest.clearance_m and p.reach_checks == 2
