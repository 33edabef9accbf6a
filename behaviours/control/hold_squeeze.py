"""``hold_squeeze`` leaf: keep regulating the squeeze force while other branches run."""

from __future__ import annotations

import math

from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.control.common import ArmLeaf, installed_dls
from behaviours.registry import register_leaf
from skills.control.dls import TaskSpaceDls


class HoldSqueezeParams(BaseModel):
    """Parameters of ``hold_squeeze``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group that squeezes")
    force_n: float = Field(10.0, gt=0, le=200, description="desired squeeze force f_d [N]")


@register_leaf("hold_squeeze", HoldSqueezeParams, category="control")
class HoldSqueeze(ArmLeaf):
    """Hold the grasp: the installed squeeze regulates ``force_n``; runs until halted."""

    params: HoldSqueezeParams

    def initialise(self) -> None:
        """Resume the installed squeeze at ``force_n`` (fails in update if there is none)."""
        self._ctl: TaskSpaceDls | None = installed_dls(self.arm)
        if self._ctl is not None and self._ctl.squeeze is not None:
            self._ctl.squeeze.set_force(self.params.force_n)

    def update(self) -> Status:
        """RUNNING while a squeeze is installed; FAILURE (with the reason) when none is."""
        ctl = self._ctl
        if ctl is None or ctl.squeeze is None or installed_dls(self.arm) is not ctl:
            self.feedback_message = f"no squeeze is running on arm '{self.arm.name}'"
            return Status.FAILURE
        f = ctl.status.squeeze_force_n
        self.ctx.metrics.signal(f"{self.name}.force_n", None if math.isnan(f) else f)
        self.feedback_message = f"holding at {f:.2f} N (desired {self.params.force_n:.1f} N)"
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """Freeze the set points where they are (zero squeeze increment)."""
        ctl = getattr(self, "_ctl", None)
        if ctl is not None:
            ctl.hold_setpoints()
