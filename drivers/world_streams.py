"""The operator-stream accessors of a world that carries none (``drivers.interfaces.World``).

The MuJoCo, Robot Raconteur and zenoh-served worlds all inherit :class:`NoOperatorStreams`:
none of them produces skeleton frames, EMG or events of its own. The operator's streams come
from the run's timeline (``--events``) and the sources it names (``drivers.sources``), which the
runner adds to the event bus beside the world's (none).
"""

from __future__ import annotations

from collections.abc import Sequence

from ambidex.events import EventSource
from drivers.interfaces import EmgSource, SkeletonSource


class NoOperatorStreams:
    """Base of a world with no skeleton stream, no EMG stream and no event sources."""

    @property
    def skeleton(self) -> SkeletonSource | None:
        """None: the world has no skeleton tracker (timelines add skeleton sources)."""
        return None

    @property
    def emg(self) -> EmgSource | None:
        """None: the world has no EMG stream (timelines add EMG sources)."""
        return None

    @property
    def event_sources(self) -> Sequence[EventSource]:
        """Empty: the world contributes no events to the bus."""
        return ()
