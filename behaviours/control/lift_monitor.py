"""``lift_monitor`` leaf: grasp-success metric from the hand's travel while it holds something.

Runs beside the whole task (it never ends by itself). It remembers the height of the arm's
``frame_role`` frame when it starts; on every tick the lift is that frame's rise while the
gripper reports contact (``contact_force_n >= min_contact_n``), and 0 while it does not (an
empty hand lifts nothing). It reports the lift [m], the largest lift, the longest time the
hand stayed at least ``min_lift_m`` up holding [s], and ``success`` (lifted at least
``min_lift_m`` and held there ``hold_s``; system C: 8 cm for 2 s).

It reads measurements only (the arm's joints, the hand's contact force), never the simulator's
ground truth: the object's own lift and tilt are for tests, which watch the world
(docs/architecture.md, "ground truth"). A hand holding the object rises with it; a slip that
keeps contact is not seen here.
"""

from __future__ import annotations

import math

from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from behaviours.context import LeafContext
from behaviours.control.context_leaf import ContextLeaf
from behaviours.registry import register_leaf
from drivers.interfaces import Arm, Gripper
from skills.metrics import LiftRecord


class LiftMonitorParams(BaseModel):
    """Parameters of ``lift_monitor``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field(default="arm", min_length=1, description="the arm carrying the hand")
    frame_role: str = Field(
        default="gripper", min_length=1, description="frame whose rise is the lift"
    )
    gripper: str = Field(default="hand", min_length=1, description="the hand whose contact counts")
    min_contact_n: float = Field(
        default=0.5, gt=0, description="contact force of a hand that holds something [N]"
    )
    min_lift_m: float = Field(default=0.08, gt=0, description="lift that counts as lifted [m]")
    hold_s: float = Field(default=2.0, gt=0, description="time lifted that counts as held [s]")


@register_leaf("lift_monitor", LiftMonitorParams, category="control")
class LiftMonitor(ContextLeaf):
    """Report the hand's lift while holding, and whether it lifted and held (RUNNING)."""

    params: LiftMonitorParams

    def __init__(self, name: str, params: LiftMonitorParams) -> None:
        super().__init__(name, params)
        self._arm: Arm | None = None
        self._gripper: Gripper | None = None
        self._frame = ""
        self._z0_m = 0.0
        self._record = LiftRecord(params.min_lift_m)
        self._names = tuple(f"{name}.{m}" for m in ("lift_m", "max_lift_m", "held_s", "success"))

    def take_drivers(self, ctx: LeafContext) -> None:
        """Take the arm (with its ``frame_role`` frame) and the gripper.

        Raises:
            BehaviourError: an unknown arm or gripper, or an arm without that frame.
        """
        p = self.params
        self._arm = ctx.arm(p.arm, self.name)
        self._gripper = ctx.gripper(p.gripper, self.name)
        if p.frame_role not in self._arm.frames:
            raise BehaviourError(
                f"{self.name}: arm '{p.arm}' has no '{p.frame_role}' frame; its frames are "
                f"{dict(self._arm.frames)}",
                node=self.name,
                arm=p.arm,
            )
        self._frame = self._arm.frames[p.frame_role]

    def _height_m(self) -> float:
        if self._arm is None:
            raise BehaviourError(f"{self.name}: ticked before setup()", node=self.name)
        return float(self._arm.frame_pose(self._frame)[2, 3])

    def _lift_m(self) -> float:
        """The frame's rise while the hand holds something, else 0 [m]."""
        if self._gripper is None:
            raise BehaviourError(f"{self.name}: ticked before setup()", node=self.name)
        force = self._gripper.state().contact_force_n
        holding = math.isfinite(force) and force >= self.params.min_contact_n
        return self._height_m() - self._z0_m if holding else 0.0

    def initialise(self) -> None:
        """Remember the frame's height."""
        self._z0_m = self._height_m()
        self._record = LiftRecord(self.params.min_lift_m)

    def update(self) -> Status:
        """Update the lift and the time held."""
        lift = self._lift_m()
        self._record.update(self.ctx.events.now_s(), lift)
        self._report(lift)
        self.feedback_later("lift {:.1f} cm, held {:.2f} s", lift * 100, self._record.held_s)
        return Status.RUNNING

    def _report(self, lift_m: float) -> None:
        report, rec = self.ctx.metrics.report, self._record
        lift, max_lift, held, success = self._names
        report(lift, round(lift_m, 4))
        report(max_lift, round(rec.max_lift_m, 4))
        report(held, round(rec.held_s, 3))
        report(success, rec.held_s >= self.params.hold_s - 1e-9)

    def terminate(self, new_status: Status) -> None:
        """Report the final lift (also on a reset: the metric runs beside the task)."""
        if self._ctx is not None and self._arm is not None and self.status is Status.RUNNING:
            self._report(self._lift_m())
