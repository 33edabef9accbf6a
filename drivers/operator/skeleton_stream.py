"""Live skeleton stream: frames in the recorded JSON-lines format read from a pipe as they come.

The MediaPipe adapter writes to stdout; ``SkeletonStreamSource(process.stdout)`` reads it in a
daemon thread and hands the frames to the tick loop on ``read``, re-stamped on the run's clock
(the first frame is stamped with the run time at which it is first read; later frames keep their
spacing). A network source (zenoh, later) has the same shape: a thread that receives, a queue,
and a non-blocking ``read``.
"""

from __future__ import annotations

import json
import threading
from typing import IO

from ambidex.errors import DriverError
from drivers.interfaces import SkeletonFrame
from drivers.operator.line_reader import LineReader
from drivers.operator.skeleton_file import FORMAT_NAME, frame_from_record


class SkeletonStreamSource:
    """A ``SkeletonSource`` over a text stream of JSON lines.

    Args:
        stream: the pipe or file to read.
        tracker: joint table; by default the stream's header names it (else ``canonical``).
    """

    def __init__(self, stream: IO[str], tracker: str | None = None) -> None:
        self._tracker = tracker
        self._table = tracker
        self._lock = threading.Lock()
        self._queue: list[SkeletonFrame] = []
        self.errors: list[str] = []
        self._offset_s: float | None = None
        self.reader = LineReader(stream, self._handle, "skeleton-stream")

    def _handle(self, number: int, line: str) -> None:
        try:
            record = json.loads(line) if line.strip() else None
            if isinstance(record, dict) and record.get("format") == FORMAT_NAME:
                self._table = self._tracker or str(record.get("tracker", "canonical"))
                return
            if not isinstance(record, dict):
                return
            frame = frame_from_record(record, self._table or "canonical", f"stream:{number}")
        except (json.JSONDecodeError, DriverError) as e:
            with self._lock:
                self.errors.append(f"stream:{number}: {e}")
            return
        if frame is not None:
            with self._lock:
                self._queue.append(frame)

    def wait_for_lines(self, count: int, timeout_s: float) -> bool:
        """Block until ``count`` lines were read (or the stream ended); True if they were."""
        return self.reader.wait_for_lines(count, timeout_s)

    def read(self, now_s: float) -> list[SkeletonFrame]:
        """Every frame received since the last call, stamped on the run's clock (<= ``now_s``)."""
        with self._lock:
            frames, self._queue = self._queue, []
        if frames and self._offset_s is None:
            self._offset_s = now_s - frames[0].stamp_s
        offset = self._offset_s or 0.0
        return [
            SkeletonFrame(min(now_s, f.stamp_s + offset), f.joints_m, f.confidence) for f in frames
        ]
