"""``wait_for_contact`` leaf: succeed once the hand touches something (a guarded approach's stop).

Reads the ``Gripper`` driver's contact force (normal force on the fingers and palm from anything
that is not the robot) on every tick and succeeds when it reaches ``min_force_n``; run beside a
moving leaf (``parallel`` with ``success_on_one``) it stops the approach on the first touch, so
the palm does not push the object away before the fingers close.
"""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from behaviours.context import LeafContext, context_from_kwargs
from behaviours.registry import register_leaf
from drivers.interfaces import Gripper


class WaitForContactParams(BaseModel):
    """Parameters of ``wait_for_contact``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    gripper: str = Field("hand", min_length=1, description="the hand that approaches")
    min_force_n: float = Field(0.5, gt=0, description="contact force that counts as a touch [N]")


@register_leaf("wait_for_contact", WaitForContactParams, category="control")
class WaitForContact(py_trees.behaviour.Behaviour):
    """RUNNING until the hand's contact force reaches ``min_force_n``, then SUCCESS."""

    def __init__(self, name: str, params: WaitForContactParams) -> None:
        super().__init__(name)
        self.params = params
        self._ctx: LeafContext | None = None
        self._gripper: Gripper | None = None

    def setup(self, **kwargs: Any) -> None:
        """Take the hand from the context."""
        self._ctx = context_from_kwargs(kwargs, self.name)
        self._gripper = self._ctx.gripper(self.params.gripper, self.name)

    def update(self) -> Status:
        """SUCCESS on contact."""
        if self._gripper is None or self._ctx is None:
            raise BehaviourError(f"{self.name}: ticked before setup()")
        force = self._gripper.state().contact_force_n
        if force >= self.params.min_force_n:
            self.feedback_message = f"touched: {force:.2f} N"
            self._ctx.metrics.report(f"{self.name}.touched_s", round(self._ctx.events.now_s(), 3))
            return Status.SUCCESS
        self.feedback_message = f"no contact ({force:.2f} N)"
        return Status.RUNNING
