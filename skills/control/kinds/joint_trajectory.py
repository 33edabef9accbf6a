"""The ``joint_trajectory`` controller kind: jerk-limited (ruckig) joint motion to a goal.

A session of this kind drives a joint group in POSITION mode along an online jerk-limited
trajectory (:class:`skills.planning.jerk_limited.JointTrajectoryController`) with the limits of
:class:`~skills.planning.jerk_limited.JointMotionLimits` applied to the group's own velocity
limits. Commands:

- ``SetJointGoal(q)``: move to ``q`` [rad] (clipped to the group's position limits); sent while
  moving, the motion re-targets smoothly from the current reference.
- ``Freeze()``: stop where the reference is now (it stays there: the joints hold that position).
- ``Resume()``: continue from the measured joints to the last goal.

Before the first goal the session holds the joints where the first servo step found them. Its
snapshot reports ``joint_error_rad`` (max |q_goal - q| of the measured joints, NaN before the
first step), ``finished`` (the reference reached the goal at rest and was not frozen) and the
arm's task frames (its ``gripper`` frames, else its ``tip`` frames) at the measured joints in
``frame_poses``, so a workspace monitor stays observable while an arm homes. The poses are
computed when a snapshot is built (the servo manager builds it only when someone reads it), not
in ``step``.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from ambidex.errors import SkillError
from ambidex.servo import CommandMode, ServoInput, SessionContext
from ambidex.session import (
    Freeze,
    Lifecycle,
    Resume,
    ServoStatus,
    SessionCommand,
    SessionState,
    SetJointGoal,
)
from skills.control.kinds import register_kind
from skills.planning.jerk_limited import JerkLimits, JointMotionLimits, JointTrajectoryController

KIND = "joint_trajectory"

TASK_FRAME_ROLES = ("gripper", "tip")
"""Frame roles reported as task frames, the first role the arm has (``role`` or
``role_left`` / ``role_right``)."""


def task_frames(frames: Mapping[str, str]) -> tuple[str, ...]:
    """The arm's task frames by role (see :data:`TASK_FRAME_ROLES`); () when it has none."""
    for role in TASK_FRAME_ROLES:
        if f"{role}_left" in frames and f"{role}_right" in frames:
            return (frames[f"{role}_left"], frames[f"{role}_right"])
        if role in frames:
            return (frames[role],)
    return ()


class TaskFramePoses:
    """Task-frame poses of a joint group at its measured joints, the rest of the robot held at
    the configuration the session opened with.

    Args:
        model: the whole robot's ``RobotModel``.
        q_full: the whole robot's configuration [rad], in the model's joint order.
        joint_names: the group's joints.
        frames: the task frames to report.
    """

    def __init__(
        self, model: Any, q_full: np.ndarray, joint_names: tuple[str, ...], frames: tuple[str, ...]
    ) -> None:
        self._model = model
        self._q = np.array(q_full, dtype=float)
        self._index = model.joint_index(joint_names)
        self._frames = frames

    def poses(self, q: np.ndarray) -> tuple[np.ndarray, ...]:
        """``T_world_frame`` (4x4, read-only) of every task frame at the group's ``q`` [m]."""
        self._q[self._index] = q
        out = tuple(self._model.frame_poses(self._q, self._frames))
        for T in out:
            T.setflags(write=False)
        return out


