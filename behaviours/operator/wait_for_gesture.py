"""``wait_for_gesture`` leaf: run until the operator makes a gesture that means ``event``."""

from __future__ import annotations

from typing import Any, Literal

import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from ambidex.events import Event
from behaviours.context import EventView, context_from_kwargs
from behaviours.registry import bb_write, register_leaf


class WaitForGestureParams(BaseModel):
    """Parameters of ``wait_for_gesture``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    event: Literal["start", "exit", "pause", "home", "release"] = Field(
        ..., description="what the gesture must mean here (a kick means start and exit)"
    )
    gesture: Literal["", "kick", "hands_together", "hands_apart"] = Field(
        "", description="accept only this gesture (empty: any gesture with that meaning)"
    )
    sources: tuple[str, ...] = Field(
        (), description="accept only events from these sources (empty: any, e.g. keyboard too)"
    )
    min_confidence: float = Field(
        0.0, ge=0, le=1, description="least gesture confidence [0-1]; events without one pass"
    )
    timeout_s: float | None = Field(
        None, gt=0, description="fail after this long without the gesture [s]; none: wait forever"
    )
    payload_to: str = bb_write("", "blackboard key receiving the event's payload (empty: none)")


def accepts(params: WaitForGestureParams, event: Event) -> bool:
    """Whether ``event`` satisfies the leaf's filter."""
    if params.sources and event.source not in params.sources:
        return False
    if params.gesture and event.payload.get("gesture") != params.gesture:
        return False
    confidence = event.payload.get("confidence")
    return not (isinstance(confidence, int | float) and confidence < params.min_confidence)


@register_leaf("wait_for_gesture", WaitForGestureParams, category="operator")
class WaitForGesture(py_trees.behaviour.Behaviour):
    """Run until a gesture (or any source's event) with the wanted meaning arrives, then succeed."""

    def __init__(self, name: str, params: WaitForGestureParams) -> None:
        super().__init__(name)
        self.params = params
        self._view: EventView | None = None
        self._cursor = 0
        self._start_s = 0.0
        if params.payload_to:
            self._bb = self.attach_blackboard_client(name=name)
            self._bb.register_key(params.payload_to, access=py_trees.common.Access.WRITE)

    def setup(self, **kwargs: Any) -> None:
        """Take the event view from the context."""
        self._view = context_from_kwargs(kwargs, self.name).events

    def _events(self) -> EventView:
        if self._view is None:
            raise BehaviourError(f"{self.name}: ticked before setup()")
        return self._view

    def initialise(self) -> None:
        """Only gestures delivered from now on count."""
        view = self._events()
        self._cursor = view.cursor()
        self._start_s = view.now_s()

    def update(self) -> Status:
        """Succeed on a matching event, fail on the timeout, run otherwise."""
        view = self._events()
        p = self.params
        for event in view.events_after(self._cursor, (p.event,)):
            if not accepts(p, event):
                continue
            if p.payload_to:
                self._bb.set(p.payload_to, dict(event.payload))
            gesture = event.payload.get("gesture", event.name)
            self.feedback_message = (
                f"'{p.event}' ({gesture}) from {event.source} at {event.stamp_s:.3f} s"
            )
            return Status.SUCCESS
        self._cursor = view.cursor()
        waited = view.now_s() - self._start_s
        if p.timeout_s is not None and waited >= p.timeout_s:
            self.feedback_message = f"no gesture meaning '{p.event}' within {p.timeout_s} s"
            return Status.FAILURE
        self.feedback_message = f"waiting for a gesture meaning '{p.event}' ({waited:.2f} s)"
        return Status.RUNNING
