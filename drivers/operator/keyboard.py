"""Keyboard event source for ``--realtime`` debugging: one event per line typed on stdin.

A line is an event name followed by optional ``key=value`` payload entries (values parsed as JSON
where they can be, else kept as text), e.g. ``start``, ``adjust direction=-1``,
``grasp confidence=0.9``. Shorthands: ``+`` and ``-`` alone are ``adjust`` with direction +1 / -1,
and a ``+`` or ``-`` token after a name sets its direction. Lines are read in a daemon thread so
the tick loop never blocks; ``poll`` publishes them stamped with the run's clock.
"""

from __future__ import annotations

import json
import sys
import threading
from typing import IO, Any

from ambidex.errors import DriverError
from ambidex.events import Event, EventSink
from drivers.operator.line_reader import LineReader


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


class KeyboardEventSource:
    """An ``EventSource`` reading event lines from a text stream (stdin by default).

    Args:
        stream: where lines come from; a pipe or file in tests.
        source_name: the ``source`` stamped on events.
    """

    def __init__(self, stream: IO[str] | None = None, source_name: str = "keyboard") -> None:
        self.source_name = source_name
        self._lock = threading.Lock()
        self._pending: list[tuple[str, dict[str, Any]]] = []
        self.errors: list[str] = []
        self.reader = LineReader(
            stream if stream is not None else sys.stdin, self._handle, "keyboard-events"
        )

    def _handle(self, number: int, line: str) -> None:
        try:
            parsed = parse_line(line)
        except DriverError as e:
            with self._lock:
                self.errors.append(f"line {number}: {e}")
            return
        if parsed is not None:
            with self._lock:
                self._pending.append(parsed)

    def wait_for_lines(self, count: int, timeout_s: float) -> bool:
        """Block until ``count`` lines were read in all (or the stream ended); True if they were."""
        return self.reader.wait_for_lines(count, timeout_s)

    def poll(self, now_s: float, sink: EventSink) -> None:
        """Publish every line read since the last poll as an event stamped ``now_s``."""
        with self._lock:
            pending, self._pending = self._pending, []
        for name, payload in pending:
            sink.publish_event(Event(name, self.source_name, now_s, payload))
