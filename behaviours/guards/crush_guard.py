"""``crush_guard`` leaf: fail when the squeeze force exceeds a threshold.

Threshold ``max_force_n`` (default 25 N, 2.5 times the paper's 10 N squeeze), checked on every
servo step by the installed controller; at the tick rate from the wrist sensors otherwise.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from behaviours.guards.common import GuardLeaf
from behaviours.registry import register_leaf
from skills.control.monitor import CrushLatch, GuardTrip, Latch


class CrushGuardParams(BaseModel):
    """Parameters of ``crush_guard``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group that squeezes")
    max_force_n: float = Field(25.0, gt=0, description="crush when the squeeze exceeds [N]")


@register_leaf("crush_guard", CrushGuardParams, category="guards")
class CrushGuard(GuardLeaf):
    """Fail within one servo period of the squeeze force exceeding ``max_force_n``."""

    params: CrushGuardParams

    def make_latch(self) -> Latch:
        return CrushLatch(self.params.max_force_n)

    def check_at_tick(self) -> None:
        """Without a reporting controller: the largest wrist force of the arm's sensors."""
        if self._arm is None or self.latch.trip is not None:
            return
        w = self._arm.wrench()
        if w is None:
            return
        f = float(np.linalg.norm(w[:3]))
        if f > self.params.max_force_n:
            now = self._ctx.events.now_s() if self._ctx is not None else 0.0
            self.latch.trip = GuardTrip(
                "crush",
                now,
                f,
                self.params.max_force_n,
                f"wrist force {f:.2f} N exceeds the crush threshold "
                f"{self.params.max_force_n:.2f} N",
            )
