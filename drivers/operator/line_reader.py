"""Background line reader for sources fed through pipes (stdin, a tracker process)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import IO


class LineReader:
    """Calls ``handle(line_number, line)`` for every line of ``stream`` in a daemon thread.

    ``handle`` runs on the reader thread; it should only parse and queue. ``wait_for_lines``
    lets a test wait for input without sleeping.
    """

    def __init__(self, stream: IO[str], handle: Callable[[int, str], None], name: str) -> None:
        self._stream = stream
        self._handle = handle
        self._cond = threading.Condition()
        self._lines = 0
        self._eof = False
        self.error: str | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            for number, line in enumerate(iter(self._stream.readline, ""), start=1):
                self._handle(number, line)
                with self._cond:
                    self._lines = number
                    self._cond.notify_all()
        except (OSError, ValueError) as e:  # closed or unreadable stream: same as its end
            self.error = f"{self._thread.name}: cannot read: {e}"
        with self._cond:
            self._eof = True
            self._cond.notify_all()

    def wait_for_lines(self, count: int, timeout_s: float) -> bool:
        """Block until ``count`` lines were handled (or the stream ended); True if they were."""
        with self._cond:
            self._cond.wait_for(lambda: self._lines >= count or self._eof, timeout=timeout_s)
            return self._lines >= count

    @property
    def at_eof(self) -> bool:
        """The stream has ended."""
        with self._cond:
            return self._eof
