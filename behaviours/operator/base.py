"""Bases of the operator leaves: the context they take in ``setup``, and waiting for an event.

``EventWaitParams`` holds the parameters every event-waiting leaf shares (sources, least
confidence, timeout, where the payload goes); ``EventWaitLeaf`` applies the source and confidence
filters before asking the leaf whether an event is the awaited one.
"""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from ambidex.events import Event
from behaviours.context import EventView, MetricsSink, context_from_kwargs
from behaviours.feedback import DeferredFeedback
from behaviours.registry import bb_write
from skills.operator.faults import OPERATOR_FAULT, fault_message


class EventWaitParams(BaseModel):
    """Parameters shared by the leaves that wait for an operator event."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    sources: tuple[str, ...] = Field(
        (), description="accept only events from these sources (empty: any, e.g. keyboard too)"
    )
    min_confidence: float = Field(
        0.0, ge=0, le=1, description="least event confidence [0-1]; events without one pass"
    )
    timeout_s: float | None = Field(
        None, gt=0, description="fail after this long without the event [s]; none: wait forever"
    )
    payload_to: str = bb_write("", "blackboard key receiving the event's payload (empty: none)")

    def passes(self, event: Event) -> bool:
        """Whether ``event`` comes from an accepted source with enough confidence."""
        if self.sources and event.source not in self.sources:
            return False
        confidence = event.payload.get("confidence")
        return not (isinstance(confidence, int | float) and confidence < self.min_confidence)


class OperatorLeaf(DeferredFeedback, py_trees.behaviour.Behaviour):
    """A leaf that reads operator events and commands and reports metrics (no world needed).

    ``feedback_later`` (:class:`~behaviours.feedback.DeferredFeedback`) sets a feedback message
    that is formatted only when read."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self._view: EventView | None = None
        self._metrics: MetricsSink | None = None

    def setup(self, **kwargs: Any) -> None:
        """Take the event view and the metrics sink from the context."""
        ctx = context_from_kwargs(kwargs, self.name)
        self._view, self._metrics = ctx.events, ctx.metrics

    def events(self) -> EventView:
        """The event view; an error naming the node if it was ticked before ``setup``."""
        if self._view is None:
            raise BehaviourError(f"{self.name}: ticked before setup()")
        return self._view


class EventWaitLeaf(OperatorLeaf):
    """Runs until an accepted event arrives after it started (SUCCESS) or a timeout (FAILURE).

    Args:
        name: node name.
        params: the shared filters, timeout and payload key.
        names: event names to look at.
        wanted: what is awaited, for messages ("a gesture meaning 'start'").
        signal: the operator signal the leaf reads (``emg``, ``skeleton``): a fault event of
            that signal (``skills.operator.faults``) makes the leaf fail with its message.
    """

    def __init__(
        self,
        name: str,
        params: EventWaitParams,
        names: tuple[str, ...],
        wanted: str,
        signal: str | None = None,
    ) -> None:
        super().__init__(name)
        self._wait = params
        self._names = (*names, OPERATOR_FAULT) if signal is not None else names
        self._signal = signal
        self._wanted = wanted
        self._cursor = 0
        self._start_s = 0.0
        if params.payload_to:
            self._bb = self.attach_blackboard_client(name=name)
            self._bb.register_key(params.payload_to, access=py_trees.common.Access.WRITE)

    def accept(self, event: Event) -> dict[str, Any] | None:
        """The payload to keep if ``event`` (which passed the filters) is the awaited one."""
        raise NotImplementedError

    def initialise(self) -> None:
        """Only events delivered from now on count."""
        view = self.events()
        self._cursor = view.cursor()
        self._start_s = view.now_s()

    def update(self) -> Status:
        """Succeed on an accepted event, fail on the timeout, run otherwise."""
        view = self.events()
        for event in view.events_after(self._cursor, self._names):
            fault = (
                None
                if self._signal is None
                else fault_message(event.name, event.payload, self._signal)
            )
            if fault is not None:
                self.feedback_message = f"{self._signal} source '{event.source}' failed: {fault}"
                return Status.FAILURE
            payload = self.accept(event) if self._wait.passes(event) else None
            if payload is None:
                continue
            if self._wait.payload_to:
                self._bb.set(self._wait.payload_to, payload)
            self.feedback_message = (
                f"{self._wanted}: '{event.name}' from {event.source} at {event.stamp_s:.3f} s"
            )
            return Status.SUCCESS
        self._cursor = view.cursor()
        waited = view.now_s() - self._start_s
        timeout_s = self._wait.timeout_s
        if timeout_s is not None and waited >= timeout_s:
            self.feedback_message = f"no {self._wanted} within {timeout_s} s"
            return Status.FAILURE
        self.feedback_later("waiting for {} ({:.2f} s)", self._wanted, waited)
        return Status.RUNNING
