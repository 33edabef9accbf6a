"""``slip_guard`` leaf: fail when the squeeze force drops below a threshold or the box moves.

Thresholds: ``min_force_n`` (default 5 N, half of the paper's 10 N squeeze) checked on every
servo step once the force has first reached it; a lost F/T reading after that trips too.
Optionally (``box_pose_key`` set) the box estimate moving more than ``max_object_motion_m``
(default 2 cm) relative to the first gripper since the guard started, checked at the tick rate
(the camera rate bounds it).
"""

from __future__ import annotations

import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.control.common import frames_by_role, pose_from_value
from behaviours.guards.common import GuardLeaf
from behaviours.registry import bb_read, register_leaf
from skills.control.monitor import Latch, SlipLatch


class SlipGuardParams(BaseModel):
    """Parameters of ``slip_guard``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group that squeezes")
    min_force_n: float = Field(5.0, gt=0, description="slip when the squeeze falls below [N]")
    box_pose_key: str = bb_read("", "box pose estimate (4x4) to watch; '' = force only")
    max_object_motion_m: float = Field(
        0.02, gt=0, description="slip when the box moves this far relative to the gripper [m]"
    )


@register_leaf("slip_guard", SlipGuardParams, category="guards")
class SlipGuard(GuardLeaf):
    """Fail within one servo period of the squeeze force dropping below ``min_force_n``."""

    params: SlipGuardParams

    def __init__(self, name: str, params: SlipGuardParams) -> None:
        super().__init__(name, params)
        self._bb = self.attach_blackboard_client(name=name)
        if params.box_pose_key:
            self._bb.register_key(params.box_pose_key, access=py_trees.common.Access.READ)

    def make_latch(self) -> Latch:
        return SlipLatch(
            self.params.min_force_n,
            self.params.max_object_motion_m if self.params.box_pose_key else None,
        )

    def _watch_box(self) -> None:
        """Show the latch the box estimate and the first gripper's pose (tick rate)."""
        key = self.params.box_pose_key
        if not key or not self._bb.exists(key) or self._arm is None or self._ctx is None:
            return
        T_box = pose_from_value(self._bb.get(key), self.name, key)
        T_g = self._arm.frame_pose(frames_by_role(self._arm, "gripper", self.name)[0])
        latch = self.latch
        if isinstance(latch, SlipLatch):
            latch.observe_object(self._ctx.events.now_s(), T_g, T_box)

    def initialise(self) -> None:
        """Clear the latch, attach it, remember the box relative to the gripper."""
        super().initialise()
        self._watch_box()

    def update(self) -> Status:
        """Fail on a force trip or when the box moved relative to the gripper."""
        self._watch_box()
        return super().update()
