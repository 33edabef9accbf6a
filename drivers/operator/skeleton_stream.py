"""Live skeleton stream: frames in the recorded JSON-lines format read from a pipe as they come.

The MediaPipe adapter writes to stdout; ``SkeletonStreamSource(process.stdout)`` reads it in a
daemon thread into an inbox and hands the frames to the tick loop on ``read``, re-stamped on the
run's clock by a ``StreamClock`` (sender spacing kept, never in the future, non-decreasing). It
is a context manager (``LineFedSource``): leaving it stops the reader; end the producing process
first so that the pipe closes and the reader thread is joined.
"""

from __future__ import annotations

from typing import IO

from drivers.interfaces import SkeletonFrame
from drivers.operator.line_reader import LineFedSource
from drivers.operator.skeleton_file import FORMAT_NAME, frame_from_record, record_of_line
from drivers.operator.stream_clock import StreamClock


class SkeletonStreamSource(LineFedSource[SkeletonFrame]):
    """A ``SkeletonSource`` over a text stream of JSON lines.

    Args:
        stream: the pipe or file to read.
        tracker: joint table; by default the stream's header names it (else ``canonical``).
    """

    def __init__(self, stream: IO[str], tracker: str | None = None) -> None:
        self._tracker = tracker
        self._table = tracker
        self.clock = StreamClock()
        super().__init__(stream, "skeleton-stream")

    def parse(self, number: int, line: str) -> SkeletonFrame | None:
        """The frame of line ``number``; None for a header, a blank line or lost tracking."""
        where = f"stream:{number}"
        record = record_of_line(line, where)
        if record is None:
            return None
        if record.get("format") == FORMAT_NAME:
            self._table = self._tracker or str(record.get("tracker", "canonical"))
            return None
        return frame_from_record(record, self._table or "canonical", where)

    def read(self, now_s: float) -> list[SkeletonFrame]:
        """Every frame received since the last call, stamped on the run's clock (<= ``now_s``)."""
        frames = self.inbox.drain()
        stamps = self.clock.map(now_s, [f.stamp_s for f in frames])
        return [
            SkeletonFrame(s, f.joints_m, f.confidence) for s, f in zip(stamps, frames, strict=True)
        ]
