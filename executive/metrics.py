"""Run metrics: the ``MetricsSink`` that leaves report task metrics and signals into.

``report(name, value)`` keeps the last value per name for ``summary.json``; ``signal(name,
value)`` records a time-stamped sample for the recording (``signals.jsonl``). For a leaf test::

    bus = EventBus()
    metrics = RunMetrics(clock=bus.now_s)
    ctx = LeafContext(world=None, events=bus, metrics=metrics)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class SignalSample:
    """One signal sample: name, time on the run's clock [s] and value (JSON-serialisable)."""

    name: str
    stamp_s: float
    value: Any


class RunMetrics:
    """Implements ``behaviours.context.MetricsSink``.

    Args:
        clock: returns the run's time [s] used to stamp signals; ``None`` stamps 0.0.
    """

    def __init__(self, clock: Callable[[], float] | None = None) -> None:
        self._clock = clock
        self._metrics: dict[str, Any] = {}
        self._signals: list[SignalSample] = []
        self._drained = 0

    def report(self, name: str, value: Any) -> None:
        """Record a named metric value; the last report wins in the summary."""
        self._metrics[name] = value

    def signal(self, name: str, value: Any) -> None:
        """Record a time-stamped signal sample."""
        stamp_s = self._clock() if self._clock is not None else 0.0
        self._signals.append(SignalSample(name, stamp_s, value))

    @property
    def metrics(self) -> dict[str, Any]:
        """Every reported metric, last value per name (a copy)."""
        return dict(self._metrics)

    def samples(self, name: str | None = None) -> list[SignalSample]:
        """Every recorded signal sample, oldest first, optionally only those named."""
        if name is None:
            return list(self._signals)
        return [s for s in self._signals if s.name == name]

    def drain(self) -> Sequence[SignalSample]:
        """Samples recorded since the previous ``drain`` (the recorder writes them out)."""
        if self._drained == len(self._signals):
            return ()  # the hot path: no allocation when nothing was signalled
        fresh = self._signals[self._drained :]
        self._drained = len(self._signals)
        return fresh
