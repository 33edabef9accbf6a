"""``track_pose`` leaf: make one frame of an arm follow a blackboard target pose continuously.

Unlike ``move_to_pose`` (target read once, SUCCESS on arrival), the target key is read on every
tick and each new value retargets the jerk-limited Cartesian smoother in front of the task-space
DLS, so the arm follows a target that another leaf moves (system C: the EMG correction writes
the hand target, this leaf moves the hand there). It runs until halted; it fails only when the
frame has not come within ``position_tolerance_m`` of a target within ``timeout_s`` of that
target's last change. Halted, it holds the arm. Each time the frame reaches a new target the
leaf records the frame's measured position as the signal ``<name>.reached_xyz_m``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import Field

from ambidex.errors import BehaviourError
from ambidex.servo import CommandMode
from behaviours.control.common import ArmLeaf, DlsLeafParams, make_dls, pose_from_value
from behaviours.registry import bb_read, register_leaf
from skills.control.tracking import SmoothedTargets


class TrackPoseParams(DlsLeafParams):
    """Parameters of ``track_pose``."""

    arm: str = Field("arm", min_length=1, description="joint group that moves")
    frame_role: str = Field("gripper", min_length=1, description="role of the frame to move")
    target_key: str = bb_read("/hand/target_pose", "target pose of the frame (4x4) [m]")
    max_speed_m_s: float = Field(0.1, gt=0, le=2, description="smoother velocity limit [m/s]")
    max_acceleration_m_s2: float = Field(0.5, gt=0, description="smoother acceleration [m/s^2]")
    max_jerk_m_s3: float = Field(5.0, gt=0, description="smoother jerk limit [m/s^3]")
    max_angular_speed_rad_s: float = Field(0.6, gt=0, description="smoother [rad/s]")
    position_tolerance_m: float = Field(0.003, gt=0, description="reached radius [m]")
    timeout_s: float = Field(
        10.0, gt=0, description="fail when a new target is not reached within this long [s]"
    )


@register_leaf("track_pose", TrackPoseParams, category="control")
class TrackPose(ArmLeaf):
    """Follow the target pose on the blackboard with one frame of the arm until halted."""

    params: TrackPoseParams

    def __init__(self, name: str, params: TrackPoseParams) -> None:
        super().__init__(name, params)
        self._bb = self.attach_blackboard_client(name=name)
        self._bb.register_key(params.target_key, access=py_trees.common.Access.READ)
        self._target: np.ndarray | None = None
        self._changed_s = 0.0
        self._reached = False
        self._retargets = 0

    def _read(self) -> np.ndarray:
        key = self.params.target_key
        if not self._bb.exists(key):
            raise BehaviourError(f"{self.name}: no target pose on '{key}'")
        return pose_from_value(self._bb.get(key), self.name, key)

    def initialise(self) -> None:
        """Install the smoothed DLS towards the current target."""
        p, arm = self.params, self.arm
        if arm.mode is not CommandMode.POSITION:
            raise BehaviourError(f"{self.name}: arm '{arm.name}' is not position-controlled")
        if p.frame_role not in arm.frames:
            raise BehaviourError(
                f"{self.name}: arm '{arm.name}' has no '{p.frame_role}' frame; "
                f"frames are {dict(arm.frames)}"
            )
        self._frame = arm.frames[p.frame_role]
        dls = make_dls(self.world, arm, p, self.name)
        if self._frame not in dls.frames:
            raise BehaviourError(f"{self.name}: '{self._frame}' is not a gripper of '{arm.name}'")
        index = dls.frames.index(self._frame)
        starts = [arm.frame_pose(f) for f in dls.frames]
        dls.set_targets(starts)

        def setter(Ts: Sequence[np.ndarray]) -> None:
            targets = dls.targets()
            targets[index] = Ts[0]
            dls.set_targets(targets)

        self._tracker = SmoothedTargets(
            dls,
            setter,
            [starts[index]],
            linear=(p.max_speed_m_s, p.max_acceleration_m_s2, p.max_jerk_m_s3),
            angular=(p.max_angular_speed_rad_s, 3 * p.max_angular_speed_rad_s, 30.0),
        )
        self._target = self._read()
        self._tracker.set_goals([self._target])
        self.install(self._tracker)
        self.start_clock()
        self._changed_s = self.ctx.events.now_s()
        self._reached = False
        self._retargets = 0

    def update(self) -> Status:
        """Retarget on a new target; RUNNING while tracking, FAILURE when stuck."""
        p = self.params
        target = self._read()
        now = self.ctx.events.now_s()
        if self._target is None or not np.array_equal(target, self._target):
            self._target = target
            self._tracker.set_goals([target])
            self._changed_s = now
            self._reached = False
            self._retargets += 1
        e_p = float(np.linalg.norm(self.arm.frame_pose(self._frame)[:3, 3] - target[:3, 3]))
        if not self._reached and e_p <= p.position_tolerance_m and self._tracker.finished:
            self._reached = True
            position = self.arm.frame_pose(self._frame)[:3, 3]
            self.ctx.metrics.signal(f"{self.name}.reached_xyz_m", np.round(position, 5).tolist())
        if not self._reached and now - self._changed_s > p.timeout_s:
            self.feedback_message = (
                f"target not reached within {p.timeout_s} s: {e_p * 1000:.1f} mm away"
            )
            return Status.FAILURE
        state = "at target" if self._reached else "tracking"
        self.feedback_message = f"{state}: {e_p * 1000:.1f} mm, {self._retargets} retargets"
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """Hold the arm where it is, only when it was tracking (a leaf that ends on its first
        tick has not moved the arm, and a later leaf may drive it)."""
        if self._arm is not None and self.status is Status.RUNNING:
            self._arm.hold()
            if self._ctx is not None:
                self._ctx.metrics.report(f"{self.name}.retargets", self._retargets)
