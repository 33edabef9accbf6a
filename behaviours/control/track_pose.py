"""``track_pose`` leaf: make one frame of an arm follow a blackboard target pose continuously.

Unlike ``move_to_pose`` (target read once, SUCCESS on arrival), the target key is read on every
tick and each new value is sent as the smoothed goal of the leaf's ``dls`` session (a
jerk-limited Cartesian smoother in front of the task-space DLS), so the arm follows a target that
another leaf moves (system C: the EMG correction writes the hand target, this leaf moves the hand
there). It runs until halted; it fails when the target key holds no pose yet (feedback names the
key) or when the frame has not come within ``position_tolerance_m`` of a target within
``timeout_s`` of that target's last change. Halted, it holds the arm. Each time the frame
reaches a new target the leaf records the frame's measured position as the signal
``<name>.reached_xyz_m``.
"""

from __future__ import annotations

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import Field

from ambidex.errors import BehaviourError
from ambidex.servo import CommandMode
from ambidex.session import ControllerHandle, SetGoals, SetTargets
from behaviours.context import LeafContext
from behaviours.control.common import (
    DlsLeaf,
    DlsLeafParams,
    PoseKey,
    distance_m,
    frames_by_role,
)
from behaviours.registry import bb_read, register_leaf
from skills.control.tracking import SmoothingLimits


class TrackPoseParams(DlsLeafParams):
    """Parameters of ``track_pose``."""

    arm: str = Field("arm", min_length=1, description="joint group that moves")
    frame_role: str = Field("gripper", min_length=1, description="role of the frame to move")
    target_key: str = bb_read("/hand/target_pose", "target pose of the frame (4x4) [m]")
    smoothing: SmoothingLimits = Field(
        default_factory=lambda: SmoothingLimits(max_speed_m_s=0.1),
        description="limits of the smoother in front of the target (a hand target: 0.1 m/s)",
    )
    position_tolerance_m: float = Field(0.003, gt=0, description="reached radius [m]")
    timeout_s: float = Field(
        10.0, gt=0, description="fail when a new target is not reached within this long [s]"
    )


@register_leaf("track_pose", TrackPoseParams, category="control")
class TrackPose(DlsLeaf):
    """Follow the target pose on the blackboard with one frame of the arm until halted."""

    params: TrackPoseParams

    def __init__(self, name: str, params: TrackPoseParams) -> None:
        super().__init__(name, params)
        self._bb.register_key(params.target_key, access=py_trees.common.Access.READ)
        self._target_key = PoseKey(self._bb, params.target_key, name)
        self._target: np.ndarray | None = None
        self._changed_s = 0.0
        self._reached = False
        self._retargets = 0
        self._frames: tuple[str, ...] = ()
        self._starts: tuple[np.ndarray, ...] = ()

    def take_drivers(self, ctx: LeafContext) -> None:
        """Take the arm; it must be position controlled and carry the frame (wiring errors)."""
        super().take_drivers(ctx)
        p, arm = self.params, self.arm
        if arm.mode is not CommandMode.POSITION:
            raise BehaviourError(
                f"{self.name}: arm '{arm.name}' is not position-controlled", node=self.name
            )
        if p.frame_role not in arm.frames:
            raise BehaviourError(
                f"{self.name}: arm '{arm.name}' has no '{p.frame_role}' frame; "
                f"frames are {dict(arm.frames)}",
                node=self.name,
                arm=arm.name,
            )
        self._frame = arm.frames[p.frame_role]
        self._frames = frames_by_role(arm, "gripper", self.name)
        if self._frame not in self._frames:
            raise BehaviourError(
                f"{self.name}: '{self._frame}' is not a gripper of '{arm.name}' "
                f"(grippers: {list(self._frames)})",
                node=self.name,
                arm=arm.name,
            )
        self._index = self._frames.index(self._frame)

    def _read(self) -> np.ndarray | None:
        return self._target_key.read()

    def _send_goal(self, handle: ControllerHandle, target: np.ndarray) -> bool:
        goals = list(self._starts)
        goals[self._index] = target
        s = self.params.smoothing
        return self.send(handle, SetGoals(tuple(goals), linear=s.linear, angular=s.angular))

    def initialise(self) -> None:
        """Open the session holding every gripper where it is; track the current target."""
        self.start_clock()
        self._changed_s = self.ctx.events.now_s()
        self._reached = False
        self._retargets = 0
        self._target = None
        self._session = None
        self._starts = tuple(self.arm.frame_pose(f) for f in self._frames)
        handle = self.open_dls(self.params.session_params(smoothing=self.params.smoothing))
        if handle is None or not self.send(handle, SetTargets(self._starts)):
            self._session = None
            return
        self._target = self._read()
        if self._target is not None and not self._send_goal(handle, self._target):
            self._session = None

    def update(self) -> Status:
        """Retarget on a new target; RUNNING while tracking, FAILURE when stuck."""
        p = self.params
        if self._session is None:
            return Status.FAILURE  # refused: the feedback says why
        target = self._read()
        if target is None:
            self.feedback_message = f"no target pose on '{p.target_key}'"
            return Status.FAILURE
        st, _ = self.stepped_status()
        if st is None:
            return Status.FAILURE  # the session stopped: the feedback names why
        now = self.ctx.events.now_s()
        if self._target is None or (
            target is not self._target and not np.array_equal(target, self._target)
        ):
            if not self._send_goal(self._session, target):
                return Status.FAILURE
            self._target = target
            self._changed_s = now
            self._reached = False
            self._retargets += 1
            st = None  # the snapshot predates this goal
        e_p = distance_m(self.arm.frame_pose(self._frame)[:3, 3], target[:3, 3])
        finished = st is not None and st.finished
        if not self._reached and e_p <= p.position_tolerance_m and finished:
            self._reached = True
            position = self.arm.frame_pose(self._frame)[:3, 3]
            self.ctx.metrics.signal(f"{self.name}.reached_xyz_m", np.round(position, 5).tolist())
        if not self._reached and now - self._changed_s > p.timeout_s:
            self.feedback_message = (
                f"target not reached within {p.timeout_s} s: {e_p * 1000:.1f} mm away"
            )
            return Status.FAILURE
        state = "at target" if self._reached else "tracking"
        self.feedback_later("{}: {:.1f} mm, {} retargets", state, e_p * 1000, self._retargets)
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """Hold the arm where it is, only when it was tracking (a leaf that ends on its first
        tick has not moved the arm, and a later leaf may drive it)."""
        if self._arm is not None and self.status is Status.RUNNING:
            self._arm.hold()
            if self._ctx is not None:
                self._ctx.metrics.report(f"{self.name}.retargets", self._retargets)
