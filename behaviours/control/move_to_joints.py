"""``move_to_joints`` and ``home`` leaves: jerk-limited joint motion (ruckig) to a configuration."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from ambidex.servo import CommandMode
from behaviours.control.common import ArmLeaf
from behaviours.registry import register_leaf
from skills.planning.jerk_limited import JerkLimits, JointTrajectoryController


class _JointMotionParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group to move")
    velocity_scale: float = Field(
        0.3, gt=0, le=1, description="fraction of each joint's velocity limit [1]"
    )
    max_acceleration_rad_s2: float = Field(1.5, gt=0, description="acceleration limit [rad/s^2]")
    max_jerk_rad_s3: float = Field(15.0, gt=0, description="jerk limit [rad/s^3]")
    tolerance_rad: float = Field(
        0.01, gt=0, description="succeed when every joint is this close to the goal [rad]"
    )
    timeout_s: float = Field(30.0, gt=0, description="fail when not there after this long [s]")


class MoveToJointsParams(_JointMotionParams):
    """Parameters of ``move_to_joints``."""

    positions_rad: tuple[float, ...] = Field(
        ..., min_length=1, description="goal joint positions in the arm's joint order [rad]"
    )


class HomeParams(_JointMotionParams):
    """Parameters of ``home``."""


class _JointMotion(ArmLeaf):
    """Shared lifecycle: install a jerk-limited joint trajectory, watch it, hold at the end."""

    params: _JointMotionParams

    def goal(self) -> np.ndarray:
        raise NotImplementedError

    def initialise(self) -> None:
        """Install a ruckig joint trajectory from the measured state to the goal."""
        p = self.params
        arm = self.arm
        self._goal = np.asarray(self.goal(), dtype=float)
        n = len(arm.joint_names)
        if self._goal.shape != (n,):
            raise BehaviourError(
                f"{self.name}: goal has {self._goal.shape[0]} values, "
                f"arm '{arm.name}' has {n} joints"
            )
        lim = arm.limits
        self._goal = np.clip(self._goal, lim.q_min, lim.q_max)
        limits = JerkLimits(
            p.velocity_scale * np.asarray(lim.dq_max, dtype=float),
            np.full(n, p.max_acceleration_rad_s2),
            np.full(n, p.max_jerk_rad_s3),
        )
        self._ctl = JointTrajectoryController(self._goal, limits, CommandMode.POSITION)
        self.install(self._ctl)
        self.start_clock()

    def update(self) -> Status:
        """Succeed when the reference has arrived and the measured joints are within tolerance."""
        q = self.arm.state().q
        err = float(np.max(np.abs(q - self._goal)))
        if self._ctl.finished and err <= self.params.tolerance_rad:
            self.feedback_message = f"at goal (max joint error {err:.4f} rad)"
            return Status.SUCCESS
        if self.elapsed_s() > self.params.timeout_s:
            self.feedback_message = (
                f"timeout after {self.params.timeout_s:.1f} s: max joint error {err:.4f} rad"
            )
            return Status.FAILURE
        self.feedback_message = f"moving, max joint error {err:.3f} rad"
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """Hold the measured position."""
        if self._arm is not None and new_status is not Status.SUCCESS:
            self._arm.hold()


@register_leaf("move_to_joints", MoveToJointsParams, category="control")
class MoveToJoints(_JointMotion):
    """Move a joint group to a configuration along a jerk-limited (ruckig) trajectory."""

    params: MoveToJointsParams

    def goal(self) -> np.ndarray:
        return np.array(self.params.positions_rad)


@register_leaf("home", HomeParams, category="control")
class Home(_JointMotion):
    """Move a joint group to the robot file's home configuration (ruckig, jerk-limited)."""

    def goal(self) -> np.ndarray:
        return np.asarray(self.arm.home)
