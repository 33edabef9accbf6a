"""Keyboard event source for ``--realtime`` debugging: one event per line typed on stdin.

A line is an event name followed by optional ``key=value`` payload entries (values parsed as JSON
where they can be, else kept as text), e.g. ``start``, ``adjust direction=-1``,
``grasp confidence=0.9``. Shorthands: ``+`` and ``-`` alone are ``adjust`` with direction +1 / -1,
and a ``+`` or ``-`` token after a name sets its direction. Lines are read in a daemon thread so
the tick loop never blocks; ``poll`` publishes them stamped with the run's clock on arrival.
"""

from __future__ import annotations

import json
import sys
from typing import IO, Any

from ambidex.errors import DriverError
from ambidex.events import Event, EventSink
from drivers.operator.line_reader import LineFedSource


def parse_line(line: str) -> tuple[str, dict[str, Any]] | None:
    """Event name and payload of one typed line, or None for a blank line or a comment."""
    tokens = line.strip().split()
    if not tokens or tokens[0].startswith("#"):
        return None
    if tokens[0] in ("+", "-"):
        tokens = ["adjust", *tokens]
    name = tokens[0]
    payload: dict[str, Any] = {}
    for token in tokens[1:]:
        if token in ("+", "-"):
            payload["direction"] = 1 if token == "+" else -1
            continue
        key, sep, raw = token.partition("=")
        if not sep or not key:
            raise DriverError(f"keyboard: cannot read '{token}' in '{line.strip()}'; use key=value")
        try:
            payload[key] = json.loads(raw)
        except json.JSONDecodeError:
            payload[key] = raw
    return name, payload


class KeyboardEventSource(LineFedSource[tuple[str, dict[str, Any]]]):
    """An ``EventSource`` reading event lines from a text stream (stdin by default).

    A context manager: leaving it stops the reader (``LineFedSource``). On stdin the reader
    thread is not joined, since an interactive terminal never ends its stream.

    Args:
        stream: where lines come from; a pipe or file in tests.
        source_name: the ``source`` stamped on events.
    """

    def __init__(self, stream: IO[str] | None = None, source_name: str = "keyboard") -> None:
        self.source_name = source_name
        if stream is None:
            super().__init__(sys.stdin, "keyboard-events", join_timeout_s=0.0)
        else:
            super().__init__(stream, "keyboard-events")

    def parse(self, number: int, line: str) -> tuple[str, dict[str, Any]] | None:
        """Event name and payload of line ``number``; DriverError naming the line if bad."""
        try:
            return parse_line(line)
        except DriverError as e:
            raise DriverError(f"line {number}: {e}") from e

    def poll(self, now_s: float, sink: EventSink) -> None:
        """Publish every line read since the last poll as an event stamped ``now_s``.

        Keys are pressed by a person watching the run, so the arrival time is the event's time.
        """
        for name, payload in self.inbox.drain():
            sink.publish_event(Event(name, self.source_name, now_s, payload))