class JointTrajectorySession:
    """One ``joint_trajectory`` session on a joint group (driver side; see the module docstring).

    Args:
        joint_names: the group's joints, in the order of ``ServoInput.q``.
        limits: per-joint velocity, acceleration and jerk limits.
        q_min: lower position limits [rad], shape (n,).
        q_max: upper position limits [rad], shape (n,).
        kinematics: the task frames' poses for the snapshot (None: no frames reported).
    """

    def __init__(
        self,
        joint_names: tuple[str, ...],
        limits: JerkLimits,
        q_min: np.ndarray,
        q_max: np.ndarray,
        kinematics: TaskFramePoses | None = None,
    ) -> None:
        n = len(joint_names)
        if limits.dofs != n:
            raise SkillError(f"{KIND}: limits for {limits.dofs} joints, the group has {n}")
        self._names = joint_names
        self._limits = limits
        self._q_min = np.asarray(q_min, dtype=float).copy()
        self._q_max = np.asarray(q_max, dtype=float).copy()
        self._goal: np.ndarray | None = None
        self._ctl: JointTrajectoryController | None = None
        self._frozen_q: np.ndarray | None = None
        self._q = np.full(n, math.nan)
        self._stamp_s = math.nan
        self._kinematics = kinematics
        self._ahead: deque[tuple[np.ndarray, bool]] = deque()
        """The next steps' references done ahead (:meth:`batch_positions`): position [rad] and
        whether the trajectory had finished after it; each later step takes one, in order."""
        self._finished_at_step = False
        """Whether the trajectory had finished after the latest step (read while steps done
        ahead are not yet taken: the controller is ahead of the steps then)."""
        self._position_at_step: np.ndarray | None = None
        """The reference position of the latest step (None before the first)."""
        self._input: ServoInput | None = None
        """The latest step's input (a started position trajectory no longer reads it)."""

    @property
    def mode(self) -> CommandMode:
        """Joint positions [rad]."""
        return CommandMode.POSITION

    def step(self, inp: ServoInput) -> np.ndarray:
        """The reference position of this servo period [rad], shape (n,)."""
        q = np.asarray(inp.q, dtype=float)
        self._q = q.copy()
        self._stamp_s = float(inp.stamp_s)
        if self._frozen_q is not None:
            return self._frozen_q.copy()
        if self._ahead:
            position, self._finished_at_step = self._ahead.popleft()
            self._position_at_step = position
            return position.copy()
        if self._ctl is None:
            if self._goal is None:
                self._goal = q.copy()
            self._ctl = JointTrajectoryController(self._goal, self._limits, CommandMode.POSITION)
        self._input = inp
        position = self._position_at_step = self._ctl.step(inp)
        self._finished_at_step = self._ctl.finished
        return position

    def batch_positions(self, periods: int) -> np.ndarray | None:
        """The commands [rad] of the next ``periods`` steps, shape (periods, n), or None where
        a step is not its table's row (before the first step; not finite).

        A started position trajectory does not read the measurement, so its steps are done
        ahead here, as a batch of servo periods runs them (``drivers.mujoco.servo_batch``):
        those done before come first; each later :meth:`step` takes one, in order, and
        :meth:`commit_batch` takes a batch's. A frozen session commands its frozen position.
        """
        if self._frozen_q is not None:
            return np.tile(self._frozen_q, (periods, 1))
        ctl, inp = self._ctl, self._input
        if ctl is None or inp is None:
            return None
        ahead = self._ahead
        while len(ahead) < periods:
            position = ctl.step(inp)  # ruckig's next period; the input is not read again
            ahead.append((position, ctl.finished))
        table = np.array([position for position, _ in itertools.islice(ahead, periods)])
        if not np.isfinite(table).all():
            return None  # the Python steps (queued ones first) fail the session
        return table

    def commit_batch(self, inp: ServoInput, periods: int) -> None:
        """Take ``periods`` (>= 1) steps a batch ran, the last of them on ``inp``: what as many
        :meth:`step` calls would have left."""
        self._q = np.array(inp.q, dtype=float)
        self._stamp_s = float(inp.stamp_s)
        if self._frozen_q is not None:
            return
        for _ in range(periods):
            self._position_at_step, self._finished_at_step = self._ahead.popleft()

    def _finished(self) -> bool:
        """Whether the trajectory had reached its goal at rest after the latest step."""
        if self._ctl is None:
            return False
        return self._finished_at_step if self._ahead else self._ctl.finished

    def apply(self, command: SessionCommand) -> None:
        """Take ``SetJointGoal``, ``Freeze`` or ``Resume``.

        Raises:
            SkillError: another command, or a goal of the wrong size or not finite.
        """
        if self._ahead and not isinstance(command, Freeze):
            raise SkillError(
                f"{KIND}: {len(self._ahead)} steps done ahead are not taken yet; command "
                "between servo batches (a driver bug)"
            )
        if isinstance(command, SetJointGoal):
            self._set_goal(command.q)
        elif isinstance(command, Freeze):
            self.freeze()
        elif isinstance(command, Resume):
            if self._frozen_q is not None:
                self._frozen_q = None
                self._ctl = None  # restart from the measured joints at rest
        else:
            raise SkillError(
                f"{KIND}: does not take {type(command).__name__}; it takes SetJointGoal, "
                "Freeze and Resume"
            )

    def _set_goal(self, q: np.ndarray) -> None:
        goal = np.asarray(q, dtype=float).reshape(-1)
        n = len(self._names)
        if goal.shape != (n,) or not np.all(np.isfinite(goal)):
            raise SkillError(
                f"{KIND}: SetJointGoal needs {n} finite joint positions [rad] for "
                f"{list(self._names)}, got {np.asarray(q).tolist()}"
            )
        self._goal = np.clip(goal, self._q_min, self._q_max)
        if self._frozen_q is not None:
            self._frozen_q = None
            self._ctl = None  # a new motion from the measured joints at rest
        if self._ctl is not None:
            self._ctl.set_target(self._goal)

    def freeze(self) -> None:
        """Stop where the reference is now (the measured joints before the first step)."""
        if self._frozen_q is not None:
            return
        if self._ahead and self._position_at_step is not None:
            # the controller is ahead of the steps: freeze at the latest step's reference
            self._ahead.clear()
            self._frozen_q = self._position_at_step.copy()
            return
        ref = None if self._ctl is None else self._ctl.reference()
        if ref is not None:
            self._frozen_q = ref.position.copy()
        elif np.all(np.isfinite(self._q)):
            self._frozen_q = self._q.copy()
        else:
            self._goal = None  # not stepped yet: hold where the first step finds the joints

    def snapshot(
        self, session: str, arm: str, state: SessionState, lifecycle: Lifecycle
    ) -> ServoStatus:
        """Joint error to the goal and whether the trajectory has finished."""
        err = math.nan
        if self._goal is not None and np.all(np.isfinite(self._q)):
            err = float(np.max(np.abs(self._goal - self._q), initial=0.0))
        finished = self._frozen_q is None and self._finished()
        stepped = bool(np.all(np.isfinite(self._q)))
        poses = self._kinematics.poses(self._q) if self._kinematics and stepped else ()
        return ServoStatus(
            session=session,
            kind=KIND,
            arm=arm,
            stamp_s=self._stamp_s,
            state=state,
            lifecycle=lifecycle,
            joint_error_rad=err,
            frame_poses=poses,
            finished=finished,
            detail={"frozen": float(self._frozen_q is not None)},
        )


@register_kind(KIND, JointMotionLimits)
def build(ctx: SessionContext, params: JointMotionLimits) -> JointTrajectorySession:
    """A ``joint_trajectory`` session on the context's group.

    Raises:
        SkillError: the hardware does not take joint positions.
    """
    if CommandMode.POSITION not in ctx.supported_modes:
        raise SkillError(
            f"{KIND}: arm '{ctx.arm}' takes {sorted(m.value for m in ctx.supported_modes)} "
            "commands, this kind needs position"
        )
    joints = tuple(ctx.joint_names)
    frames = task_frames(ctx.frames)
    kinematics = (
        TaskFramePoses(ctx.model, ctx.q_full, joints, frames)
        if frames and ctx.model is not None
        else None
    )
    return JointTrajectorySession(
        joints, params.jerk_limits(ctx.dq_max), ctx.q_min, ctx.q_max, kinematics
    )
