"""Event source running the EMG chain (envelope -> 0.5 s classifier -> once per contraction).

Weak flexion publishes ``adjust`` with ``direction`` +1, weak extension ``adjust`` with -1, strong
flexion ``grasp``; the payload also carries ``emg_class``, ``confidence``, the window's mean
envelope per channel (``levels``) and its span (``window_s``). Events are stamped at the end of
the window that decided them.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import numpy as np

from ambidex.errors import DriverError
from ambidex.events import Event, EventSink
from drivers.interfaces import EmgSource
from skills.operator.emg_calibration import EmgThresholds
from skills.operator.emg_classes import event_for_class
from skills.operator.emg_classifier import (
    EmgClassifier,
    EmgClassifierParams,
    EmgEventFilter,
    EmgWindow,
)
from skills.operator.emg_envelope import EmgEnvelope, EmgEnvelopeParams


class EmgEventSource:
    """An ``EventSource`` over an ``EmgSource``.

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
        self._envelope: EmgEnvelope | None = None
        self._classifier: EmgClassifier | None = None
        self._filter = EmgEventFilter()
        self._columns: list[int] | None = None
        self.source_name = source_name
        self.windows: deque[EmgWindow] = deque(maxlen=7200)

    def _start(
        self, rate_hz: float, channels: tuple[str, ...]
    ) -> tuple[EmgEnvelope, EmgClassifier]:
        ep, cp = self._envelope_params, self._classifier_params
        envelope = EmgEnvelope(2, replace(ep, rate_hz=rate_hz))
        classifier = EmgClassifier(self.thresholds, replace(cp, rate_hz=rate_hz))
        wanted = self.thresholds.channels
        if all(c in channels for c in wanted):
            self._columns = [channels.index(c) for c in wanted]
        elif len(channels) >= 2:
            self._columns = [0, 1]
        else:
            raise DriverError(f"EMG stream has channels {channels}; need two (flexor, extensor)")
        return envelope, classifier

    def poll(self, now_s: float, sink: EventSink) -> None:
        """Process every sample due up to ``now_s`` and publish the commands it decided."""
        for chunk in self.emg.read(now_s):
            if self._envelope is None or self._classifier is None:
                self._envelope, self._classifier = self._start(chunk.rate_hz, chunk.channels)
            x = np.asarray(chunk.samples, dtype=float)[:, self._columns]
            env = self._envelope.process(x)
            for window in self._classifier.update(env, chunk.stamp_s):
                self.windows.append(window)
                emg_class = self._filter.update(window)
                if emg_class is None:
                    continue
                named = event_for_class(emg_class)
                if named is None:
                    continue
                name, payload = named
                payload |= {
                    "confidence": window.confidence,
                    "levels": [float(v) for v in window.mean_levels],
                    "window_s": [window.start_s, window.end_s],
                }
                sink.publish_event(Event(name, self.source_name, window.end_s, payload))
