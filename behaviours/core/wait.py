"""``wait`` leaf: run for a duration on the run's clock, then succeed."""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.context import EventView, context_from_kwargs
from behaviours.core.events import view_after_setup
from behaviours.registry import register_leaf


class WaitParams(BaseModel):
    """Parameters of ``wait``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    duration_s: float = Field(..., ge=0, description="how long to wait [s, run clock]")


@register_leaf("wait", WaitParams, category="core")
class Wait(py_trees.behaviour.Behaviour):
    """Run for ``duration_s`` seconds of the run's clock, then succeed."""

    def __init__(self, name: str, params: WaitParams) -> None:
        super().__init__(name)
        self.params = params
        self._events: EventView | None = None
        self._end_s = 0.0

    def setup(self, **kwargs: Any) -> None:
        """Take the run's clock from the context."""
        self._events = context_from_kwargs(kwargs, self.name).events

    def _view(self) -> EventView:
        return view_after_setup(self, self._events)

    def initialise(self) -> None:
        """Start the countdown."""
        self._end_s = self._view().now_s() + self.params.duration_s

    def update(self) -> Status:
        """Succeed once the duration has passed."""
        left = self._end_s - self._view().now_s()
        if left <= 1e-9:
            self.feedback_message = "done"
            return Status.SUCCESS
        self.feedback_message = f"{left:.3f} s left"
        return Status.RUNNING
