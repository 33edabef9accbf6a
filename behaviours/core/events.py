"""Event leaves: ``wait_for_event`` and ``event_received``.

``wait_for_event`` runs until an operator event arrives; ``event_received`` is a condition on
the events delivered since its previous tick.
"""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from behaviours.context import EventView, context_from_kwargs
from behaviours.feedback import DeferredFeedback
from behaviours.registry import bb_write, register_leaf


class WaitForEventParams(BaseModel):
    """Parameters of ``wait_for_event``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    event: str = Field(..., min_length=1, description="event name, e.g. start, release, exit")
    sources: tuple[str, ...] = Field(
        (), description="accept the event only from these sources (empty: from any source)"
    )
    timeout_s: float | None = Field(
        None, gt=0, description="fail after this long without the event [s]; none: wait forever"
    )
    payload_to: str = bb_write(
        "", "blackboard key that receives the event's payload on success (empty: none)"
    )


def view_after_setup(node: py_trees.behaviour.Behaviour, view: EventView | None) -> EventView:
    """The event view ``node`` took in ``setup``; an error naming the node if it was not set up."""
    if view is None:
        raise BehaviourError(f"{node.name}: ticked before setup()")
    return view


@register_leaf("wait_for_event", WaitForEventParams, category="core")
class WaitForEvent(DeferredFeedback, py_trees.behaviour.Behaviour):
    """Run until the named event arrives after this node started, then succeed."""

    def __init__(self, name: str, params: WaitForEventParams) -> None:
        super().__init__(name)
        self.params = params
        self._view: EventView | None = None
        self._cursor = 0
        self._start_s = 0.0
        self._names = (params.event,)
        if params.payload_to:
            self._bb = self.attach_blackboard_client(name=name)
            self._bb.register_key(params.payload_to, access=py_trees.common.Access.WRITE)

    def setup(self, **kwargs: Any) -> None:
        """Take the event view from the context."""
        self._view = context_from_kwargs(kwargs, self.name).events

    def initialise(self) -> None:
        """Only events delivered from now on count."""
        view = view_after_setup(self, self._view)
        self._cursor = view.tick_cursor()
        self._start_s = view.now_s()

    def update(self) -> Status:
        """Succeed on the event, fail on the timeout, run otherwise."""
        view = view_after_setup(self, self._view)
        for event in view.events_after(self._cursor, self._names):
            if self.params.sources and event.source not in self.params.sources:
                continue
            if self.params.payload_to:
                self._bb.set(self.params.payload_to, dict(event.payload))
            self.feedback_message = f"'{event.name}' from {event.source} at {event.stamp_s:.3f} s"
            return Status.SUCCESS
        self._cursor = view.cursor()
        waited = view.now_s() - self._start_s
        if self.params.timeout_s is not None and waited >= self.params.timeout_s:
            self.feedback_message = f"no '{self.params.event}' within {self.params.timeout_s} s"
            return Status.FAILURE
        self.feedback_later("waiting for '{}' ({:.2f} s)", self.params.event, waited)
        return Status.RUNNING


class EventReceivedParams(BaseModel):
    """Parameters of ``event_received``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    event: str = Field(..., min_length=1, description="event name, e.g. pause, exit")
    latch: bool = Field(False, description="once received, keep succeeding for the rest of the run")


@register_leaf("event_received", EventReceivedParams, category="core")
class EventReceived(py_trees.behaviour.Behaviour):
    """Succeed if the named event was delivered since this node's previous tick, else fail.

    When the node is (re)started after its parent halted or reset it, only events delivered
    for the current tick count, so an old event does not fire a branch reached later.
    """

    def __init__(self, name: str, params: EventReceivedParams) -> None:
        super().__init__(name)
        self.params = params
        self._view: EventView | None = None
        self._cursor = 0
        self._latched = False
        self._names = (params.event,)

    def setup(self, **kwargs: Any) -> None:
        """Take the event view."""
        self._view = context_from_kwargs(kwargs, self.name).events
        self._latched = False

    def initialise(self) -> None:
        """After a reset (status INVALID), count only events delivered for this tick."""
        if self.status is Status.INVALID:
            self._cursor = view_after_setup(self, self._view).tick_cursor()

    def update(self) -> Status:
        """Success on a new event of the name (or when latched), failure otherwise."""
        view = view_after_setup(self, self._view)
        fresh = view.events_after(self._cursor, self._names)
        self._cursor = view.cursor()
        if fresh:
            self._latched = self.params.latch
            self.feedback_message = f"'{self.params.event}' at {fresh[-1].stamp_s:.3f} s"
            return Status.SUCCESS
        if self._latched:
            return Status.SUCCESS
        self.feedback_message = f"no new '{self.params.event}'"
        return Status.FAILURE
