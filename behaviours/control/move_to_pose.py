"""``move_to_pose`` leaf: move one frame of an arm to a pose, jerk-limited or human-like.

The target comes from a blackboard key (4x4, read once in ``initialise``) or from parameters,
absolute or relative to the frame's current pose (world axes). The path is a ruckig
jerk-limited Cartesian trajectory or the human-like fPCA reach (eq. 11). On a position-controlled
arm the task-space DLS tracks it (the arm's other grippers hold their poses); on a
torque-controlled arm the hybrid force/impedance controller tracks it with the force loop off
(pure impedance, as for system B's reach before contact).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import Field

from ambidex.errors import BehaviourError
from ambidex.servo import CommandMode
from behaviours.context import LeafContext
from behaviours.control.common import ArmLeaf, DlsLeafParams, make_dls, pose_from_value
from behaviours.registry import bb_read, register_leaf
from skills.control.hybrid import HybridForceImpedance, HybridParams
from skills.control.orientation import matrix_from_rotation_vector, pose_distance
from skills.control.tracking import PlannedTargets, SmoothedTargets
from skills.planning.human_like import HumanLikePlanner


class MoveToPoseParams(DlsLeafParams):
    """Parameters of ``move_to_pose``."""

    frame_role: str = Field(
        "gripper",
        min_length=1,
        description="role of the frame to move: 'gripper' or 'tip', suffixed on a group spanning "
        "two arms (torso_dual_arm's 'both' has gripper_left, gripper_right) [-]",
    )
    target_key: str = bb_read("", "target pose of the frame (4x4) [m]; '' = the fixed target")
    target_xyz_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="fixed target position (or offset when relative) [m]"
    )
    target_rotvec_rad: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="fixed target orientation (or turn when relative) [rad]"
    )
    relative: bool = Field(False, description="the fixed target is relative to the current pose")
    planner: Literal["ruckig", "human_like"] = Field(
        "ruckig", description="jerk-limited (ruckig) or human-like fPCA path"
    )
    duration_s: float = Field(2.0, gt=0, description="duration of a human-like reach [s]")
    max_speed_m_s: float = Field(0.2, gt=0, le=2, description="ruckig velocity limit [m/s]")
    max_acceleration_m_s2: float = Field(0.5, gt=0, description="ruckig acceleration [m/s^2]")
    max_jerk_m_s3: float = Field(5.0, gt=0, description="ruckig jerk limit [m/s^3]")
    max_angular_speed_rad_s: float = Field(0.6, gt=0, description="ruckig [rad/s]")
    position_tolerance_m: float = Field(0.003, gt=0, description="success radius [m]")
    orientation_tolerance_rad: float = Field(0.03, gt=0, description="success angle [rad]")
    tip_offset_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="torque arms: point of interest in the frame's axes [m]"
    )
    translational_stiffness_n_m: float = Field(600.0, gt=0, description="torque arms: k_t [N/m]")
    rotational_stiffness_nm_rad: float = Field(20.0, gt=0, description="torque arms: k_r")
    gravity_compensation: bool = Field(
        False, description="torque arms: add g(q) (False where the drive compensates gravity)"
    )


@register_leaf("move_to_pose", MoveToPoseParams, category="control")
class MoveToPose(ArmLeaf):
    """Move a frame of an arm to a pose along a jerk-limited or human-like path."""

    params: MoveToPoseParams

    def __init__(self, name: str, params: MoveToPoseParams) -> None:
        super().__init__(name, params)
        self._bb = self.attach_blackboard_client(name=name)
        if params.target_key:
            self._bb.register_key(params.target_key, access=py_trees.common.Access.READ)

    def take_drivers(self, ctx: LeafContext) -> None:
        """Take the arm and check it has a ``frame_role`` frame (a setup error otherwise)."""
        super().take_drivers(ctx)
        p, arm = self.params, self.arm
        if p.frame_role not in arm.frames:
            raise BehaviourError(
                f"{self.name}: arm '{arm.name}' has no '{p.frame_role}' frame; "
                f"frames are {dict(arm.frames)}"
            )

    def _goal(self, T_now: np.ndarray) -> np.ndarray:
        p = self.params
        if p.target_key:
            if not self._bb.exists(p.target_key):
                raise BehaviourError(f"{self.name}: no target pose on '{p.target_key}'")
            return pose_from_value(self._bb.get(p.target_key), self.name, p.target_key)
        R = matrix_from_rotation_vector(np.array(p.target_rotvec_rad))
        T = np.eye(4)
        if p.relative:
            T[:3, :3] = R @ T_now[:3, :3]
            T[:3, 3] = T_now[:3, 3] + np.array(p.target_xyz_m)
        else:
            T[:3, :3], T[:3, 3] = R, p.target_xyz_m
        return T

    def initialise(self) -> None:
        """Plan from the current pose and install the tracking controller."""
        p, arm = self.params, self.arm
        frame = arm.frames[p.frame_role]
        if arm.mode is CommandMode.TORQUE:
            ctl = HybridForceImpedance(
                self.world.robot.model.reduced(arm.joint_names),
                arm.joint_names,
                frame,
                HybridParams(
                    translational_stiffness_n_m=p.translational_stiffness_n_m,
                    rotational_stiffness_nm_rad=p.rotational_stiffness_nm_rad,
                    gravity_compensation=p.gravity_compensation,
                    tip_offset_m=p.tip_offset_m,
                ),
            )
            ctl.set_force(0.0, enabled=False)
            starts = [ctl.point_pose(arm.state().q)]
            index = 0

            def setter(Ts: Sequence[np.ndarray]) -> None:
                ctl.set_target(Ts[0])

            def current() -> np.ndarray:
                return ctl.point_pose(arm.state().q)
        else:
            dls = make_dls(self.world, arm, p, self.name)
            frames = dls.frames
            if frame not in frames:
                raise BehaviourError(f"{self.name}: '{frame}' is not a gripper of '{arm.name}'")
            index = frames.index(frame)
            starts = [arm.frame_pose(f) for f in frames]
            dls.set_targets(starts)

            def dls_setter(Ts: Sequence[np.ndarray]) -> None:
                targets = dls.targets()
                targets[index] = Ts[0]
                dls.set_targets(targets)

            setter = dls_setter  # type: ignore[assignment]

            def current() -> np.ndarray:
                return arm.frame_pose(frame)

            ctl = dls  # type: ignore[assignment]
        self._current = current
        self._goal_T = self._goal(starts[index])
        if p.planner == "human_like":
            plan = HumanLikePlanner().plan(starts[index], self._goal_T, p.duration_s)
            self._tracker: SmoothedTargets | PlannedTargets = PlannedTargets(
                ctl, setter, [plan.pose_at], p.duration_s
            )
        else:
            sm = SmoothedTargets(
                ctl,
                setter,
                [starts[index]],
                linear=(p.max_speed_m_s, p.max_acceleration_m_s2, p.max_jerk_m_s3),
                angular=(p.max_angular_speed_rad_s, 3 * p.max_angular_speed_rad_s, 30.0),
            )
            sm.set_goals([self._goal_T])
            self._tracker = sm
        self.install(self._tracker)
        self.start_clock()

    def update(self) -> Status:
        """Succeed when the path has ended and the measured frame is within tolerance."""
        p = self.params
        e = pose_distance(self._current(), self._goal_T)
        arrived = (
            self._tracker.finished
            and e.position_m <= p.position_tolerance_m
            and e.angle_rad <= p.orientation_tolerance_rad
        )
        return self.arrival(
            arrived, e, p.timeout_s, at="at pose", timeout="timeout", moving="moving"
        )

    def halt(self, new_status: Status) -> None:
        """Keep the tracking controller at its target on success, else hold the arm (a reset
        after the leaf finished commands nothing: a later leaf may drive the arm now)."""
        if self._arm is not None and new_status is not Status.SUCCESS:
            self._arm.hold()
