"""Sources fed through text pipes (stdin, a tracker process): a reader thread and its inbox.

``LineReader`` calls a handler for every line of a stream on a daemon thread. ``LineFedSource``
is the base of the sources built on it (keyboard, live skeleton stream): it parses each line on
the reader thread into an ``Inbox`` that the tick loop drains without blocking, and it is a
context manager whose exit stops the delivery and joins the reader thread.

A reader blocked on a stream that never ends (an interactive stdin) cannot be interrupted from
Python: ``close`` stops delivery at once and the daemon thread ends with the stream's next line
or the process. A pipe from a child process ends when the child exits, and the join returns.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from types import TracebackType
from typing import IO, Generic, Self, TypeVar

from ambidex.errors import DriverError
from drivers.operator.inbox import MAX_ITEMS, Inbox

T = TypeVar("T")

JOIN_TIMEOUT_S = 1.0
"""How long ``close`` waits for the reader thread [s]: a pipe whose writer has gone ends within
milliseconds; a stream still open (stdin) would block forever and is left to the daemon thread."""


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
        self._closed = False
        self.error: str | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            for number, line in enumerate(iter(self._stream.readline, ""), start=1):
                with self._cond:
                    if self._closed:
                        break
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
        """The stream has ended (or the reader stopped after ``close``)."""
        with self._cond:
            return self._eof

    def close(self, timeout_s: float = JOIN_TIMEOUT_S) -> bool:
        """Stop handling lines and wait up to ``timeout_s`` for the thread; True if it ended."""
        with self._cond:
            self._closed = True
        self._thread.join(timeout=timeout_s)
        return not self._thread.is_alive()


class LineFedSource(Generic[T]):
    """Base of the sources that parse lines of a stream into an ``Inbox`` (context manager).

    Args:
        stream: the pipe or file to read.
        thread_name: names the reader thread (and its errors).
        max_items: inbox capacity (``Inbox``).
        join_timeout_s: how long ``close`` waits for the reader thread [s]; 0 for a stream
            that stays open (an interactive stdin).
    """

    def __init__(
        self,
        stream: IO[str],
        thread_name: str,
        max_items: int = MAX_ITEMS,
        join_timeout_s: float = JOIN_TIMEOUT_S,
    ) -> None:
        self.inbox: Inbox[T] = Inbox(max_items)
        self._join_timeout_s = join_timeout_s
        self.reader = LineReader(stream, self._handle, thread_name)

    def parse(self, number: int, line: str) -> T | None:
        """The item of one line, None to skip it; raises DriverError on a bad line."""
        raise NotImplementedError

    def _handle(self, number: int, line: str) -> None:
        try:
            item = self.parse(number, line)
        except DriverError as e:
            self.inbox.reject(str(e))
            return
        if item is not None:
            self.inbox.put(item)

    @property
    def errors(self) -> list[str]:
        """Messages of the lines that could not be parsed, oldest first."""
        return self.inbox.errors

    def wait_for_lines(self, count: int, timeout_s: float) -> bool:
        """Block until ``count`` lines were read in all (or the stream ended); True if they were."""
        return self.reader.wait_for_lines(count, timeout_s)

    def close(self) -> bool:
        """Stop reading; True if the reader thread has ended (see the module docstring)."""
        return self.reader.close(self._join_timeout_s)

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
