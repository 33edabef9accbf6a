"""``limit_guard`` leaf: fail when a joint nears its limit or a task frame leaves the workspace.

Thresholds: measured joints within ``joint_margin_rad`` (default 0.02 rad) of a position limit;
task-frame (gripper) positions of the installed controller outside the axis-aligned box
``[workspace_lower_m, workspace_upper_m]`` (default: no workspace check). Checked every servo
step; joints also at the tick rate when no reporting controller is installed.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ambidex.servo import ServoInput
from behaviours.guards.common import GuardLeaf
from behaviours.registry import register_leaf
from skills.control.monitor import Latch, LimitLatch


class LimitGuardParams(BaseModel):
    """Parameters of ``limit_guard``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group to watch")
    joint_margin_rad: float = Field(
        0.02, ge=0, le=1, description="trip this close to a position limit [rad]"
    )
    workspace_lower_m: tuple[float, float, float] | None = Field(
        None, description="lower corner of the allowed box for the task frames [m]"
    )
    workspace_upper_m: tuple[float, float, float] | None = Field(
        None, description="upper corner of the allowed box for the task frames [m]"
    )


@register_leaf("limit_guard", LimitGuardParams, category="guards")
class LimitGuard(GuardLeaf):
    """Fail within one servo period of a joint-limit or workspace violation."""

    params: LimitGuardParams

    def make_latch(self) -> Latch:
        return Latch()  # replaced in setup, once the arm's limits are known

    def setup(self, **kwargs: object) -> None:
        """Take the arm and build the latch from its limits."""
        super().setup(**kwargs)
        p = self.params
        lim = self.arm.limits
        self.latch = LimitLatch(
            self.arm.joint_names,
            lim.q_min,
            lim.q_max,
            p.joint_margin_rad,
            None if p.workspace_lower_m is None else np.array(p.workspace_lower_m),
            None if p.workspace_upper_m is None else np.array(p.workspace_upper_m),
        )

    def check_at_tick(self) -> None:
        """Without a reporting controller: the measured joints."""
        if self._arm is None or not isinstance(self.latch, LimitLatch):
            return
        s = self._arm.state()
        z = np.zeros_like(s.q)
        self.latch.observe(ServoInput(s.stamp_s, 0.0, self._arm.joint_names, s.q, s.dq, z, z), None)
