"""Synthetic EMG source: the seeded surface-EMG model of ``skills.operator.emg_synthesis``.

A scripted (fixed) activation profile is synthesised ``LOOKAHEAD_S`` at a time and handed out
in the per-tick chunks the executive reads: the model is the same per-sample arithmetic in any
chunking (streaming filters, sequential generator draws), so the samples are the ones a tick's
worth at a time would give, for a twentieth of the calls. A live profile (the closed-loop
operator appends keyframes as the run goes) is synthesised up to the tick only.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from drivers.interfaces import EmgChunk
from skills.operator.emg_calibration import EmgThresholds, calibrate_thresholds
from skills.operator.emg_classes import EmgClass
from skills.operator.emg_envelope import EmgEnvelope, EmgEnvelopeParams
from skills.operator.emg_synthesis import (
    ActivationProfile,
    EmgSynthesisParams,
    EmgSynthesizer,
    LiveActivationProfile,
)

LOOKAHEAD_S = 0.25
"""How far ahead a fixed profile is synthesised [s] (25 ticks of 10 ms)."""


class SyntheticEmgSource:
    """An ``EmgSource`` producing two-channel raw EMG [mV] for a scripted activation profile.

    Args:
        profile: commanded activation (flexor, extensor) over the run's time.
        params: the signal model.
        seed: seeds carrier, noise and hum phase.
        channels: channel names, flexor first.
        start_s: run time of the first sample [s].
    """

    def __init__(
        self,
        profile: ActivationProfile,
        params: EmgSynthesisParams | None = None,
        seed: int = 0,
        channels: tuple[str, str] = ("flexor", "extensor"),
        start_s: float = 0.0,
    ) -> None:
        self._synth = EmgSynthesizer(profile, params, seed, start_s)
        self.channels = channels
        self._ahead = 0 if isinstance(profile, LiveActivationProfile) else LOOKAHEAD_S
        self._buffer = np.zeros((0, 2))  # synthesised, not yet read: samples _read.._read+n
        self._read = 0

    @property
    def rate_hz(self) -> float:
        """Sampling rate [Hz]."""
        return self._synth.params.rate_hz

    def read(self, now_s: float) -> list[EmgChunk]:
        """One chunk with every sample up to ``now_s`` not yet read (none if no sample is due)."""
        synth = self._synth
        # the samples due: every one whose time is before now_s + 1e-12 (generate_until's rule)
        due = int(np.ceil((now_s + 1e-12 - synth.start_s) * synth.params.rate_hz - 1e-9))
        n = due - self._read
        if n <= 0:
            return []
        if n > self._buffer.shape[0]:
            more = synth.generate_until(now_s + 1e-12 + self._ahead)
            self._buffer = np.concatenate([self._buffer, more]) if self._buffer.size else more
        samples, self._buffer = self._buffer[:n], self._buffer[n:]
        first, self._read = self._read, self._read + n
        return [EmgChunk(synth.time_of(first), self.rate_hz, samples, self.channels)]


CALIBRATION_PROTOCOL: tuple[tuple[str, float], ...] = (
    ("rest", 3.0),
    ("weak_flexion", 3.0),
    ("pause", 2.0),
    ("strong_flexion", 3.0),
    ("pause", 2.0),
    ("weak_extension", 3.0),
    ("pause", 1.0),
)
"""The synthetic calibration session: segment name and length [s]; pauses are rest."""


def calibrate_synthetic(
    params: EmgSynthesisParams | None = None,
    seed: int = 0,
    operator: str = "synthetic",
    envelope: EmgEnvelopeParams | None = None,
) -> EmgThresholds:
    """Thresholds from a synthetic calibration session (``CALIBRATION_PROTOCOL``).

    The session uses its own seed, so signals used for calibration are never the ones decoded.
    """
    p = params or EmgSynthesisParams()
    schedule: list[tuple[float, EmgClass]] = []
    segments: dict[str, tuple[float, float]] = {}
    t = 0.0
    for name, length in CALIBRATION_PROTOCOL:
        emg_class = EmgClass.REST if name == "pause" else EmgClass(name)
        schedule.append((t, emg_class))
        if name != "pause":
            segments[name] = (t, t + length)
        t += length
    synth = EmgSynthesizer(ActivationProfile.from_classes(schedule), p, seed)
    raw = synth.generate(round(t * p.rate_hz))
    ep = envelope or EmgEnvelopeParams()
    env = EmgEnvelope(2, replace(ep, rate_hz=p.rate_hz)).process(raw)
    return calibrate_thresholds(env, p.rate_hz, segments, operator)
