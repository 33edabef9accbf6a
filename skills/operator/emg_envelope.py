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
        self._window = p.window_samples  # moving-mean length [samples], read every chunk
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
        # chain is loaded now rather than in the first tick
        from skills.operator.emg_envelope_kernel import (
            envelope_chunk,
            envelope_levels_chunk,
            warm_up,
        )

        warm_up()
        self._chunk = envelope_chunk
        self._levels_chunk = envelope_levels_chunk
        self.reset()

    def reset(self) -> None:
        """Zero the filter state (the envelope starts from silence)."""
        self._filter.reset()
        self._history = np.zeros((self.n_channels, self._window - 1))

    def _checked(self, samples: np.ndarray) -> np.ndarray:
        """``samples`` as a C-ordered float array of shape (n, n_channels)."""
        x = np.asarray(samples, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[1] != self.n_channels:
            raise SkillError(
                f"expected EMG of shape (n, {self.n_channels}), got {np.shape(samples)}"
            )
        return np.ascontiguousarray(x)

    def process_smoothed(
        self,
        samples: np.ndarray,
        smooth_history: np.ndarray,
        first: int,
        stride: int,
        smooth_n: int,
        rest: np.ndarray,
        span: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
        """:meth:`process` and a consumer's smoothing of its output, in one compiled call.

        For ``skills.operator.emg_contraction.ContractionDetector.update_raw`` (two channels):
        the envelope of ``samples`` is averaged over ``smooth_n`` samples at every ``stride``-th
        sample from index ``first`` on, and normalised, ``(level - rest) / span``; the floats
        are those of :meth:`process` followed by the detector's own smoothing, bit for bit
        (``skills.operator.emg_envelope_kernel.envelope_levels_chunk``).

        Args:
            samples: raw EMG, shape (n, 2), n >= 1.
            smooth_history: the consumer's kept envelope samples, shape (h, 2), h < smooth_n.
            first, stride, smooth_n: the examined samples and the smoothing length [samples].
            rest, span: per channel, shape (2,), in the envelope's unit.

        Returns:
            The picked indices (p,), the smoothed levels (p, 2), the activities (p, 2), the
            consumer's next history and whether the whole envelope was finite.
        """
        if self.n_channels != 2:
            raise SkillError(
                f"process_smoothed needs a two-channel envelope, not {self.n_channels}"
            )
        x = self._checked(samples)
        picked, levels, activity, self._history, smooth_history, finite = self._levels_chunk(
            self._filter.sos,
            self._filter.state,
            self._history,
            x,
            self._window,
            smooth_history,
            first,
            stride,
            smooth_n,
            rest,
            span,
        )
        return picked, levels, activity, smooth_history, finite

    def process(self, samples: np.ndarray) -> np.ndarray:
        """Envelope of the next samples, shape (n, n_channels), same unit as the input.

        Args:
            samples: raw EMG, shape (n, n_channels) (or (n,) for one channel).
        """
        x = self._checked(samples)
        if x.shape[0] == 0:
            return np.zeros((0, self.n_channels))
        # filter, rectify and average in one compiled call, the arithmetic of ``SosStream`` and
        # ``emg_smoothing.rectified_means`` in their order (``emg_envelope_kernel``): each output
        # sums the same window of samples in the same order whatever the chunking
        out, self._history = self._chunk(
            self._filter.sos,
            self._filter.state,
            self._history,
            x,
            self._window,
        )
        return out
