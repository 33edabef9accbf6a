"""Streaming EMG envelope: low-pass below 500 Hz, full-wave rectification, 50 ms moving mean.

The chain is causal and keeps its filter state across calls, so feeding a recording in chunks of
any size gives the same envelope as feeding it whole. An optional high-pass (default 10 Hz)
removes electrode offset before rectification: the paper's amplifier is AC-coupled, raw ADC files
(OpenSignals) are not; set ``highpass_hz=None`` to run the paper's chain unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ambidex.errors import SkillError
from skills.operator.emg_filter import SosStream


@dataclass(frozen=True)
class EmgEnvelopeParams:
    """Envelope chain settings.

    Attributes:
        rate_hz: sampling rate [Hz]. 1500 Hz as in the paper.
        lowpass_hz: low-pass corner [Hz]. 450 Hz: below the paper's 500 Hz and below Nyquist.
        highpass_hz: high-pass corner [Hz] or None. 10 Hz removes DC offset and drift only.
        filter_order: Butterworth order of the low-pass (and of the high-pass). 4.
        window_s: moving-mean length [s]. 0.05 s as in the paper.
    """

    rate_hz: float = 1500.0
    lowpass_hz: float = 450.0
    highpass_hz: float | None = 10.0
    filter_order: int = 4
    window_s: float = 0.05

    def __post_init__(self) -> None:
        nyquist = 0.5 * self.rate_hz
        if not 0 < self.lowpass_hz < nyquist:
            raise SkillError(f"lowpass_hz must be in (0, {nyquist}) Hz, got {self.lowpass_hz}")
        if self.highpass_hz is not None and not 0 < self.highpass_hz < self.lowpass_hz:
            raise SkillError(
                f"highpass_hz must be in (0, lowpass_hz={self.lowpass_hz}) Hz, "
                f"got {self.highpass_hz}"
            )
        if self.filter_order < 1:
            raise SkillError(f"filter_order must be >= 1, got {self.filter_order}")
        if round(self.window_s * self.rate_hz) < 1:
            raise SkillError(f"window_s {self.window_s} s is shorter than one sample")

    @property
    def window_samples(self) -> int:
        """Moving-mean length in samples."""
        return max(1, round(self.window_s * self.rate_hz))


class EmgEnvelope:
    """Causal streaming envelope of ``n_channels`` EMG channels."""

    def __init__(self, n_channels: int, params: EmgEnvelopeParams | None = None) -> None:
        if n_channels < 1:
            raise SkillError(f"n_channels must be >= 1, got {n_channels}")
        from scipy import signal  # here: a second of start-up that systems without EMG skip

        self.params = p = params or EmgEnvelopeParams()
        self.n_channels = n_channels
        sos = signal.butter(
            p.filter_order, p.lowpass_hz, btype="lowpass", fs=p.rate_hz, output="sos"
        )
        if p.highpass_hz is not None:
            hp = signal.butter(
                p.filter_order, p.highpass_hz, btype="highpass", fs=p.rate_hz, output="sos"
            )
            sos = np.vstack([hp, sos])
        self._sos = sos
        self._filter = SosStream(sos, n_channels)
        # here, as scipy: numba's import is start-up that systems without EMG skip; the compiled
        # moving mean is loaded now rather than in the first tick
        from skills.operator.emg_smoothing import rectified_means, warm_up

        warm_up()
        self._means = rectified_means
        self.reset()

    def reset(self) -> None:
        """Zero the filter state (the envelope starts from silence)."""
        self._filter.reset()
        self._history = np.zeros((self.n_channels, self.params.window_samples - 1))

    def process(self, samples: np.ndarray) -> np.ndarray:
        """Envelope of the next samples, shape (n, n_channels), same unit as the input.

        Args:
            samples: raw EMG, shape (n, n_channels) (or (n,) for one channel).
        """
        x = np.asarray(samples, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[1] != self.n_channels:
            raise SkillError(
                f"expected EMG of shape (n, {self.n_channels}), got {np.shape(samples)}"
            )
        if x.shape[0] == 0:
            return np.zeros((0, self.n_channels))
        # channel-major so the filters run along the last (contiguous) axis
        y = self._filter.process(x.T)
        # rectify and average in one compiled call: each output sums the same window of samples
        # in the same order whatever the chunking (numpy's pairwise order, as ``sum`` of the
        # windows' strided view did; ``skills.operator.emg_smoothing``)
        out, self._history = self._means(self._history, y, self.params.window_samples)
        return out
