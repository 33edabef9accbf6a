"""The compiled DLS step equals the numpy and pinocchio path: kinematics, rates, squeeze, status."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from ambidex.servo import ServoInput
from drivers.descriptions.allegro import arm_hand
from skills.control import dls_kernel
from skills.control.dls import SqueezeSetup, TaskSpaceDls
from skills.control.potentials import (
    JointLimitPotential,
    KeepInView,
    KinematicsModel,
    Potential,
    PotentialTerm,
    VirtualWall,
)
from skills.control.squeeze import GeneralizedDamperSqueeze
from skills.kinematics.model import RobotModel

FRAMES = ("left_gripper", "right_gripper")
SENSORS = ("left_ft", "right_ft")


@pytest.fixture(scope="module")
def hand_model() -> RobotModel:
    return arm_hand().robot_model()


@pytest.mark.parametrize("which", ["torso", "arm_hand"])
def test_compiled_kinematics_equal_pinocchio_frame_poses_and_jacobians(
    which: str, torso_model: RobotModel, hand_model: RobotModel
) -> None:
    model = torso_model if which == "torso" else hand_model
    frames = model.frame_names
    tree = model.kinematic_tree(frames)
    assert tree is not None
    nj = len(tree.parents)
    rng = np.random.default_rng(3)
    worst_pose = worst_jacobian = 0.0
    for _ in range(20):
        q = rng.uniform(model.q_min, model.q_max)
        R, p = np.empty((nj, 3, 3)), np.empty((nj, 3))
        dls_kernel.forward_kinematics(
            q, tree.parents, tree.placements, tree.axes, tree.prismatic, tree.q_index, R, p
        )
        poses = np.empty((len(frames), 4, 4))
        dls_kernel.frame_poses_into(R, p, tree.frame_joints, tree.frame_placements, poses)
        J = np.empty((6, model.nv))
        for i, f in enumerate(frames):
            worst_pose = max(worst_pose, np.abs(poses[i] - model.frame_pose(q, f)).max())
            dls_kernel.frame_jacobian_into(
                R, p, tree.axes, tree.prismatic, tree.q_index, tree.moves[i], poses[i, :3, 3], J
            )
            worst_jacobian = max(worst_jacobian, np.abs(J - model.frame_jacobian(q, f)).max())
    assert worst_pose < 1e-13
    assert worst_jacobian < 1e-13


def _torso_dls(
    model: RobotModel, home: np.ndarray, compiled: bool
) -> tuple[TaskSpaceDls, tuple[str, ...]]:
    """A's controller with every potential active part of the time and a squeeze."""
    names = model.joint_names
    poses = [model.frame_pose(home, f) for f in FRAMES]
    mid = 0.5 * (poses[0][:3, 3] + poses[1][:3, 3])
    up = np.array([0.0, 0.0, 1.0])
    potentials: list[Potential] = [
        JointLimitPotential(model.q_min, model.q_max, margin_rad=0.5),
        VirtualWall(FRAMES[0], mid - np.array([0.0, 0.0, 0.01]), up, 0.03, 20.0),
        VirtualWall(FRAMES[1], mid - np.array([0.0, 0.0, 0.01]), up, 0.03, 20.0),
        KeepInView("left_wrist_camera", mid + np.array([0.3, 0.0, 0.0]), 0.2),
        KeepInView("right_wrist_camera", mid, 0.2),
    ]
    ctl = TaskSpaceDls(
        model,
        names,
        FRAMES,
        potentials=potentials,
        squeeze=GeneralizedDamperSqueeze(),
        squeeze_setup=SqueezeSetup(SENSORS, SENSORS),
        compiled=compiled,
    )
    targets = [T.copy() for T in poses]
    targets[0][:3, 3] += [0.05, -0.03, -0.06]  # below the wall, 8 cm: saturated
    targets[1][:3, 3] += [0.0, 0.2, -0.05]
    ctl.set_targets(targets)
    return ctl, names


def _statuses_agree(a: TaskSpaceDls, b: TaskSpaceDls, atol: float) -> None:
    sa, sb = a.status, b.status
    np.testing.assert_allclose(sa.position_error_m, sb.position_error_m, rtol=0, atol=atol)
    np.testing.assert_allclose(
        sa.orientation_error_rad, sb.orientation_error_rad, rtol=0, atol=atol
    )
    np.testing.assert_allclose(sa.frame_poses, sb.frame_poses, rtol=0, atol=atol)
    np.testing.assert_allclose(
        [sa.squeeze_force_n, *sa.palm_forces_n, sa.squeeze_offset_m],
        [sb.squeeze_force_n, *sb.palm_forces_n, sb.squeeze_offset_m],
        rtol=0,
        atol=atol,
    )
    assert sa.missing_sensors == sb.missing_sensors
    np.testing.assert_allclose(a.setpoint_poses(), b.setpoint_poses(), rtol=0, atol=atol)


