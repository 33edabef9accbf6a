"""Event source running the EMG chain (envelope -> 0.5 s classifier -> once per contraction).

Weak flexion publishes ``adjust`` with ``direction`` +1, weak extension ``adjust`` with -1, strong
flexion ``grasp``; the payload also carries ``emg_class``, ``confidence``, the window's mean
envelope per channel (``levels``) and its span (``window_s``). Events are stamped at the end of
the window (or confirmation span) that decided them.

Contract of the ``EmgSource`` it reads, which a source fed from another process (a zenoh
subscriber, later) must meet as the scripted and recorded ones do:

- ``read(now_s)`` does not block: it returns the chunks received since the last call, oldest
  first, buffered by the receiving thread (``drivers.operator.inbox.Inbox``).
- Chunks are stamped on the run's clock: the stamp of a chunk is the time of its first sample.
  A remote source maps the sender's clock once (``drivers.operator.stream_clock.StreamClock``)
  and then stamps each chunk ``first stamp + samples so far / rate``, so that contiguous samples
  stay contiguous whatever the network does to the delivery times.
- Every chunk of a stream has the same rate and channel names; any chunk size is fine.
- Samples are not repeated. A chunk that starts more than half a sample after the previous one
  ended (lost packets) restarts the chain there (envelope from silence, a new window grid) and
  counts in ``gaps``; samples that start before the previous chunk ended (a duplicate or a
  reordered chunk) are dropped and counted in ``dropped_samples``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from ambidex.errors import DriverError
from ambidex.events import Event, EventSink
from drivers.interfaces import EmgChunk, EmgSource
from skills.operator.emg_calibration import EmgThresholds
from skills.operator.emg_classes import event_for_class
from skills.operator.emg_classifier import (
    EmgClassifier,
    EmgClassifierParams,
    EmgEventFilter,
    EmgWindow,
)
from skills.operator.emg_envelope import EmgEnvelope, EmgEnvelopeParams

WINDOW_HISTORY = 7200
"""Decided windows kept for inspection (``EmgEventSource.windows``): an hour of 0.5 s windows."""


@dataclass
class _Chain:
    """The processing chain of one stream, fixed by its first chunk."""

    rate_hz: float
    channels: tuple[str, ...]
    columns: list[int]
    envelope: EmgEnvelope
    classifier: EmgClassifier
    next_stamp_s: float


class EmgEventSource:
    """An ``EventSource`` over an ``EmgSource`` (contract in the module docstring).

    Args:
        emg: the sample stream (two channels; named channels are matched to the thresholds').
        thresholds: the operator's calibration.
        envelope: envelope chain settings; the rate is taken from the stream.
        classifier: window settings; the rate is taken from the stream.
        source_name: the ``source`` stamped on events.
    """

    def __init__(
        self,
        emg: EmgSource,
        thresholds: EmgThresholds,
        envelope: EmgEnvelopeParams | None = None,
        classifier: EmgClassifierParams | None = None,
        source_name: str = "emg",
    ) -> None:
        self.emg = emg
        self.thresholds = thresholds
        self._envelope_params = envelope or EmgEnvelopeParams()
        self._classifier_params = classifier or EmgClassifierParams()
        self._chain: _Chain | None = None
        self._filter = EmgEventFilter()
        self.source_name = source_name
        self.windows: deque[EmgWindow] = deque(maxlen=WINDOW_HISTORY)
        self.gaps = 0
        self.dropped_samples = 0

    def _start(self, chunk: EmgChunk) -> _Chain:
        wanted = self.thresholds.channels
        if all(c in chunk.channels for c in wanted):
            columns = [chunk.channels.index(c) for c in wanted]
        elif len(chunk.channels) >= 2:
            columns = [0, 1]
        else:
            raise DriverError(
                f"EMG stream has channels {chunk.channels}; need two (flexor, extensor)"
            )
        envelope = EmgEnvelope(2, replace(self._envelope_params, rate_hz=chunk.rate_hz))
        classifier = EmgClassifier(
            self.thresholds, replace(self._classifier_params, rate_hz=chunk.rate_hz)
        )
        return _Chain(chunk.rate_hz, chunk.channels, columns, envelope, classifier, chunk.stamp_s)

    def _samples(self, chain: _Chain, chunk: EmgChunk) -> tuple[np.ndarray, float]:
        """The chunk's new samples and the time of the first, after the contiguity checks."""
        if chunk.rate_hz != chain.rate_hz or chunk.channels != chain.channels:
            raise DriverError(
                f"EMG stream changed from {chain.rate_hz} Hz {chain.channels} to "
                f"{chunk.rate_hz} Hz {chunk.channels}"
            )
        x = np.asarray(chunk.samples, dtype=float)[:, chain.columns]
        late_by = round((chunk.stamp_s - chain.next_stamp_s) * chain.rate_hz)
        if late_by > 0:
            self.gaps += 1
            chain.envelope.reset()
            chain.classifier.reset()
            return x, chunk.stamp_s
        skip = min(-late_by, x.shape[0])
        self.dropped_samples += skip
        return x[skip:], chain.next_stamp_s

    def poll(self, now_s: float, sink: EventSink) -> None:
        """Process every sample due up to ``now_s`` and publish the commands it decided."""
        for chunk in self.emg.read(now_s):
            if self._chain is None:
                self._chain = self._start(chunk)
            chain = self._chain
            x, stamp_s = self._samples(chain, chunk)
            if x.shape[0] == 0:
                continue
            chain.next_stamp_s = stamp_s + x.shape[0] / chain.rate_hz
            for window in chain.classifier.update(chain.envelope.process(x), stamp_s):
                self.windows.append(window)
                self._publish(window, sink)

    def _publish(self, window: EmgWindow, sink: EventSink) -> None:
        emg_class = self._filter.update(window)
        named = None if emg_class is None else event_for_class(emg_class)
        if named is None:
            return
        name, payload = named
        payload |= {
            "confidence": window.confidence,
            "levels": [float(v) for v in window.mean_levels],
            "window_s": [window.start_s, window.end_s],
        }
        sink.publish_event(Event(name, self.source_name, window.end_s, payload))
