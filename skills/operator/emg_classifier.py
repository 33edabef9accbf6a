"""Windowed EMG classifier (system C): rest / weak flexion / weak extension / strong flexion.

Windows are aligned to the stream's first sample and the classifier is streaming, so any chunking
gives the same windows. Each window is split into ``n_subwindows`` parts classified from their mean
envelope; the window takes their common class, or is undecided (a transition) when they differ.
This keeps a contraction's onset, which half-fills a window, from reading as a weaker class.

Waiting for the next window after an undecided one costs a whole window of latency. With
``confirm_s`` set, an undecided window is settled early instead: the ``confirm_s`` right after it
is classified on its own and decides (``EmgWindow.confirmation``). The change was seen before the
window ended, so the envelope's rise (activation dynamics plus the 50 ms mean, about 0.1 s) is
mostly over during that span: a strong onset reads strong and an offset reads rest, and the
event comes ``confirm_s`` after the window instead of a window later. Windows that decide stay
on the 0.5 s grid of the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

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
        n_subwindows: parts of the decision span that must agree for the window to decide.
            4 (0.125 s each): any change inside the window leaves it undecided, to be settled
            by the confirmation span; 1 classifies the window's mean (the paper).
        decision_s: the span at the end of each window that is classified [s], or None for the
            whole window (the paper). A shorter span decides sooner after a change (the window
            holding the change is more often already decided) at the price of more noise.
        confirm_s: length of the span after an undecided window that settles it [s], or None to
            wait for the next window. 0.1 s: longer than the rise of a contraction's envelope
            as seen by the window that caught it, and about 50 independent envelope samples;
            short enough for a median step latency under 0.5 s (``bench/operator.py``).
    """

    rate_hz: float = 1500.0
    window_s: float = 0.5
    n_subwindows: int = 4
    decision_s: float | None = None
    confirm_s: float | None = 0.1

    def __post_init__(self) -> None:
        if self.n_subwindows < 1:
            raise SkillError(f"n_subwindows must be >= 1, got {self.n_subwindows}")
        if round(self.window_s * self.rate_hz) < self.n_subwindows:
            raise SkillError(f"window_s {self.window_s} s holds fewer samples than subwindows")
        for name in ("decision_s", "confirm_s"):
            span = getattr(self, name)
            if span is not None and not 0 < span <= self.window_s:
                raise SkillError(f"{name} must be in (0, window_s={self.window_s}] s, got {span}")
        if self.confirm_s is not None and round(self.confirm_s * self.rate_hz) < 1:
            raise SkillError(f"confirm_s {self.confirm_s} s is shorter than one sample")


@dataclass(frozen=True)
class EmgWindow:
    """One classified window (or the span that settled an undecided one).

    Attributes:
        start_s: time of its first sample [s].
        end_s: time just after its last sample [s] (when the decision is made).
        mean_levels: mean envelope per channel over the window, shape (2,), read-only.
        emg_class: the class, or None when the subwindows disagree (a transition).
        confidence: how far past its threshold the deciding level is, in [0, 1].
        confirmation: this is the ``confirm_s`` span after an undecided window, not a window.
    """

    start_s: float
    end_s: float
    mean_levels: np.ndarray
    emg_class: EmgClass | None
    confidence: float
    confirmation: bool = False

    def __post_init__(self) -> None:
        levels = np.array(self.mean_levels, dtype=float)
        levels.setflags(write=False)
        object.__setattr__(self, "mean_levels", levels)


class ClassifiedLevels(NamedTuple):
    """Class of one mean envelope pair and how far past its threshold it is, in [0, 1]."""

    emg_class: EmgClass
    confidence: float


def classify_levels(levels: np.ndarray, th: EmgThresholds) -> ClassifiedLevels:
    """Class and confidence of one mean envelope pair (flexor, extensor).

    Strong flexion wins above its threshold; otherwise the channel further above its weak
    threshold (relative to its rest-to-threshold span) decides; rest when neither crosses.
    """
    f, e = float(levels[0]), float(levels[1])
    rf = (f - th.rest_flexor) / (th.weak_flexion - th.rest_flexor)
    re = (e - th.rest_extensor) / (th.weak_extension - th.rest_extensor)
    if f >= th.strong_flexion:
        rs = (f - th.weak_flexion) / (th.strong_flexion - th.weak_flexion)
        return ClassifiedLevels(EmgClass.STRONG_FLEXION, float(np.clip(rs - 1.0, 0.0, 1.0)))
    if rf >= 1.0 and rf >= re:
        upper = (th.strong_flexion - f) / (th.strong_flexion - th.weak_flexion)
        confidence = float(np.clip(min(rf - 1.0, 2.0 * upper), 0.0, 1.0))
        return ClassifiedLevels(EmgClass.WEAK_FLEXION, confidence)
    if re >= 1.0:
        return ClassifiedLevels(EmgClass.WEAK_EXTENSION, float(np.clip(re - 1.0, 0.0, 1.0)))
    return ClassifiedLevels(EmgClass.REST, float(np.clip(1.0 - max(rf, re), 0.0, 1.0)))


class EmgClassifier:
    """Streaming window classifier on a two-channel envelope."""

    def __init__(
        self, thresholds: EmgThresholds, params: EmgClassifierParams | None = None
    ) -> None:
        self.thresholds = thresholds
        self.params = p = params or EmgClassifierParams()
        self._window_n = round(p.window_s * p.rate_hz)
        self._confirm_n = None if p.confirm_s is None else round(p.confirm_s * p.rate_hz)
        span = self._window_n if p.decision_s is None else round(p.decision_s * p.rate_hz)
        span = max(p.n_subwindows, min(self._window_n, span))
        edges = np.linspace(self._window_n - span, self._window_n, p.n_subwindows + 1)
        self._edges = np.round(edges).astype(int)
        self.reset()

    def reset(self) -> None:
        """Forget buffered samples; windows restart at the next sample."""
        self._buffer = np.zeros((0, 2))
        self._next_index = 0
        self._t0: float | None = None
        self._pending = False

    def _time_of(self, index: int) -> float:
        t0 = self._t0 if self._t0 is not None else 0.0
        return t0 + index / self.params.rate_hz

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
        while True:
            if self._pending and self._confirm_n is not None:
                if self._buffer.shape[0] < self._confirm_n:
                    break
                windows.append(self._confirm(self._buffer[: self._confirm_n]))
                self._pending = False
            if self._buffer.shape[0] < n:
                break
            block, self._buffer = self._buffer[:n], self._buffer[n:]
            start = self._next_index * n
            self._next_index += 1
            window = self._classify(block, self._time_of(start), self._time_of(start + n))
            self._pending = window.emg_class is None
            windows.append(window)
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
        return EmgWindow(start_s, end_s, mean, parts[0].emg_class, min(c for _, c in parts))

    def _confirm(self, span: np.ndarray) -> EmgWindow:
        start = self._next_index * self._window_n
        mean = span.mean(axis=0)
        emg_class, confidence = classify_levels(mean, self.thresholds)
        end_s = self._time_of(start + span.shape[0])
        return EmgWindow(self._time_of(start), end_s, mean, emg_class, confidence, True)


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
