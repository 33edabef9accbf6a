"""Event bus: queues operator events and commands, delivers them in order before each tick.

Sources (the timeline, gesture and EMG decoders, fault monitors) publish into the bus at any
time; the runner calls ``deliver(now_s)`` once before every tick, which moves everything queued
into the delivered log in publication order and mirrors it onto the py_trees blackboard:

- ``/events/last/<name>``: the newest delivered ``Event`` of that name,
- ``/events/count/<name>``: how many events of that name were delivered so far,
- ``/commands/<name>``: the newest value of command channel ``<name>`` (``Command.value``).

Leaves read the log through the ``behaviours.context.EventView`` methods (``cursor``,
``events_after``, ``latest_command``, ``now_s``). For a leaf test::

    bus = EventBus()
    bus.publish_event(Event("start", "test", 0.0))
    bus.deliver(0.0)
"""

from __future__ import annotations

from collections.abc import Collection

from py_trees.blackboard import Blackboard

from ambidex.events import Command, Event

EVENTS_LAST_PREFIX = "/events/last/"
EVENTS_COUNT_PREFIX = "/events/count/"
COMMANDS_PREFIX = "/commands/"


Delivery = tuple[Event | Command, ...]
"""What one ``deliver`` call moved: events and commands in publication order."""


class EventBus:
    """Ordered delivery of events and commands; implements ``EventSink`` and ``EventView``.

    Args:
        mirror_blackboard: write delivered events and commands onto the blackboard (see the
            module docstring). Turn off for tests that only use the ``EventView`` methods.
        start_s: the clock value before the first ``deliver`` [s].
    """

    def __init__(self, mirror_blackboard: bool = True, start_s: float = 0.0) -> None:
        self._mirror = mirror_blackboard
        self._now_s = start_s
        self._queue: list[Event | Command] = []
        self._events: list[Event] = []
        self._commands: dict[str, Command] = {}
        self._counts: dict[str, int] = {}
        self._tick_cursor = 0

    def publish_event(self, event: Event) -> None:
        """Queue an event for delivery before the next tick."""
        self._queue.append(event)

    def publish_command(self, command: Command) -> None:
        """Queue a new value of a command channel for delivery before the next tick."""
        self._queue.append(command)

    def deliver(self, now_s: float) -> Delivery:
        """Move every queued item into the delivered log, in order, and set the clock to ``now_s``.

        Returns:
            What was delivered (the recorder writes it to the run directory).
        """
        self._now_s = now_s
        self._tick_cursor = len(self._events)
        if not self._queue:
            return ()
        items = tuple(self._queue)
        self._queue.clear()
        for item in items:
            if isinstance(item, Event):
                self._events.append(item)
                count = self._counts.get(item.name, 0) + 1
                self._counts[item.name] = count
                if self._mirror:
                    Blackboard.set(EVENTS_LAST_PREFIX + item.name, item)
                    Blackboard.set(EVENTS_COUNT_PREFIX + item.name, count)
            else:
                self._commands[item.name] = item
                if self._mirror:
                    Blackboard.set(COMMANDS_PREFIX + item.name, item.value)
        return items

    def now_s(self) -> float:
        """The run's clock at the last delivery [s]."""
        return self._now_s

    def cursor(self) -> int:
        """Position after the newest delivered event."""
        return len(self._events)

    def tick_cursor(self) -> int:
        """Position before the events delivered by the latest ``deliver``."""
        return self._tick_cursor

    def events_after(self, cursor: int, names: Collection[str] | None = None) -> list[Event]:
        """Delivered events after ``cursor``, oldest first, optionally only those named."""
        newer = self._events[cursor:]
        if names is None:
            return newer
        return [e for e in newer if e.name in names]

    def latest_command(self, name: str) -> Command | None:
        """The newest delivered value of a command channel, or None if none arrived yet."""
        return self._commands.get(name)

    def pending(self) -> int:
        """How many items wait for the next ``deliver``."""
        return len(self._queue)
