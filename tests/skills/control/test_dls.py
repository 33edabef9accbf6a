"""Task-space DLS: analytic Jacobian, saturation, convergence with potentials, held object."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.servo import ServoInput
from skills.control.dls import (
    DlsParams,
    TaskSpaceDls,
    analytic_jacobian,
    dls_rates,
    pose_error,
    saturate_norm,
)
from skills.control.grasp import grasp_matrix, gripper_errors_from_object
from skills.control.orientation import matrix_from_rotation_vector, orientation_error
from skills.control.potentials import JointLimitPotential, VirtualWall
from skills.kinematics.model import RobotModel

FRAMES = ("left_gripper", "right_gripper")


def _inp(names: tuple[str, ...], q: np.ndarray, t: float, dt: float = 0.002) -> ServoInput:
    z = np.zeros_like(q)
    return ServoInput(t, dt, names, q.copy(), z, z, z)


def _task_errors(model: RobotModel, q: np.ndarray, targets: list[np.ndarray]) -> np.ndarray:
    out = []
    for f, T_d in zip(FRAMES, targets, strict=True):
        e, _ = pose_error(model.frame_pose(q, f), T_d, 1e9)
        out.append(e)
    return np.concatenate(out)


def test_analytic_jacobian_of_the_stacked_task_matches_finite_differences(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    q = torso_home + np.linspace(-0.1, 0.1, 15)
    targets = []
    for f, r in zip(FRAMES, ([0.3, -0.2, 0.4], [-0.5, 0.1, 0.2]), strict=True):
        T = torso_model.frame_pose(torso_home, f)
        T[:3, :3] = matrix_from_rotation_vector(np.array(r)) @ T[:3, :3]
        targets.append(T)
    J = torso_model.stacked_jacobian(q, FRAMES)
    J_reps = [
        pose_error(torso_model.frame_pose(q, f), T, 1e9)[1]
        for f, T in zip(FRAMES, targets, strict=True)
    ]
    Ja = analytic_jacobian(J, J_reps)
    h = 1e-6
    fd = np.zeros_like(Ja)
    for i in range(15):
        d = np.zeros(15)
        d[i] = h
        fd[:, i] = (
            _task_errors(torso_model, q + d, targets) - _task_errors(torso_model, q - d, targets)
        ) / (2 * h)
    np.testing.assert_allclose(Ja, fd, atol=1e-6)
    assert np.all(np.abs(J[[0, 1, 6, 7], 0]) > 1e-3)  # the torso column drives both grippers


def test_position_error_is_saturated_to_the_maximum_norm() -> None:
    v = np.array([0.3, 0.4, 0.0])
    np.testing.assert_allclose(saturate_norm(v, 0.05), [0.03, 0.04, 0.0])
    np.testing.assert_allclose(saturate_norm(0.01 * v, 0.05), 0.01 * v)
    T_d = np.eye(4)
    T = np.eye(4)
    T[:3, 3] = [1.0, 0.0, 0.0]
    e, _ = pose_error(T, T_d, 0.05)
    np.testing.assert_allclose(e[:3], [0.05, 0.0, 0.0])


def test_dls_rates_reduce_the_error_to_first_order() -> None:
    rng = np.random.default_rng(1)
    J = rng.normal(size=(12, 15))
    e = rng.normal(size=12)
    dq = dls_rates(J, e, np.ones(12), 1e-8)
    np.testing.assert_allclose(J @ dq, -e, atol=1e-6)
    damped = dls_rates(J, e, np.ones(12), 1.0)
    assert np.linalg.norm(damped) < np.linalg.norm(dq)  # damping trades accuracy for speed


def test_converges_from_a_large_error_without_leaving_limits_or_the_wall(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    names = torso_model.joint_names
    T_l = torso_model.frame_pose(torso_home, "left_gripper")
    T_r = torso_model.frame_pose(torso_home, "right_gripper")
    targets = []
    for T, dp, rv in (
        (T_l, [-0.1, -0.1, 0.15], [0.5, 0.3, 0.0]),  # 0.21 m and 33 degrees away
        (T_r, [0.05, 0.1, -0.15], [-0.4, 0.0, 0.6]),  # 0.19 m and 41 degrees away
    ):
        Td = T.copy()
        Td[:3, 3] += dp
        Td[:3, :3] = matrix_from_rotation_vector(np.array(rv)) @ T[:3, :3]
        targets.append(Td)
    wall_x = 0.58  # in front of both start and target positions
    walls = [VirtualWall(f, [wall_x, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.03, 20.0) for f in FRAMES]
    limits = JointLimitPotential(torso_model.q_min, torso_model.q_max, 0.1, 10.0)
    ctl = TaskSpaceDls(torso_model, names, FRAMES, DlsParams(), potentials=[limits, *walls])
    ctl.set_targets(targets)
    q = torso_home.copy()
    dt = 0.002
    max_x = -np.inf
    for k in range(int(4.0 / dt)):
        q = ctl.step(_inp(names, q, k * dt, dt))
        assert np.all(q >= torso_model.q_min) and np.all(q <= torso_model.q_max)
        max_x = max(max_x, *(torso_model.frame_pose(q, f)[0, 3] for f in FRAMES))
    assert max(ctl.status.position_error_m) < 2e-3
    assert max(ctl.status.orientation_error_rad) < np.deg2rad(0.5)
    assert max_x < wall_x


def test_held_object_errors_are_the_object_error_through_the_grasp_matrix(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    names = torso_model.joint_names
    poses = [torso_model.frame_pose(torso_home, f) for f in FRAMES]
    T_box = np.eye(4)
    T_box[:3, 3] = 0.5 * (poses[0][:3, 3] + poses[1][:3, 3])
    ctl = TaskSpaceDls(torso_model, names, FRAMES)
    ctl.hold_object(T_box, poses)
    xi = np.array([0.002, -0.001, 0.003, 0.004, -0.002, 0.003])  # small object displacement
    T_d = T_box.copy()
    T_d[:3, 3] += xi[:3]
    T_d[:3, :3] = matrix_from_rotation_vector(xi[3:]) @ T_box[:3, :3]
    ctl.set_object_target(T_d)
    G = grasp_matrix(T_box[:3, 3], [T[:3, 3] for T in poses])
    expected = gripper_errors_from_object(G, xi)  # G^T xi: the grippers' displacements
    for i, (T, T_t) in enumerate(zip(poses, ctl.targets(), strict=True)):
        np.testing.assert_allclose(T_t[:3, 3] - T[:3, 3], expected[6 * i : 6 * i + 3], atol=2e-5)
        eps, _ = orientation_error(T_t[:3, :3], T[:3, :3])
        np.testing.assert_allclose(2 * eps, expected[6 * i + 3 : 6 * i + 6], atol=2e-5)
    q = torso_home.copy()
    for k in range(1500):
        q = ctl.step(_inp(names, q, k * 0.002))
    np.testing.assert_allclose(torso_model.frame_pose(q, FRAMES[0]), ctl.targets()[0], atol=1e-4)


def test_a_virtual_wall_stops_a_gripper_whose_target_lies_beyond_it(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    names = torso_model.joint_names
    targets = [torso_model.frame_pose(torso_home, f) for f in FRAMES]
    targets[0][0, 3] += 0.15  # left target 15 cm forward, through the wall at +5 cm
    wall_x = targets[1][0, 3] + 0.05
    wall = VirtualWall(FRAMES[0], [wall_x, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.02, 50.0)
    ctl = TaskSpaceDls(torso_model, names, FRAMES, potentials=[wall])
    ctl.set_targets(targets)
    q = torso_home.copy()
    for k in range(1500):
        q = ctl.step(_inp(names, q, k * 0.002))
    x = torso_model.frame_pose(q, FRAMES[0])[0, 3]
    assert wall_x - 0.02 < x < wall_x


def test_rates_equal_the_reference_composition_of_pose_error_and_dls_rates(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    params = DlsParams(max_position_error_m=0.02)
    ctl = TaskSpaceDls(torso_model, torso_model.joint_names, FRAMES, params)
    targets = []
    for f, (dp, r) in zip(
        FRAMES,
        (([0.05, -0.03, 0.02], [0.2, 0.0, -0.1]), ([0.0, 0.01, 0.0], [0.0, 0.3, 0.0])),
        strict=True,
    ):
        T = torso_model.frame_pose(torso_home, f)
        T[:3, 3] += dp
        T[:3, :3] = matrix_from_rotation_vector(np.array(r)) @ T[:3, :3]
        targets.append(T)
    ctl.set_targets(targets)
    q = torso_home + np.linspace(-0.05, 0.05, 15)
    dq = ctl.compute_rates(q)
    errors = [
        pose_error(torso_model.frame_pose(q, f), T, 0.02)
        for f, T in zip(FRAMES, targets, strict=True)
    ]
    e = np.concatenate([err for err, _ in errors])
    Ja = analytic_jacobian(torso_model.stacked_jacobian(q, FRAMES), [Jr for _, Jr in errors])
    K = np.full(12, 2.0)
    expected = np.clip(dls_rates(Ja, e, K, params.damping), -0.5, 0.5)
    np.testing.assert_allclose(dq, expected, atol=1e-12)
    for f, T, d, a in zip(
        FRAMES, targets, ctl.status.position_error_m, ctl.status.orientation_error_rad, strict=True
    ):
        T_now = torso_model.frame_pose(q, f)
        assert d == pytest.approx(np.linalg.norm(T_now[:3, 3] - T[:3, 3]), abs=1e-12)
        eps, _ = orientation_error(T_now[:3, :3], T[:3, :3])
        assert a == pytest.approx(2.0 * np.arcsin(min(1.0, np.linalg.norm(eps))), abs=1e-12)
