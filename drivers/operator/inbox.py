"""Thread-safe inbox: what a reader or subscriber thread receives, drained by the tick loop.

A source whose data arrives on another thread (a pipe reader today, a zenoh subscriber callback
later) puts items here in arrival order; its ``read`` or ``poll`` drains them on the tick thread
without blocking. The inbox is bounded: when the tick loop falls behind, the oldest items are
dropped and counted rather than letting memory grow.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Generic, TypeVar

from ambidex.errors import DriverError

T = TypeVar("T")

MAX_ITEMS = 10_000
"""Default capacity: about 5 min of 30 Hz skeleton frames or 100 s of 10 ms EMG chunks, far more
than a tick loop that is running can leave undrained."""


class Inbox(Generic[T]):
    """FIFO of received items plus the messages of rejected ones.

    Args:
        max_items: capacity; beyond it the oldest item is dropped (``dropped`` counts them).
    """

    def __init__(self, max_items: int = MAX_ITEMS) -> None:
        if max_items < 1:
            raise DriverError(f"inbox capacity must be >= 1, got {max_items}")
        self._lock = threading.Lock()
        self._items: deque[T] = deque()
        self._max_items = max_items
        self._errors: list[str] = []
        self.dropped = 0

    def put(self, item: T) -> None:
        """Queue one item (any thread)."""
        with self._lock:
            if len(self._items) >= self._max_items:
                self._items.popleft()
                self.dropped += 1
            self._items.append(item)

    def reject(self, message: str) -> None:
        """Record why a received message could not be used (any thread)."""
        with self._lock:
            self._errors.append(message)

    def drain(self) -> list[T]:
        """Every queued item, oldest first; the inbox is empty afterwards."""
        with self._lock:
            items = list(self._items)
            self._items.clear()
        return items

    @property
    def errors(self) -> list[str]:
        """Messages of the rejected items, oldest first (a copy)."""
        with self._lock:
            return list(self._errors)