def test_compiled_step_equals_the_numpy_path_with_a_squeeze_and_every_potential(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    fast, names = _torso_dls(torso_model, torso_home, compiled=True)
    ref, _ = _torso_dls(torso_model, torso_home, compiled=False)
    assert fast.compiled and not ref.compiled
    z = np.zeros(15)
    wrenches = {SENSORS[0]: np.r_[0.0, 8.0, -3.0, 0, 0, 0], SENSORS[1]: np.r_[0, -8.0, -3, 0, 0, 0]}
    q_fast = q_ref = torso_home.copy()
    worst = 0.0
    for k in range(600):
        seen = {} if k % 7 == 0 else wrenches  # sensors missing now and then
        if k == 300:
            for ctl in (fast, ref):
                ctl.hold_setpoints()  # squeeze frozen, targets := set points
        inputs = [ServoInput(k * 0.002, 0.002, names, q, z, z, z, seen) for q in (q_fast, q_ref)]
        q_fast, q_ref = fast.step(inputs[0]), ref.step(inputs[1])
        worst = max(worst, float(np.abs(q_fast - q_ref).max()))
        if k in (0, 1, 299, 599):
            _statuses_agree(fast, ref, 1e-12)
    assert worst < 1e-12
    assert np.abs(q_fast - torso_home).max() > 0.2  # it moved: the comparison is not trivial
    assert fast.squeeze is not None and fast.squeeze.offset_m != 0.0


def test_compiled_rates_of_system_cs_arm_equal_the_numpy_path(hand_model: RobotModel) -> None:
    d = arm_hand()
    names = d.arms["arm"]
    q_full = np.array([d.q_home[n] for n in hand_model.joint_names])
    T0 = hand_model.frame_pose(q_full, "hand_grasp")
    rates = []
    for compiled in (True, False):
        potentials: list[Potential] = [
            JointLimitPotential(hand_model.q_min, hand_model.q_max, margin_rad=0.3),
            VirtualWall(
                "hand_grasp", T0[:3, 3] - np.array([0.0, 0.0, 0.01]), np.array([0.0, 0.0, 1.0])
            ),
        ]
        ctl = TaskSpaceDls(hand_model, names, ("hand_grasp",), potentials=potentials,
                           compiled=compiled)  # fmt: skip
        ctl.set_rest_configuration(q_full)
        target = T0.copy()
        target[:3, 3] += [0.05, -0.03, -0.04]
        ctl.set_targets([target])
        q = q_full[hand_model.joint_index(names)]
        rates.append([ctl.compute_rates(q + 0.01 * i) for i in range(5)])
    np.testing.assert_allclose(rates[0], rates[1], rtol=0, atol=1e-12)
    assert np.abs(rates[1]).max() > 1e-3


class _Bowl:
    """A potential the kernel does not know: pulls joint 0 towards 0.1 rad."""

    gain = 1.0

    def compute(self, q: np.ndarray, model: KinematicsModel) -> PotentialTerm:
        grad = np.zeros_like(q)
        grad[0] = q[0] - 0.1
        return PotentialTerm(0.5 * grad[0] ** 2, grad)


def _bowl_rates(model: RobotModel, home: np.ndarray, potentials: Sequence[Potential]) -> float:
    ctl = TaskSpaceDls(model, model.joint_names, FRAMES, potentials=potentials)
    ctl.set_targets([model.frame_pose(home, f) for f in FRAMES])
    assert not ctl.compiled
    return float(ctl.compute_rates(home)[0])


def test_a_potential_of_another_type_runs_on_the_numpy_path(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    rate = _bowl_rates(torso_model, torso_home, [_Bowl()])
    assert rate == pytest.approx(-(torso_home[0] - 0.1), abs=1e-9)  # only the bowl acts at rest


def test_coinciding_sensors_raise_a_skill_error_on_the_compiled_path(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    from ambidex.errors import SkillError

    ctl = TaskSpaceDls(
        torso_model,
        torso_model.joint_names,
        FRAMES,
        squeeze=GeneralizedDamperSqueeze(),
        squeeze_setup=SqueezeSetup(("left_ft", "left_ft"), SENSORS),
    )
    ctl.set_targets([torso_model.frame_pose(torso_home, f) for f in FRAMES])
    with pytest.raises(SkillError, match="coincide"):
        ctl.compute_rates(torso_home)


def test_a_one_arm_group_sees_the_rest_configuration_set_after_it_was_built(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    names = torso_model.joint_names[1:8]  # the left arm; the torso joint is at rest
    rest = torso_home.copy()
    rest[0] = 0.4  # the torso turned: the left gripper's pose depends on it
    rates = []
    for compiled in (True, False):
        ctl = TaskSpaceDls(torso_model, names, FRAMES[:1], compiled=compiled)
        ctl.set_rest_configuration(rest)
        target = torso_model.frame_pose(rest, FRAMES[0])
        target[:3, 3] += [0.02, 0.0, 0.0]
        ctl.set_targets([target])
        rates.append(ctl.compute_rates(rest[1:8]))
        np.testing.assert_allclose(ctl.status.position_error_m, [0.02], atol=1e-12)
    np.testing.assert_allclose(rates[0], rates[1], rtol=0, atol=1e-12)
