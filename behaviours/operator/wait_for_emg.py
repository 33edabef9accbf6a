"""``wait_for_emg`` leaf: run until the operator's EMG gives a chosen command class."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from ambidex.events import Event
from behaviours.operator.base import EventWaitLeaf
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
class WaitForEmg(EventWaitLeaf):
    """Run until an EMG command (adjust or grasp) of the chosen class arrives, then succeed."""

    def __init__(self, name: str, params: WaitForEmgParams) -> None:
        super().__init__(
            name,
            EMG_EVENT_NAMES,
            f"a {params.emg_class} EMG command",
            params.timeout_s,
            params.payload_to,
        )
        self.params = params

    def accept(self, event: Event) -> dict[str, Any] | None:
        """The payload, with the class, of a command of the wanted class."""
        p = self.params
        if p.sources and event.source not in p.sources:
            return None
        emg_class = class_of_event(event.name, event.payload)
        if emg_class is None or emg_class == EmgClass.REST:
            return None
        if p.emg_class != "any" and emg_class != p.emg_class:
            return None
        confidence = event.payload.get("confidence")
        if isinstance(confidence, int | float) and confidence < p.min_confidence:
            return None
        return dict(event.payload) | {"emg_class": emg_class.value}
