"""``lift_monitor`` leaf: grasp-success metric from the object's ground-truth height.

Runs beside the whole task (it never ends by itself): remembers the object's height when it
starts and reports, on every tick and when halted, the lift [m], the longest time the object
stayed at least ``min_lift_m`` up [s], and ``success`` (lifted at least ``min_lift_m`` and held
there ``hold_s``; system C: 8 cm for 2 s) and the object's tilt from its starting orientation
[deg] (a grasp-quality figure: a wrap that holds the object off-centre lets it swing). Both come
from the simulator's ground truth (``World.object_pose``), which is for metrics only: no leaf
acts on it.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from behaviours.context import LeafContext
from behaviours.control.context_leaf import ContextLeaf
from behaviours.registry import register_leaf
from drivers.interfaces import World
from skills.metrics import LiftRecord, tilt_deg


class LiftMonitorParams(BaseModel):
    """Parameters of ``lift_monitor``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    object: str = Field("can", min_length=1, description="the scene object to watch")
    min_lift_m: float = Field(0.08, gt=0, description="lift that counts as lifted [m]")
    hold_s: float = Field(2.0, gt=0, description="time lifted that counts as held [s]")


@register_leaf("lift_monitor", LiftMonitorParams, category="control")
class LiftMonitor(ContextLeaf):
    """Report the object's lift and whether it was lifted and held (metrics only; RUNNING)."""

    params: LiftMonitorParams

    def __init__(self, name: str, params: LiftMonitorParams) -> None:
        super().__init__(name, params)
        self._world: World | None = None
        self._z0_m = 0.0
        self._R0 = np.eye(3)
        self._record = LiftRecord(params.min_lift_m)

    def take_drivers(self, ctx: LeafContext) -> None:
        """Take the world (its ground truth)."""
        self._world = ctx.require_world(self.name)

    def _pose(self) -> np.ndarray:
        if self._world is None:
            raise BehaviourError(f"{self.name}: ticked before setup()")
        return self._world.object_pose(self.params.object)

    def _lift_m(self) -> float:
        return float(self._pose()[2, 3]) - self._z0_m

    def initialise(self) -> None:
        """Remember the object's height and orientation."""
        T = self._pose()
        self._z0_m, self._R0 = float(T[2, 3]), T[:3, :3].copy()
        self._record = LiftRecord(self.params.min_lift_m)

    def update(self) -> Status:
        """Update the lift and the time held."""
        now = self._world.now_s() if self._world is not None else 0.0
        lift = self._lift_m()
        self._record.update(now, lift)
        self._report(lift)
        self.feedback_message = f"lift {lift * 100:.1f} cm, held {self._record.held_s:.2f} s"
        return Status.RUNNING

    def _report(self, lift_m: float) -> None:
        if self._ctx is None:
            return
        m, rec = self._ctx.metrics, self._record
        m.report(f"{self.name}.lift_m", round(lift_m, 4))
        m.report(f"{self.name}.max_lift_m", round(rec.max_lift_m, 4))
        m.report(f"{self.name}.held_s", round(rec.held_s, 3))
        m.report(f"{self.name}.success", rec.held_s >= self.params.hold_s - 1e-9)
        m.report(f"{self.name}.tilt_deg", round(tilt_deg(self._R0, self._pose()[:3, :3]), 2))

    def terminate(self, new_status: Status) -> None:
        """Report the final lift."""
        if self._world is not None and self._ctx is not None:
            self._report(self._lift_m())
