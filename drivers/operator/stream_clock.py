"""Maps a sending process's timestamps onto the run's clock, for sources fed from outside.

A live source (a tracker on a pipe today, a zenoh topic later) stamps what it sends with its own
clock. On the run's clock each item is placed at ``source stamp + offset``, keeping the sender's
spacing; the offset is the least ``arrival - source stamp`` seen so far (the fastest delivery is
the best estimate of the clocks' difference), with arrival the run time at which the tick loop
drained the item. Stamps come out non-decreasing and never later than the current run time.

Limitations: the run's clock must advance at the sender's rate (a ``--realtime`` run); a sender
whose clock runs slower than the run's makes the mapped stamps lag by the drift.
"""

from __future__ import annotations

from collections.abc import Sequence


class StreamClock:
    """Source stamps -> run-clock stamps (see the module docstring)."""

    def __init__(self) -> None:
        self.offset_s: float | None = None
        self._last_s = float("-inf")

    def map(self, now_s: float, stamps_s: Sequence[float]) -> list[float]:
        """Run-clock stamps [s] of items drained at ``now_s`` with source stamps ``stamps_s``."""
        if not stamps_s:
            return []
        lowest = now_s - max(stamps_s)
        self.offset_s = lowest if self.offset_s is None else min(self.offset_s, lowest)
        out: list[float] = []
        for stamp_s in stamps_s:
            self._last_s = min(now_s, max(self._last_s, stamp_s + self.offset_s))
            out.append(self._last_s)
        return out
