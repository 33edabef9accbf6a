"""``wait_for_emg`` leaf: run until the operator's EMG gives a chosen command class."""

from __future__ import annotations

from typing import Any, Literal

import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from behaviours.context import EventView, context_from_kwargs
from behaviours.registry import bb_write, register_leaf
from skills.operator.emg_classes import EmgClass, class_of_event

EMG_EVENT_NAMES = ("adjust", "grasp")


class WaitForEmgParams(BaseModel):
    """Parameters of ``wait_for_emg``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    emg_class: Literal["weak_flexion", "weak_extension", "strong_flexion", "any"] = Field(
        "strong_flexion", description="the command class to wait for (any: any contraction)"
    )
    sources: tuple[str, ...] = Field(
        (), description="accept only events from these sources (empty: any, e.g. keyboard too)"
    )
    min_confidence: float = Field(
        0.0, ge=0, le=1, description="least classifier confidence [0-1]; events without one pass"
    )
    timeout_s: float | None = Field(
        None, gt=0, description="fail after this long without the command [s]; none: forever"
    )
    payload_to: str = bb_write("", "blackboard key receiving the event's payload (empty: none)")


@register_leaf("wait_for_emg", WaitForEmgParams, category="operator")
class WaitForEmg(py_trees.behaviour.Behaviour):
    """Run until an EMG command (adjust or grasp) of the chosen class arrives, then succeed."""

    def __init__(self, name: str, params: WaitForEmgParams) -> None:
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
        """Only commands delivered from now on count."""
        view = self._events()
        self._cursor = view.cursor()
        self._start_s = view.now_s()

    def update(self) -> Status:
        """Succeed on a matching command, fail on the timeout, run otherwise."""
        view = self._events()
        p = self.params
        for event in view.events_after(self._cursor, EMG_EVENT_NAMES):
            if p.sources and event.source not in p.sources:
                continue
            emg_class = class_of_event(event.name, event.payload)
            if emg_class is None or emg_class == EmgClass.REST:
                continue
            if p.emg_class != "any" and emg_class != p.emg_class:
                continue
            confidence = event.payload.get("confidence")
            if isinstance(confidence, int | float) and confidence < p.min_confidence:
                continue
            if p.payload_to:
                self._bb.set(p.payload_to, dict(event.payload) | {"emg_class": emg_class.value})
            self.feedback_message = (
                f"{emg_class.value} from {event.source} at {event.stamp_s:.3f} s"
            )
            return Status.SUCCESS
        self._cursor = view.cursor()
        waited = view.now_s() - self._start_s
        if p.timeout_s is not None and waited >= p.timeout_s:
            self.feedback_message = f"no {p.emg_class} EMG command within {p.timeout_s} s"
            return Status.FAILURE
        self.feedback_message = f"waiting for {p.emg_class} EMG command ({waited:.2f} s)"
        return Status.RUNNING
