"""Wall-time stopwatch of the perception pipelines: one lap per stage, in milliseconds."""

from __future__ import annotations

import time


class StageTimer:
    """Times consecutive pipeline stages from its creation on.

    Attributes:
        stages_ms: wall time of each finished stage by name [ms], in the order they ran.
    """

    def __init__(self) -> None:
        self.stages_ms: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, stage: str) -> None:
        """Close ``stage``: the time since the previous lap (or the start) [ms]."""
        now = time.perf_counter()
        self.stages_ms[stage] = (now - self._t) * 1e3
        self._t = now
