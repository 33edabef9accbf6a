"""Typed operator events and continuous commands, shared by sources, executive and leaves.

An ``Event`` is something that happens once (a gesture, an EMG class change, a key press, a
scripted timeline entry). A ``Command`` is the latest value of a continuous signal (the desired
box pose from the operator's hands). Both are stamped with their source and the simulated or wall
time at which they were produced, in seconds on the run's clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol


@dataclass(frozen=True)
class Event:
    """A discrete operator or system event.

    Attributes:
        name: what happened, e.g. ``"start"``, ``"pause"``, ``"grasp"``, ``"adjust"``.
        source: who produced it, e.g. ``"gesture"``, ``"emg"``, ``"timeline"``, ``"keyboard"``.
        stamp_s: time on the run's clock [s].
        payload: free-form, JSON-serialisable details (confidence, direction, step size...).
    """

    name: str
    source: str
    stamp_s: float
    payload: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Command:
    """The latest value of a continuous operator command.

    Attributes:
        name: the command channel, e.g. ``"box_pose"``.
        source: who produced it.
        stamp_s: time on the run's clock [s].
        value: the value; for poses a 4x4 homogeneous matrix in the world frame [m].
    """

    name: str
    source: str
    stamp_s: float
    value: Any


class EventSink(Protocol):
    """Anything events and commands can be published to (the executive's event bus)."""

    def publish_event(self, event: Event) -> None:
        """Queue an event for delivery before the next tick."""

    def publish_command(self, command: Command) -> None:
        """Replace the latest value of a command channel before the next tick."""


class EventSource(Protocol):
    """Anything that produces events and commands as the run's clock advances.

    The runner calls ``poll`` once before every tick with the current time; a source publishes
    everything it produced up to ``now_s`` into the sink. Sources that run in their own thread or
    process buffer what arrives and publish it on ``poll`` so delivery stays ordered.
    """

    def poll(self, now_s: float, sink: EventSink) -> None:
        """Publish every event and command produced up to ``now_s`` [s]."""
