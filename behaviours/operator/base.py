"""Bases of the operator leaves: the context they take in ``setup``, and waiting for an event."""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status

from ambidex.errors import BehaviourError
from ambidex.events import Event
from behaviours.context import EventView, MetricsSink, context_from_kwargs


class OperatorLeaf(py_trees.behaviour.Behaviour):
    """A leaf that reads operator events and commands and reports metrics (no world needed)."""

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
        names: event names to look at.
        wanted: what is awaited, for messages ("a gesture meaning 'start'").
        timeout_s: fail after this long [s]; None waits forever.
        payload_to: blackboard key receiving the accepted event's payload ("" for none).
    """

    def __init__(
        self,
        name: str,
        names: tuple[str, ...],
        wanted: str,
        timeout_s: float | None,
        payload_to: str,
    ) -> None:
        super().__init__(name)
        self._names = names
        self._wanted = wanted
        self._timeout_s = timeout_s
        self._payload_to = payload_to
        self._cursor = 0
        self._start_s = 0.0
        if payload_to:
            self._bb = self.attach_blackboard_client(name=name)
            self._bb.register_key(payload_to, access=py_trees.common.Access.WRITE)

    def accept(self, event: Event) -> dict[str, Any] | None:
        """The payload to keep if ``event`` is the awaited one, else None."""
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
            payload = self.accept(event)
            if payload is None:
                continue
            if self._payload_to:
                self._bb.set(self._payload_to, payload)
            self.feedback_message = (
                f"{self._wanted}: '{event.name}' from {event.source} at {event.stamp_s:.3f} s"
            )
            return Status.SUCCESS
        self._cursor = view.cursor()
        waited = view.now_s() - self._start_s
        if self._timeout_s is not None and waited >= self._timeout_s:
            self.feedback_message = f"no {self._wanted} within {self._timeout_s} s"
            return Status.FAILURE
        self.feedback_message = f"waiting for {self._wanted} ({waited:.2f} s)"
        return Status.RUNNING
