"""Windowed EMG classifier (system C): rest / weak flexion / weak extension / strong flexion.

Windows are aligned to the stream's first sample and the classifier is streaming, so any chunking
gives the same windows. Each window is split into ``n_subwindows`` parts classified from their mean
envelope; the window takes their common class, or is undecided (a transition) when they differ.
This keeps a contraction's onset, which half-fills a window, from reading as a weaker class.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ambidex.errors import SkillError
from skills.operator.emg_calibration import EmgThresholds
from skills.operator.emg_classes import EmgClass


@dataclass(frozen=True)
class EmgClassifierParams:
    """Classifier timing.

    Attributes:
        rate_hz: sampling rate [Hz]. 1500 Hz.
        window_s: decision period [s]. 0.5 s as in the paper.
        n_subwindows: parts of the decision span that must agree. 2; 1 classifies its mean.
        decision_s: the span at the end of each window that is classified [s], or None for the
            whole window (the paper). A shorter span decides sooner after a change (the window
            holding the change is more often already decided) at the price of more noise.
    """

    rate_hz: float = 1500.0
    window_s: float = 0.5
    n_subwindows: int = 2
    decision_s: float | None = None

    def __post_init__(self) -> None:
        if self.n_subwindows < 1:
            raise SkillError(f"n_subwindows must be >= 1, got {self.n_subwindows}")
        if round(self.window_s * self.rate_hz) < self.n_subwindows:
            raise SkillError(f"window_s {self.window_s} s holds fewer samples than subwindows")
        if self.decision_s is not None and not 0 < self.decision_s <= self.window_s:
            raise SkillError(
                f"decision_s must be in (0, window_s={self.window_s}] s, got {self.decision_s}"
            )


@dataclass(frozen=True)
class EmgWindow:
    """One classified window.

    Attributes:
        start_s: time of its first sample [s].
        end_s: time just after its last sample [s] (when the decision is made).
        mean_levels: mean envelope per channel over the window, shape (2,).
        emg_class: the class, or None when the subwindows disagree (a transition).
        confidence: how far past its threshold the deciding level is, in [0, 1].
    """

    start_s: float
    end_s: float
    mean_levels: np.ndarray
    emg_class: EmgClass | None
    confidence: float


def classify_levels(levels: np.ndarray, th: EmgThresholds) -> tuple[EmgClass, float]:
    """Class and confidence of one mean envelope pair (flexor, extensor).

    Strong flexion wins above its threshold; otherwise the channel further above its weak
    threshold (relative to its rest-to-threshold span) decides; rest when neither crosses.
    """
    f, e = float(levels[0]), float(levels[1])
    rf = (f - th.rest_flexor) / (th.weak_flexion - th.rest_flexor)
    re = (e - th.rest_extensor) / (th.weak_extension - th.rest_extensor)
    if f >= th.strong_flexion:
        rs = (f - th.weak_flexion) / (th.strong_flexion - th.weak_flexion)
        return EmgClass.STRONG_FLEXION, float(np.clip(rs - 1.0, 0.0, 1.0))
    if rf >= 1.0 and rf >= re:
        upper = (th.strong_flexion - f) / (th.strong_flexion - th.weak_flexion)
        return EmgClass.WEAK_FLEXION, float(np.clip(min(rf - 1.0, 2.0 * upper), 0.0, 1.0))
    if re >= 1.0:
        return EmgClass.WEAK_EXTENSION, float(np.clip(re - 1.0, 0.0, 1.0))
    return EmgClass.REST, float(np.clip(1.0 - max(rf, re), 0.0, 1.0))


class EmgClassifier:
    """Streaming window classifier on a two-channel envelope."""

    def __init__(
        self, thresholds: EmgThresholds, params: EmgClassifierParams | None = None
    ) -> None:
        self.thresholds = thresholds
        self.params = p = params or EmgClassifierParams()
        self._window_n = round(p.window_s * p.rate_hz)
        span = self._window_n if p.decision_s is None else round(p.decision_s * p.rate_hz)
        span = max(p.n_subwindows, min(self._window_n, span))
        edges = np.linspace(self._window_n - span, self._window_n, p.n_subwindows + 1)
        self._edges = np.round(edges).astype(int)
        self._buffer = np.zeros((0, 2))
        self._next_index = 0
        self._t0: float | None = None

    def reset(self) -> None:
        """Forget buffered samples; windows restart at the next sample."""
        self._buffer = np.zeros((0, 2))
        self._next_index = 0
        self._t0 = None

    def update(self, envelope: np.ndarray, stamp_s: float) -> list[EmgWindow]:
        """Add envelope samples; returns the windows they completed, oldest first.

        Args:
            envelope: shape (n, 2), flexor then extensor.
            stamp_s: time of the first of these samples [s]; the first call fixes the window
                grid, later calls only extend it.
        """
        env = np.asarray(envelope, dtype=float)
        if env.ndim != 2 or env.shape[1] != 2:
            raise SkillError(f"classifier needs an envelope of shape (n, 2), got {env.shape}")
        if self._t0 is None:
            self._t0 = stamp_s
        self._buffer = np.concatenate([self._buffer, env]) if self._buffer.size else env.copy()
        windows: list[EmgWindow] = []
        n = self._window_n
        while self._buffer.shape[0] >= n:
            block, self._buffer = self._buffer[:n], self._buffer[n:]
            start_s = self._t0 + self._next_index * n / self.params.rate_hz
            self._next_index += 1
            windows.append(self._classify(block, start_s, start_s + n / self.params.rate_hz))
        return windows

    def _classify(self, block: np.ndarray, start_s: float, end_s: float) -> EmgWindow:
        parts = [
            classify_levels(block[a:b].mean(axis=0), self.thresholds)
            for a, b in zip(self._edges[:-1], self._edges[1:], strict=True)
        ]
        classes = {c for c, _ in parts}
        mean = block.mean(axis=0)
        if len(classes) != 1:
            return EmgWindow(start_s, end_s, mean, None, 0.0)
        return EmgWindow(start_s, end_s, mean, parts[0][0], min(c for _, c in parts))


class EmgEventFilter:
    """Turns decided windows into once-per-contraction commands.

    A window yields its class when it is decided, not rest, and differs from the previous decided
    class; undecided windows (transitions) yield nothing and do not reset the previous class.
    """

    def __init__(self) -> None:
        self._previous = EmgClass.REST

    def update(self, window: EmgWindow) -> EmgClass | None:
        """The class to act on for this window, or None."""
        if window.emg_class is None:
            return None
        changed = window.emg_class != self._previous
        self._previous = window.emg_class
        return window.emg_class if changed and window.emg_class != EmgClass.REST else None
