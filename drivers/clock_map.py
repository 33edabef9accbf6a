"""A free-running world's clock mapped onto the executive's run clock (real time).

Used by the zenoh world (``--realtime``) and the Robot Raconteur world, whose servo loops run
on the robot's clock. A ``--realtime`` world free-runs from the moment ``ambidex serve`` starts,
so its stamps (of statuses, monitor reports, trips, measurements, camera frames) are seconds
ahead of the run's clock, and drift from it when either side falls behind the wall clock.
Leaves compare stamps with the run's time (``status.stamp_s > started_s``: "a servo step since I
started"; guards: "evaluated since the previous tick"), so the world hands out stamps on the
run's clock.

Each real-time ``step`` reply is an anchor: reply ``k`` says the world's time was ``W_k`` when the
executive finished tick ``k``, whose successor ticks at run time ``t_{k+1}``. A servo step
stamped in ``(W_{k-1}, W_k]`` ran while the executive worked on tick ``k``, so it maps linearly
into ``(t_k, t_{k+1}]``::

    world  ... W_{k-1} ----- w ----- W_k ...       run  ... t_k ----- m ----- t_{k+1} ...

Properties the leaves rely on: the map is monotonic (a later step never maps earlier); a step
after the latest anchor (a reply within a tick already shows it) maps to the latest anchor's run
time, never past it, so "stamp > the tick's time" means "stepped since this tick began" exactly as
in lock-step; a stamp before the first anchor maps by a constant offset (setup time). The world
guarantees that consecutive anchors differ (its ``step`` waits for at least one servo step), so
a monitor the world stopped evaluating looks stale, never fresh.
"""

from __future__ import annotations

import bisect
import math
from collections import deque

KEEP_ANCHORS = 4096
"""Anchors kept (41 s of ticks at 100 Hz); older stamps map by the oldest anchor's offset."""


class WorldClockMap:
    """Maps world stamps [s] to run time [s] by the anchors of the ``step`` replies."""

    def __init__(self, keep: int = KEEP_ANCHORS) -> None:
        self._world: deque[float] = deque(maxlen=keep)
        self._run: deque[float] = deque(maxlen=keep)

    def anchor(self, world_s: float, run_s: float) -> None:
        """Record that the world's clock read ``world_s`` when the run's next tick was due at
        ``run_s``; anchors that do not advance both clocks are ignored."""
        if self._world and not (world_s > self._world[-1] and run_s > self._run[-1]):
            return
        self._world.append(world_s)
        self._run.append(run_s)

    @property
    def anchored(self) -> bool:
        """Whether any anchor is known (before the first ``step``: no)."""
        return bool(self._world)

    def to_run(self, world_s: float) -> float:
        """The run time of world stamp ``world_s`` (NaN stays NaN; without anchors: unchanged)."""
        if math.isnan(world_s) or not self._world:
            return world_s
        w, r = self._world, self._run
        if world_s >= w[-1]:
            return r[-1]
        if world_s <= w[0]:
            return r[0] - (w[0] - world_s)
        k = bisect.bisect_left(w, world_s)  # w[k-1] < world_s <= w[k]
        w0, w1, r0, r1 = w[k - 1], w[k], r[k - 1], r[k]
        return r0 + (r1 - r0) * (world_s - w0) / (w1 - w0)
