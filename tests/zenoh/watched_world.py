"""A world with no arms whose process liveness is a real zenoh watcher, for driver-guard tests.

The runner builds its driver guard from ``world.liveness`` (``executive/driver_guard.py``); this
world gives it a ``LivelinessWatcher`` on a token the test holds and withdraws, and counts the
time it was advanced. Subclasses say what a step does once the watcher saw the world go.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Self

from ambidex.events import EventSource
from drivers.zenoh.liveliness import LivelinessWatcher


class WatchedWorld:
    """``drivers.interfaces.World`` without arms, named "w"; ``advance`` counts run time [s].

    Args:
        liveness: the watcher of the token that stands for the world's process.
    """

    name = "w"
    robot: Any = None
    skeleton = None
    emg = None
    ground_truth = None

    def __init__(self, liveness: LivelinessWatcher) -> None:
        self.liveness = liveness
        self.advanced_s = 0.0
        """Run time the world was advanced by [s]."""
        self.closed = False

    @property
    def event_sources(self) -> Sequence[EventSource]:
        return ()

    def now_s(self) -> float:
        return self.advanced_s

    def advance(self, duration_s: float) -> None:
        self.advanced_s += duration_s

    def keepalive(self) -> None:
        pass

    def close(self) -> None:
        self.closed = True

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
