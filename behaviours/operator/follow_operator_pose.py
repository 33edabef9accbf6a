"""``follow_operator_pose`` leaf: pass the operator's box-pose command to the control leaves.

With ``velocity_key`` it also writes the command's linear velocity [m/s] (world axes, shape (3,)),
estimated from the commands' own stamps by a filtered derivative
(``skills.operator.command_velocity``), for a control leaf to feed forward to its smoother.
"""

from __future__ import annotations

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from behaviours.operator.base import OperatorLeaf
from behaviours.registry import bb_write, register_leaf
from skills.operator.command_velocity import CommandVelocity, CommandVelocityParams
from skills.operator.deadman import DeadmanMonitor
from skills.operator.gestures import event_means, names_meaning


class FollowOperatorPoseParams(BaseModel):
    """Parameters of ``follow_operator_pose``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    command: str = Field("box_pose", min_length=1, description="command channel (4x4 pose [m])")
    target_key: str = bb_write("/operator/box_pose", "desired box pose in the world (4x4) [m]")
    deadman_s: float = Field(
        0.5, gt=0, description="fail when no fresh command arrived for this long [s]"
    )
    until_event: str = Field(
        "",
        description="succeed on an event or gesture meaning this, e.g. release (hands far "
        "apart); empty: run until halted",
    )
    velocity_key: str = bb_write(
        "", "the command's linear velocity (3,) [m/s], world axes, from its stamps; '' = none"
    )
    velocity_time_constant_s: float = Field(
        0.1, ge=0, le=1, description="low-pass time constant of the velocity estimate [s]"
    )


@register_leaf("follow_operator_pose", FollowOperatorPoseParams, category="operator")
class FollowOperatorPose(OperatorLeaf):
    """Copy the newest box-pose command onto the blackboard; fail when the operator goes quiet."""

    def __init__(self, name: str, params: FollowOperatorPoseParams) -> None:
        super().__init__(name)
        self.params = params
        self._deadman = DeadmanMonitor(params.deadman_s)
        self._cursor = 0
        self._last_stamp: float | None = None
        self._updates = 0
        self._bb = self.attach_blackboard_client(name=name)
        self._bb.register_key(params.target_key, access=py_trees.common.Access.WRITE)
        self._velocity = CommandVelocity(CommandVelocityParams(params.velocity_time_constant_s))
        if params.velocity_key:
            self._bb.register_key(params.velocity_key, access=py_trees.common.Access.WRITE)
        self._until_names = names_meaning(params.until_event) if params.until_event else ()
        self._signal_name = f"{name}.target_m"

    def initialise(self) -> None:
        """Start the dead-man clock; only commands fresher than ``deadman_s`` count."""
        view = self.events()
        self._deadman.start(view.now_s())
        self._cursor = view.cursor()
        self._last_stamp = None
        self._updates = 0
        self._velocity.reset()

    def update(self) -> Status:
        """Write a fresh command, succeed on ``until_event``, fail when the command is stale."""
        view = self.events()
        p = self.params
        if p.until_event and any(
            event_means(e.name, e.payload, p.until_event)
            for e in view.events_after(self._cursor, self._until_names)
        ):
            self.feedback_message = f"'{p.until_event}' received after {self._updates} updates"
            return Status.SUCCESS
        self._cursor = view.cursor()
        cmd = view.latest_command(p.command)
        stamp = None if cmd is None else cmd.stamp_s
        status = self._deadman.check(view.now_s(), stamp)
        if not status.alive:
            what = "no command" if not status.seen else "no fresh command"
            self.feedback_message = f"dead-man: {what} on '{p.command}' for {status.age_s:.2f} s"
            return Status.FAILURE
        if cmd is not None and status.seen and stamp != self._last_stamp:
            T = np.array(cmd.value, dtype=float)
            if T.shape != (4, 4):
                raise BehaviourError(
                    f"{self.name}: command '{p.command}' is not a 4x4 pose: shape {T.shape}"
                )
            T.setflags(write=False)
            self._bb.set(p.target_key, T)
            if p.velocity_key and stamp is not None:
                v = self._velocity.update(stamp, T[:3, 3])
                v.setflags(write=False)
                self._bb.set(p.velocity_key, v)
            self._last_stamp = stamp
            self._updates += 1
            if self._metrics is not None:
                self._metrics.signal(self._signal_name, T[:3, 3].tolist())
        self.feedback_later("following '{}' (age {:.3f} s)", p.command, status.age_s)
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        """Report how many commands were passed on; the control leaf holds the arm."""
        if self._metrics is not None and self._view is not None:
            self._metrics.report(f"{self.name}.commands", self._updates)
