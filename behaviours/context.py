"""What the executive hands every behaviour in ``setup(context=...)``.

Behaviours never open a simulator, a file or a network session themselves: they get the world
(drivers), the event view and the metrics sink here. ``world`` is None when a tree is only
validated or drawn, so ``__init__`` must not need it.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Any, Protocol

from ambidex.errors import BehaviourError
from ambidex.events import Command, Event
from drivers.interfaces import Arm, Camera, Gripper, World


class EventView(Protocol):
    """Read access to the events and commands the executive has delivered so far.

    Events are delivered in order before each tick. A leaf that waits for an event takes a
    ``cursor()`` in ``initialise`` and asks for the events after it in ``update``.
    """

    def now_s(self) -> float:
        """The run's clock [s]."""

    def cursor(self) -> int:
        """Position after the newest delivered event."""

    def tick_cursor(self) -> int:
        """Position before the events delivered for the current tick (``<= cursor()``).

        A leaf that starts on this tick takes ``tick_cursor()`` so that an event delivered
        just before its first tick still counts.
        """

    def events_after(self, cursor: int, names: Collection[str] | None = None) -> list[Event]:
        """Delivered events after ``cursor``, oldest first, optionally only those named."""

    def latest_command(self, name: str) -> Command | None:
        """The newest value of a command channel, or None if none arrived yet."""


class MetricsSink(Protocol):
    """Where leaves report task metrics for the run summary and the recording."""

    def report(self, name: str, value: Any) -> None:
        """Record a named metric value (JSON-serialisable); the last report wins in the summary."""

    def signal(self, name: str, value: Any) -> None:
        """Record a time-stamped signal sample (e.g. squeeze force) in the recording."""


@dataclass(frozen=True)
class LeafContext:
    """Everything a behaviour may use at run time.

    Attributes:
        world: the simulated or remote world, or None when only validating or drawing.
        events: delivered events and commands.
        metrics: the run's metrics sink.
    """

    world: World | None
    events: EventView
    metrics: MetricsSink

    def require_world(self, who: str) -> World:
        """The world, or an error naming the node that needed it."""
        if self.world is None:
            raise BehaviourError(f"{who}: needs a world (a scene) to run; pass --scene")
        return self.world

    def arm(self, name: str, who: str) -> Arm:
        """The arm (joint group) named ``name``, or an error listing the robot's arms."""
        arms = self.require_world(who).robot.arms
        if name not in arms:
            raise BehaviourError(f"{who}: robot has no arm '{name}'; arms: {sorted(arms)}")
        return arms[name]

    def gripper(self, name: str, who: str) -> Gripper:
        """The gripper named ``name``, or an error listing the robot's grippers."""
        grippers = self.require_world(who).robot.grippers
        if name not in grippers:
            raise BehaviourError(
                f"{who}: robot has no gripper '{name}'; grippers: {sorted(grippers)}"
            )
        return grippers[name]

    def camera(self, name: str, who: str) -> Camera:
        """The camera named ``name``, or an error listing the robot's cameras."""
        cameras = self.require_world(who).robot.cameras
        if name not in cameras:
            raise BehaviourError(f"{who}: robot has no camera '{name}'; cameras: {sorted(cameras)}")
        return cameras[name]


def context_from_kwargs(kwargs: dict[str, Any], who: str) -> LeafContext:
    """Fetch the ``context`` keyword that the executive passes to ``setup``."""
    ctx = kwargs.get("context")
    if not isinstance(ctx, LeafContext):
        raise BehaviourError(f"{who}: setup() needs context=LeafContext(...) from the executive")
    return ctx
