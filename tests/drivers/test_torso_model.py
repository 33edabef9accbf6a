"""The torso description in pinocchio: the paper's 12 x 15 Jacobian, and FK equal to the scene."""

from __future__ import annotations

import mujoco
import numpy as np

from drivers.descriptions.torso_dual_arm import torso_dual_arm
from drivers.scenes import build_world


def test_stacked_gripper_jacobian_is_12_by_15_with_the_torso_in_both_blocks() -> None:
    d = torso_dual_arm()
    model = d.robot_model()
    q = np.array([d.q_home[j] for j in model.joint_names])
    J = model.stacked_jacobian(q, ["left_gripper", "right_gripper"])
    assert J.shape == (12, 15)
    torso = model.joint_index(["torso_joint_b1"])[0]
    assert np.linalg.norm(J[:6, torso]) > 0.1 and np.linalg.norm(J[6:, torso]) > 0.1
    left = model.joint_index(d.arms["left"])
    right = model.joint_index(d.arms["right"])
    assert np.all(J[6:, left] == 0) and np.all(J[:6, right] == 0)


def test_home_puts_the_grippers_face_to_face_0_7_m_apart() -> None:
    d = torso_dual_arm()
    model = d.robot_model()
    q = np.array([d.q_home[j] for j in model.joint_names])
    T_l, T_r = model.frame_poses(q, ["left_gripper", "right_gripper"])
    np.testing.assert_allclose(T_l[:3, 3], [0.5, 0.35, 1.0], atol=1e-3)
    np.testing.assert_allclose(T_r[:3, 3], [0.5, -0.35, 1.0], atol=1e-3)
    assert T_l[:3, 2] @ T_r[:3, 2] < -0.999  # approach axes opposed


def test_frame_poses_of_the_arms_equal_the_scene_sites_while_moving() -> None:
    with build_world("torso_dual_arm", seed=0, options={"dead_time_s": 0.0}) as world:
        world.robot.arms["both"].command_velocity(np.r_[0.1, np.full(7, 0.05), np.full(7, -0.05)])
        world.advance(0.3)
        mujoco.mj_kinematics(world.model, world.data)
        for frame in world.description.frame_names:
            T = world.robot.arms["both"].frame_pose(frame)
            site = world.data.site(frame)
            np.testing.assert_allclose(T[:3, 3], site.xpos, atol=1e-9)
            np.testing.assert_allclose(T[:3, :3], site.xmat.reshape(3, 3), atol=1e-9)
