"""``move_to_joints`` and ``home`` leaves: jerk-limited joint motion (ruckig) to a configuration.

Both open a ``joint_trajectory`` session (:mod:`skills.control.kinds.joint_trajectory`) on the
arm in ``initialise`` and send the goal (clipped to the arm's limits); ``update`` reads the
session's snapshot and succeeds when the trajectory has finished and every measured joint is
within ``tolerance_rad`` of the goal. The session stays on the arm after success (it holds the
goal until another leaf opens one on these joints); a failure or a halt freezes it where it is.
A goal of the wrong size is a wiring error at ``setup``.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError, SessionError
from ambidex.session import ControllerHandle, ControllerSpec, Freeze, SetJointGoal
from behaviours.context import LeafContext
from behaviours.control.context_leaf import ContextLeaf, session_problem
from behaviours.registry import register_leaf
from drivers.interfaces import Arm
from skills.planning.jerk_limited import JointMotionLimits


class _JointMotionParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group to move")
    limits: JointMotionLimits = Field(
        default=JointMotionLimits(),
        description="velocity scale, acceleration and jerk limits of the motion",
    )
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


class _JointMotion(ContextLeaf):
    """Shared lifecycle: open a joint-trajectory session, send the goal, watch the snapshot."""

    params: _JointMotionParams

    def __init__(self, name: str, params: _JointMotionParams) -> None:
        super().__init__(name, params)
        self._arm: Arm | None = None
        self._session: ControllerHandle | None = None
        self._goal = np.zeros(0)

    def goal(self) -> np.ndarray:
        """The goal configuration [rad] in the arm's joint order (override)."""
        raise NotImplementedError

    @property
    def arm(self) -> Arm:
        if self._arm is None:
            raise BehaviourError(f"{self.name}: ticked before setup()", node=self.name)
        return self._arm

    def take_drivers(self, ctx: LeafContext) -> None:
        """Take the arm and check the goal's size against its joints.

        Raises:
            BehaviourError: the goal has another number of values than the arm has joints.
        """
        self._arm = ctx.arm(self.params.arm, self.name)
        n, m = len(self._arm.joint_names), np.size(self.goal())
        if m != n:
            raise BehaviourError(
                f"{self.name}: goal has {m} values, arm '{self._arm.name}' has {n} joints "
                f"{list(self._arm.joint_names)}",
                node=self.name,
                arm=self._arm.name,
            )

    def initialise(self) -> None:
        """Open the session and send the goal (clipped to the arm's position limits)."""
        lim = self.arm.limits
        self._goal = np.clip(np.asarray(self.goal(), dtype=float), lim.q_min, lim.q_max)
        self._session = self.open_session(
            self.arm, ControllerSpec("joint_trajectory", self.params.limits)
        )
        if self._session is not None and not self.send(self._session, SetJointGoal(self._goal)):
            self._session = None
        self.start_clock()

    def update(self) -> Status:
        """SUCCESS at the goal, FAILURE on a session problem or the timeout, else RUNNING."""
        if self._session is None:
            return Status.FAILURE  # the refusal is in feedback_message
        status = self._session.status()
        problem = session_problem(status)
        if problem is not None:
            self.feedback_message = problem
            return Status.FAILURE
        err = status.joint_error_rad
        if status.finished and err <= self.params.tolerance_rad:
            self.feedback_message = f"at goal (max joint error {err:.4f} rad)"
            return Status.SUCCESS
        if self.elapsed_s() > self.params.timeout_s:
            text = "no servo step yet" if math.isnan(err) else f"max joint error {err:.4f} rad"
            self.feedback_message = f"timeout after {self.params.timeout_s:.1f} s: {text}"
            return Status.FAILURE
        if math.isnan(err):
            self.feedback_message = "moving, no servo step yet"
        else:
            self.feedback_later("moving, max joint error {:.4f} rad", err)
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """Not at the goal (failure, halt): freeze the trajectory where it is.

        A session that no longer runs (replaced, failed) refuses: its joints hold already.
        """
        if self._session is None or new_status is Status.SUCCESS:
            return
        with contextlib.suppress(SessionError):
            self._session.send(Freeze())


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
