"""Joint and Cartesian motion leaves and the limit guard on the real scenes."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours.control.align_grippers import AlignGrippers, AlignGrippersParams
from behaviours.control.move_to_joints import Home, HomeParams, MoveToJoints, MoveToJointsParams
from behaviours.control.move_to_pose import MoveToPose, MoveToPoseParams
from behaviours.guards.limit_guard import LimitGuard, LimitGuardParams
from behaviours.guards.slip_guard import SlipGuard, SlipGuardParams
from drivers.scenes import build_world
from skills.control.alignment import palm_misalignment_rad
from tests.behaviours.control.harness import Harness, set_key, torso_world


def _done(statuses: list[Status]) -> bool:
    return statuses[0] is not Status.RUNNING


def test_move_to_joints_then_home_arrive_with_jerk_limited_motion() -> None:
    world = torso_world()
    h = Harness(world)
    arm = world.robot.arms["left"]
    goal = np.asarray(arm.home) + np.array([-0.2, -0.2, 0.2, 0.2, 0.0, 0.1, 0.3])  # palm up, clear
    move = MoveToJoints("move", MoveToJointsParams(arm="left", positions_rad=tuple(goal)))
    home = Home("home", HomeParams(arm="left"))
    h.setup(move, home)
    speeds = []
    prev = arm.state().q

    def watch(_: float) -> None:
        nonlocal prev
        q = arm.state().q
        speeds.append(np.abs(q - prev) / 0.01)
        prev = q

    assert h.run([move], 10.0, until=_done, each=watch) == [Status.SUCCESS]
    np.testing.assert_allclose(arm.state().q, goal, atol=0.01)
    assert h.run([home], 10.0, until=_done, each=watch) == [Status.SUCCESS]
    np.testing.assert_allclose(arm.state().q, arm.home, atol=0.01)
    assert np.max(speeds) <= 0.3 * np.max(arm.limits.dq_max) * 1.05  # the velocity scale holds
    world.close()


def test_limit_guard_latches_on_the_servo_step_a_joint_enters_the_margin() -> None:
    world = torso_world()
    h = Harness(world)
    arm = world.robot.arms["left"]
    k = 5  # arm_left_joint_6_b, from 1.59 rad towards its 1.92 rad limit
    goal = np.asarray(arm.home).copy()
    goal[k] = arm.limits.q_max[k] - 0.005
    move = MoveToJoints("move", MoveToJointsParams(arm="left", positions_rad=tuple(goal)))
    guard = LimitGuard("limits", LimitGuardParams(arm="left", joint_margin_rad=0.02))
    h.setup(move, guard)
    seen: list[tuple[float, float]] = []

    class Recorder:
        def observe(self, inp, status) -> None:
            seen.append((inp.stamp_s, float(inp.q[k])))

    def attach(_: float) -> None:
        monitors = arm.controller.monitors if arm.controller is not None else None
        if monitors is not None and not any(isinstance(m, Recorder) for m in monitors._items):
            monitors.attach(Recorder())

    statuses = h.run([move, guard], 6.0, until=lambda s: s[1] is Status.FAILURE, each=attach)
    assert statuses[1] is Status.FAILURE
    trip = guard.latch.trip
    assert trip is not None and trip.guard == "joint_limit" and "arm_left_joint_6_b" in trip.message
    first = next(t for t, q in seen if q > arm.limits.q_max[k] - 0.02)
    assert trip.stamp_s == pytest.approx(first)
    world.close()


def test_move_to_pose_reaches_a_relative_target_on_the_position_robot() -> None:
    world = torso_world()
    h = Harness(world)
    arm = world.robot.arms["both"]
    T0 = arm.frame_pose("left_gripper")
    T_r0 = arm.frame_pose("right_gripper")
    leaf = MoveToPose(
        "reach",
        MoveToPoseParams(
            frame_role="gripper_left",
            relative=True,
            target_xyz_m=(0.05, 0.08, 0.10),
            target_rotvec_rad=(0.0, 0.0, 0.3),
        ),
    )
    h.setup(leaf)
    assert h.run([leaf], 8.0, until=_done) == [Status.SUCCESS], leaf.feedback_message
    T = arm.frame_pose("left_gripper")
    np.testing.assert_allclose(T[:3, 3], T0[:3, 3] + [0.05, 0.08, 0.10], atol=0.003)
    np.testing.assert_allclose(arm.frame_pose("right_gripper")[:3, 3], T_r0[:3, 3], atol=0.003)
    world.close()


def test_move_to_pose_makes_a_human_like_reach_on_the_torque_robot() -> None:
    world = build_world("dual_panda", 1, {"randomize": False})
    h = Harness(world)
    arm = world.robot.arms["left"]
    T0 = arm.frame_pose("left_tip")
    leaf = MoveToPose(
        "reach",
        MoveToPoseParams(
            arm="left",
            frame_role="tip",
            relative=True,
            target_xyz_m=(0.10, -0.05, 0.05),
            planner="human_like",
            duration_s=1.5,
        ),
    )
    h.setup(leaf)
    path = []
    assert h.run(
        [leaf], 5.0, until=_done, each=lambda _: path.append(arm.frame_pose("left_tip")[:3, 3])
    ) == [Status.SUCCESS], leaf.feedback_message
    np.testing.assert_allclose(
        arm.frame_pose("left_tip")[:3, 3], T0[:3, 3] + [0.10, -0.05, 0.05], atol=0.003
    )
    speed = np.linalg.norm(np.diff(np.array(path), axis=0), axis=1) / 0.01
    assert 0.25 < np.argmax(speed) / 150 < 0.7  # a bell-shaped speed profile peaking mid-reach
    world.close()


def test_align_grippers_turns_a_tilted_palm_back_onto_the_line() -> None:
    world = torso_world()
    h = Harness(world)
    arm = world.robot.arms["both"]
    tilt = MoveToPose(
        "tilt",
        MoveToPoseParams(
            frame_role="gripper_left", relative=True, target_rotvec_rad=(0.25, 0.0, 0.2)
        ),
    )
    align = AlignGrippers("align", AlignGrippersParams(tolerance_rad=0.01))
    h.setup(tilt, align)
    assert h.run([tilt], 6.0, until=_done) == [Status.SUCCESS]
    poses = [arm.frame_pose(f) for f in ("left_gripper", "right_gripper")]
    assert palm_misalignment_rad(*poses) > 0.2
    assert h.run([align], 6.0, until=_done) == [Status.SUCCESS], align.feedback_message
    poses = [arm.frame_pose(f) for f in ("left_gripper", "right_gripper")]
    assert palm_misalignment_rad(*poses) < 0.01
    world.close()


def test_a_finished_move_to_pose_reset_by_its_parent_leaves_the_next_leafs_controller() -> None:
    world = torso_world()
    h = Harness(world)
    arm = world.robot.arms["both"]
    reach = MoveToPose(
        "reach",
        MoveToPoseParams(frame_role="gripper_left", relative=True, target_xyz_m=(0.0, 0.0, 0.03)),
    )
    home = Home("home", HomeParams(arm="both"))
    root = py_trees.composites.Sequence("reach_then_home", memory=True, children=[reach, home])
    h.setup(reach, home)
    statuses = h.run([root], 6.0, until=lambda _: home.status is Status.RUNNING)
    assert reach.status is Status.SUCCESS and statuses == [Status.RUNNING], reach.feedback_message
    homing = arm.controller
    assert homing is not None and homing is home._ctl
    reach.stop(Status.INVALID)  # what a composite does to a finished child it re-enters
    assert arm.controller is homing
    assert h.run([root], 10.0, until=_done) == [Status.SUCCESS], home.feedback_message
    np.testing.assert_allclose(arm.state().q, arm.home, atol=0.01)
    world.close()


def test_slip_guard_fails_when_the_box_estimate_slides_2_cm_along_the_gripper() -> None:
    world = torso_world()
    h = Harness(world)
    arm = world.robot.arms["both"]
    T_box = np.eye(4)
    T_box[:3, 3] = arm.frame_pose("left_gripper")[:3, 3] + [0.0, -0.15, 0.0]
    set_key("/box/pose", T_box)
    guard = SlipGuard("slip", SlipGuardParams(box_pose_key="/box/pose"))
    h.setup(guard)
    assert h.run([guard], 0.05) == [Status.RUNNING]
    T_slid = T_box.copy()
    T_slid[2, 3] -= 0.021
    set_key("/box/pose", T_slid)
    assert h.run([guard], 0.02, until=_done) == [Status.FAILURE]
    assert "21.0 mm" in guard.feedback_message and "20.0 mm" in guard.feedback_message
    py_trees.blackboard.Blackboard.clear()
    world.close()
