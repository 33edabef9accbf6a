"""Event source running the EMG chain (envelope -> contraction detector -> one command each).

Weak flexion publishes ``adjust`` with ``direction`` +1, weak extension ``adjust`` with -1, strong
flexion ``grasp`` (``skills.operator.emg_contraction`` says when: a grasp as soon as strong is
held, a weak command when its contraction ends); the payload also carries ``emg_class``,
``confidence``, the contraction's mean envelope per channel (``levels``), its onset
(``onset_s``) and the span from onset to decision (``window_s``). Events are stamped when
decided.

Contract of the ``EmgSource`` it reads, which a source fed from another process (a zenoh
subscriber, later) must meet as the scripted and recorded ones do:

- ``read(now_s)`` does not block: it returns the chunks received since the last call, oldest
  first, buffered by the receiving thread (``drivers.operator.inbox.Inbox``).
- Chunks are stamped on the run's clock: the stamp of a chunk is the time of its first sample.
  A remote source maps the sender's clock once (``drivers.operator.stream_clock.StreamClock``)
  and then stamps each chunk ``first stamp + samples so far / rate``, so that contiguous samples
  stay contiguous whatever the network does to the delivery times.
- Every chunk of a stream has the same rate and channel names; the thresholds' channels
  (flexor, extensor) are taken from it by name. Any chunk size is fine.
- Samples are not repeated. A chunk that starts more than half a sample after the previous one
  ended (lost packets) restarts the chain there (envelope from silence, no contraction in
  progress) and counts in ``gaps``; samples that start before the previous chunk ended (a
  duplicate or a reordered chunk) are dropped and counted in ``dropped_samples``.
- A sample that is not finite (NaN, inf: a dropped-out electrode) cannot be filtered: the
  chunk's samples up to and including it are dropped, the chain restarts after it, and they
  count in ``invalid_samples`` (logged); events go on with the next good samples.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from ambidex.errors import AmbidexError, DriverError
from ambidex.events import Event, EventSink
from drivers.interfaces import EmgChunk, EmgSource
from skills.operator.emg_calibration import EmgThresholds
from skills.operator.emg_classes import event_for_class
from skills.operator.emg_contraction import (
    ContractionCommand,
    ContractionDetector,
    ContractionParams,
)
from skills.operator.emg_envelope import EmgEnvelope, EmgEnvelopeParams
from skills.operator.faults import OPERATOR_FAULT, fault_payload

logger = logging.getLogger(__name__)

COMMAND_HISTORY = 1000
"""Decided commands kept for inspection (``EmgEventSource.commands``)."""


@dataclass
class _Chain:
    """The processing chain of one stream, fixed by its first chunk."""

    rate_hz: float
    channels: tuple[str, ...]
    columns: list[int]  # the stream's columns of (flexor, extensor)
    envelope: EmgEnvelope
    detector: ContractionDetector
    next_stamp_s: float


class EmgEventSource:
    """An ``EventSource`` over an ``EmgSource`` (contract in the module docstring).

    Args:
        emg: the sample stream; its channels named as the thresholds' are used.
        thresholds: the operator's calibration.
        envelope: envelope chain settings; the rate is taken from the stream.
        detector: contraction settings; the rate is taken from the stream.
        source_name: the ``source`` stamped on events.
    """

    def __init__(
        self,
        emg: EmgSource,
        thresholds: EmgThresholds,
        envelope: EmgEnvelopeParams | None = None,
        detector: ContractionParams | None = None,
        source_name: str = "emg",
    ) -> None:
        self.emg = emg
        self.thresholds = thresholds
        self._envelope_params = envelope or EmgEnvelopeParams()
        self._detector_params = detector or ContractionParams()
        self._chain: _Chain | None = None
        # the chain is built on the first chunk, in a tick: its compiled kernels load now
        from skills.operator.emg_smoothing import warm_up

        warm_up()
        self.source_name = source_name
        self.commands: list[ContractionCommand] = []
        self.gaps = 0
        self.dropped_samples = 0
        self.invalid_samples = 0
        self.fault: str | None = None

    @property
    def contractions(self) -> int:
        """Contractions seen so far (onsets)."""
        return 0 if self._chain is None else self._chain.detector.contractions

    def _start(self, chunk: EmgChunk) -> _Chain:
        wanted = self.thresholds.channels
        missing = [c for c in wanted if c not in chunk.channels]
        if missing:
            raise DriverError(
                f"EMG stream has channels {list(chunk.channels)}, none named {missing}; the "
                f"calibration is for {list(wanted)} (name the stream's channels so)"
            )
        columns = [chunk.channels.index(c) for c in wanted]
        try:
            envelope = EmgEnvelope(2, replace(self._envelope_params, rate_hz=chunk.rate_hz))
            detector = ContractionDetector(
                self.thresholds, replace(self._detector_params, rate_hz=chunk.rate_hz)
            )
        except AmbidexError as e:
            raise DriverError(f"EMG stream at {chunk.rate_hz} Hz: {e}") from e
        return _Chain(chunk.rate_hz, chunk.channels, columns, envelope, detector, chunk.stamp_s)

    def _samples(self, chain: _Chain, chunk: EmgChunk) -> tuple[np.ndarray, float]:
        """The chunk's new samples and the time of the first, after the contiguity checks."""
        if chunk.rate_hz != chain.rate_hz or chunk.channels != chain.channels:
            raise DriverError(
                f"EMG stream changed from {chain.rate_hz} Hz {chain.channels} to "
                f"{chunk.rate_hz} Hz {chunk.channels}"
            )
        x = np.asarray(chunk.samples, dtype=float)
        if x.ndim != 2 or x.shape[1] != len(chain.channels):
            raise DriverError(
                f"EMG chunk of shape {x.shape} for {len(chain.channels)} channels {chain.channels}"
            )
        if chain.columns != [0, 1] or x.shape[1] != 2:  # no copy when already in order
            x = x[:, chain.columns]
        late_by = round((chunk.stamp_s - chain.next_stamp_s) * chain.rate_hz)
        if late_by > 0:
            self.gaps += 1
            self._restart(chain)
            return x, chunk.stamp_s
        skip = min(-late_by, x.shape[0])
        self.dropped_samples += skip
        return x[skip:], chain.next_stamp_s

    def _restart(self, chain: _Chain) -> None:
        chain.envelope.reset()
        chain.detector.reset()

    def poll(self, now_s: float, sink: EventSink) -> None:
        """Process every sample due up to ``now_s`` and publish the commands it decided.

        A stream that turns unusable (channels or rate change, wrong shape) is a fault: one
        ``operator_fault`` event (``skills.operator.faults``) and no more decoding.
        """
        if self.fault is not None:
            self.emg.read(now_s)  # keep draining the inbox
            return
        try:
            self._poll(now_s, sink)
        except AmbidexError as e:
            self.fault = str(e)
            logger.error("EMG source '%s' stopped: %s", self.source_name, e)
            sink.publish_event(
                Event(OPERATOR_FAULT, self.source_name, now_s, fault_payload("emg", self.fault))
            )

    def _poll(self, now_s: float, sink: EventSink) -> None:
        for chunk in self.emg.read(now_s):
            if self._chain is None:
                self._chain = self._start(chunk)
            chain = self._chain
            x, stamp_s = self._samples(chain, chunk)
            if x.shape[0] == 0:
                continue
            chain.next_stamp_s = stamp_s + x.shape[0] / chain.rate_hz
            finite = np.isfinite(x)
            bad = np.flatnonzero(~finite.all(axis=1)) if not finite.all() else None
            if bad is not None:
                cut = int(bad[-1]) + 1
                self.invalid_samples += cut
                logger.warning(
                    "EMG samples %d-%d at %.3f s are not finite; chain restarted after them",
                    0,
                    cut - 1,
                    stamp_s,
                )
                self._restart(chain)
                x, stamp_s = x[cut:], stamp_s + cut / chain.rate_hz
                if x.shape[0] == 0:
                    continue
            for command in chain.detector.update_raw(chain.envelope, x, stamp_s):
                self._publish(command, sink)

    def _publish(self, command: ContractionCommand, sink: EventSink) -> None:
        if len(self.commands) >= COMMAND_HISTORY:
            del self.commands[0]
        self.commands.append(command)
        named = event_for_class(command.emg_class)
        if named is None:
            return
        name, payload = named
        payload |= {
            "confidence": command.confidence,
            "levels": [float(v) for v in command.levels],
            "onset_s": command.onset_s,
            "window_s": [command.onset_s, command.stamp_s],
        }
        sink.publish_event(Event(name, self.source_name, command.stamp_s, payload))
