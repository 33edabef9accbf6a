"""``hybrid_move_object`` leaf: move the squeezed box rigidly with both tips (system B).

Every arm's target and pinned contact point move by the same rigid displacement of the box
(default: lift 10 cm straight up) along a minimum-jerk profile of ``duration_s``, while the
force loops keep squeezing; used for lift and put-down.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.control.common import ArmsLeaf, installed_hybrid
from behaviours.registry import register_leaf
from skills.control.hybrid import HybridForceImpedance


class HybridMoveObjectParams(BaseModel):
    """Parameters of ``hybrid_move_object``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arms: tuple[str, ...] = Field(("left", "right"), min_length=1, description="squeezing arms")
    displacement_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.10), description="box translation in the world (lift: +z) [m]"
    )
    duration_s: float = Field(2.0, gt=0, le=30, description="duration of the motion [s]")
    settle_s: float = Field(0.5, ge=0, description="wait after the motion before success [s]")


@register_leaf("hybrid_move_object", HybridMoveObjectParams, category="control")
class HybridMoveObject(ArmsLeaf):
    """Translate the squeezed box with every tip's target on a minimum-jerk profile."""

    params: HybridMoveObjectParams

    def __init__(self, name: str, params: HybridMoveObjectParams) -> None:
        super().__init__(name, params)
        self._starts: list[tuple[HybridForceImpedance, np.ndarray]] = []

    def initialise(self) -> None:
        """Remember each arm's target at the start."""
        self._starts = []
        for arm in self._arms:
            ctl = installed_hybrid(arm)
            if ctl is not None and ctl.target is not None:
                self._starts.append((ctl, ctl.target))
        self.start_clock()

    def update(self) -> Status:
        """Move the targets along the profile; succeed after it ends and settles."""
        p = self.params
        if len(self._starts) != len(self._arms):
            self.feedback_message = "not every arm runs a hybrid controller with a target"
            return Status.FAILURE
        s = min(1.0, self.elapsed_s() / p.duration_s)
        shift = np.array(p.displacement_m) * (10 * s**3 - 15 * s**4 + 6 * s**5)
        for ctl, T0 in self._starts:
            T = T0.copy()
            T[:3, 3] += shift
            ctl.set_target(T)
            ctl.set_contact(T[:3, 3])
        if self.elapsed_s() >= p.duration_s + p.settle_s:
            forces = [round(c.status.contact_force_n, 2) for c, _ in self._starts]
            self.feedback_message = f"moved by {list(p.displacement_m)} m, forces {forces} N"
            return Status.SUCCESS
        self.feedback_message = f"moving ({s * 100:.0f} %)"
        return Status.RUNNING
