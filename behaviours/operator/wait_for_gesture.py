"""``wait_for_gesture`` leaf: run until the operator makes a gesture that means ``event``."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from ambidex.events import Event
from behaviours.operator.base import EventWaitLeaf
from behaviours.registry import bb_write, register_leaf
from skills.operator.gestures import event_means, names_meaning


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
    """Whether ``event`` means ``params.event`` and satisfies the leaf's filter."""
    if not event_means(event.name, event.payload, params.event):
        return False
    if params.sources and event.source not in params.sources:
        return False
    if params.gesture and event.payload.get("gesture") != params.gesture:
        return False
    confidence = event.payload.get("confidence")
    return not (isinstance(confidence, int | float) and confidence < params.min_confidence)


@register_leaf("wait_for_gesture", WaitForGestureParams, category="operator")
class WaitForGesture(EventWaitLeaf):
    """Run until a gesture (or any source's event) with the wanted meaning arrives, then succeed."""

    def __init__(self, name: str, params: WaitForGestureParams) -> None:
        super().__init__(
            name,
            names_meaning(params.event),
            f"a gesture meaning '{params.event}'",
            params.timeout_s,
            params.payload_to,
        )
        self.params = params

    def accept(self, event: Event) -> dict[str, Any] | None:
        """The event's payload if it passes the filter."""
        return dict(event.payload) if accepts(self.params, event) else None
