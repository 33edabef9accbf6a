"""One EMG command per contraction: onset with hysteresis, the contraction's settled class.

The 0.5 s window classifier (``emg_classifier``) decides every window on its own: a ramp through
the weak band to strong gives an adjust and then a grasp, the 12 % fluctuation of a steady real
contraction's envelope (``tests/drivers/operator/test_real_emg.py``) flips sub-windows across a
threshold, and relaxing passes through the weak band again. This detector instead follows each
contraction as one object:

1. The envelope is smoothed over ``smooth_s`` and normalised per channel:
   ``a = (level - rest) / (weak threshold - rest)`` (1.0 = at the weak threshold).
2. **Onset**: ``max(a)`` stays at or above ``on_level`` for ``on_hold_s`` (stamped at the first
   sample above). **Offset**: it stays below ``off_level`` (< ``on_level``: hysteresis) for
   ``off_hold_s``. After an offset, no onset for ``refractory_s``.
3. **Strong flexion**: the flexor above its strong threshold for ``strong_hold_s`` while the flexor
   leads -> ``grasp`` at once: strong is the top class, nothing a ramp does later changes it.
4. **Weak**: a contraction that ends (offset) without reaching strong, having lasted at least
   ``min_duration_s``, is a weak flexion or extension, by the channel with the larger mean ``a``
   over the contraction (extension needs ``extension_margin`` more). It is issued at the offset:
   only then is it known that the contraction did not go on to strong (on a real 26 % MVC ramp
   the weak band lasts 3 s, longer than any wait short enough for a command). A weak contraction
   still held after ``weak_max_hold_s`` is issued then.
5. One command per contraction: after a command nothing more is issued until the offset, so
   relaxing after a grasp issues nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from ambidex.errors import SkillError
from skills.operator.emg_calibration import EmgThresholds
from skills.operator.emg_classes import EmgClass

if TYPE_CHECKING:
    from skills.operator.emg_envelope import EmgEnvelope

DECISION_PERIOD_S = 0.004
"""How often the detector decides [s]; the smoothed envelope is examined at this period."""


@dataclass(frozen=True)
class ContractionParams:
    """Timing and levels of the contraction detector.

    Attributes:
        rate_hz: envelope sample rate [Hz].
        smooth_s: moving mean over the 50 ms envelope [s]. 0.15 s: the relative spread of a
            steady real contraction drops from 17 % (0.1 s) to 14 %, at 75 ms of extra delay.
        on_level: normalised activity that starts a contraction [weak thresholds]. 1.0.
        off_level: activity below which it ends [weak thresholds]. 0.5: under the rest-to-weak
            midpoint, clear of the ~15 % fluctuation of a weak hold at twice the threshold.
        on_hold_s: how long the activity must stay above ``on_level`` [s]. 0.05 s.
        off_hold_s: how long below ``off_level`` to end [s]. 0.15 s.
        strong_hold_s: how long above the strong threshold for a grasp [s]. 0.15 s.
        min_duration_s: shortest contraction that counts as a weak command [s]. 0.25 s: a
            twitch or an electrode bump is shorter.
        weak_max_hold_s: a weak contraction held this long is issued without waiting for its
            end [s]. 4.0 s.
        refractory_s: least time from an offset to the next onset [s]. 0.3 s.
        extension_margin: the extensor's mean activity must exceed the flexor's by this factor
            for a weak extension. 1.2: crosstalk of a flexion onto the extensor stays below.
    """

    rate_hz: float = 1500.0
    smooth_s: float = 0.15
    on_level: float = 1.0
    off_level: float = 0.5
    on_hold_s: float = 0.05
    off_hold_s: float = 0.15
    strong_hold_s: float = 0.15
    min_duration_s: float = 0.25
    weak_max_hold_s: float = 4.0
    refractory_s: float = 0.3
    extension_margin: float = 1.2

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise SkillError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.rate_hz <= 0:
            raise SkillError(f"rate_hz must be > 0, got {self.rate_hz}")
        if not 0 < self.off_level < self.on_level:
            raise SkillError(
                f"need 0 < off_level < on_level, got {self.off_level}, {self.on_level}"
            )
        if self.extension_margin < 1.0:
            raise SkillError(f"extension_margin must be >= 1, got {self.extension_margin}")

    def samples(self, span_s: float) -> int:
        """``span_s`` in samples (at least 1)."""
        return max(1, round(span_s * self.rate_hz))


@dataclass(frozen=True)
class ContractionCommand:
    """The command of one contraction.

    Attributes:
        stamp_s: when it was decided [s].
        onset_s: when the contraction started [s].
        emg_class: the contraction's class (never rest).
        confidence: how far past its threshold the deciding level was, in [0, 1].
        levels: mean smoothed envelope per channel over the contraction so far (flexor,
            extensor), in the envelope's unit.
    """

    stamp_s: float
    onset_s: float
    emg_class: EmgClass
    confidence: float
    levels: tuple[float, float]


class Phase(StrEnum):
    """Where the detector is."""

    REST = "rest"
    ONSET = "onset"
    ACTIVE = "active"
    ISSUED = "issued"
    OFFSET = "offset"


class ContractionDetector:
    """Streaming contraction detector on a two-channel envelope (flexor, extensor)."""

    def __init__(self, thresholds: EmgThresholds, params: ContractionParams | None = None) -> None:
        self.thresholds = th = thresholds
        self.params = p = params or ContractionParams()
        self._rest = np.array([th.rest_flexor, th.rest_extensor])
        self._span = np.array(
            [th.weak_flexion - th.rest_flexor, th.weak_extension - th.rest_extensor]
        )
        self._strong_span = th.strong_flexion - th.weak_flexion
        self._smooth_n = p.samples(p.smooth_s)
        # numba imported here, not with the module (start-up that systems without EMG skip);
        # the compiled smoothing is loaded now rather than in the first tick
        from skills.operator.emg_smoothing import moving_means_at, warm_up

        warm_up()
        self._means_at = moving_means_at
        self._stride = p.samples(DECISION_PERIOD_S)
        self.contractions = 0
        self.reset()

    def reset(self) -> None:
        """Forget the stream (after a gap): smoothing restarts, any contraction is dropped."""
        self._history = np.zeros((0, 2))
        self._index = 0
        self.phase = Phase.REST
        self._since = 0.0  # start of the current phase condition [s]
        self._onset_s = 0.0
        # running sums over the contraction (flexor, extensor), on floats: the detector decides
        # every 4 ms and a numpy operation on two values costs more than the arithmetic
        self._sum = [0.0, 0.0]
        self._sum_activity = [0.0, 0.0]
        self._count = 0
        self._strong_since: float | None = None
        self._below_since: float | None = None
        self._refractory_until = float("-inf")
        self._peak = 0.0

    def _smoothed_at(self, envelope: np.ndarray, picked: np.ndarray) -> np.ndarray:
        """Moving mean over ``smooth_s`` ending at each ``picked`` sample of ``envelope``
        (one compiled call: ``skills.operator.emg_smoothing``)."""
        out, self._history = self._means_at(
            self._history, np.ascontiguousarray(envelope), picked, self._smooth_n
        )
        return out

    def update(self, envelope: np.ndarray, stamp_s: float) -> list[ContractionCommand]:
        """Add envelope samples (n, 2) starting at ``stamp_s`` [s]; returns commands decided."""
        env = np.asarray(envelope, dtype=float)
        if env.ndim != 2 or env.shape[1] != 2:
            raise SkillError(f"detector needs an envelope of shape (n, 2), got {env.shape}")
        if env.shape[0] == 0:
            return []
        if not np.isfinite(env).all():
            raise SkillError("envelope holds non-finite values; reset the detector after a gap")
        # decide on every ``_stride``-th sample of the stream (4 ms): the smoothed envelope
        # changes over tens of ms, and the phase follows the stream, not the chunking
        first = (-self._index) % self._stride
        self._index += env.shape[0]
        picked = np.arange(first, env.shape[0], self._stride)
        levels = self._smoothed_at(env, picked)
        activity = (levels - self._rest) / self._span
        return self._decide(stamp_s, picked, levels, activity)

    def update_raw(
        self, envelope: EmgEnvelope, samples: np.ndarray, stamp_s: float
    ) -> list[ContractionCommand]:
        """``update(envelope.process(samples), stamp_s)`` with the envelope, this detector's
        smoothing and the normalisation in one compiled call
        (``EmgEnvelope.process_smoothed``): the same floats, the same commands.

        Args:
            envelope: the two-channel envelope chain in front of this detector (its state moves
                on as by ``process``).
            samples: raw EMG (n, 2) starting at ``stamp_s`` [s].
        """
        n = np.shape(samples)[0] if np.ndim(samples) else 0
        if n == 0:
            return []
        first = (-self._index) % self._stride
        picked, levels, activity, history, finite = envelope.process_smoothed(
            samples, self._history, first, self._stride, self._smooth_n, self._rest, self._span
        )
        if not finite:
            raise SkillError("envelope holds non-finite values; reset the detector after a gap")
        self._history = history
        self._index += n
        return self._decide(stamp_s, picked, levels, activity)

    def _decide(
        self, stamp_s: float, picked: np.ndarray, levels: np.ndarray, activity: np.ndarray
    ) -> list[ContractionCommand]:
        """Step through the examined samples ``picked`` of a chunk starting at ``stamp_s``."""
        stamps = stamp_s + picked / self.params.rate_hz
        commands: list[ContractionCommand] = []
        for t, lv, a in zip(stamps.tolist(), levels.tolist(), activity.tolist(), strict=True):
            command = self._step(t, lv, a)
            if command is not None:
                commands.append(command)
        return commands

    def _command(self, t: float, emg_class: EmgClass, confidence: float) -> ContractionCommand:
        n = max(self._count, 1)
        self.phase = Phase.ISSUED
        return ContractionCommand(
            t,
            self._onset_s,
            emg_class,
            min(max(confidence, 0.0), 1.0),
            (self._sum[0] / n, self._sum[1] / n),
        )

    def _weak(self, t: float, end_s: float) -> ContractionCommand | None:
        """The weak command of a contraction lasting from onset to ``end_s``, if long enough."""
        p = self.params
        if end_s - self._onset_s < p.min_duration_s or self._count == 0:
            return None
        af, ae = self._sum_activity[0] / self._count, self._sum_activity[1] / self._count
        if ae > p.extension_margin * af:
            return self._command(t, EmgClass.WEAK_EXTENSION, ae - 1.0)
        return self._command(t, EmgClass.WEAK_FLEXION, af - 1.0)

    def _add(self, lv: list[float], a: list[float]) -> None:
        s, sa = self._sum, self._sum_activity
        s[0] += lv[0]
        s[1] += lv[1]
        sa[0] += a[0]
        sa[1] += a[1]
        self._count += 1

    def _step(self, t: float, lv: list[float], a: list[float]) -> ContractionCommand | None:
        """One decision at ``t`` [s]: ``lv`` the smoothed envelope, ``a`` the normalised
        activity (flexor, extensor)."""
        p, th = self.params, self.thresholds
        level = max(a[0], a[1])
        if self.phase == Phase.REST:
            if level >= p.on_level and t >= self._refractory_until:
                self.phase, self._since = Phase.ONSET, t
                self._sum, self._sum_activity, self._count = list(lv), list(a), 1
            return None
        if self.phase == Phase.ONSET:
            if level < p.on_level:
                self.phase = Phase.REST
                return None
            self._add(lv, a)
            if t - self._since >= p.on_hold_s:
                self.phase, self._onset_s = Phase.ACTIVE, self._since
                self.contractions += 1
                self._strong_since, self._below_since = None, None
            return None
        # ACTIVE or ISSUED: watch for the offset
        if level < p.off_level:
            self._below_since = t if self._below_since is None else self._below_since
            if t - self._below_since >= p.off_hold_s:
                issued = self.phase == Phase.ISSUED
                command = None if issued else self._weak(t, self._below_since)
                self.phase = Phase.REST
                self._refractory_until = t + p.refractory_s
                return command
            return None
        self._below_since = None
        if self.phase == Phase.ISSUED:
            return None
        self._add(lv, a)
        flexor_leads = a[0] >= a[1]
        if lv[0] >= th.strong_flexion and flexor_leads:
            self._strong_since = t if self._strong_since is None else self._strong_since
            if t - self._strong_since >= p.strong_hold_s:
                confidence = (lv[0] - th.strong_flexion) / self._strong_span
                return self._command(t, EmgClass.STRONG_FLEXION, confidence)
        else:
            self._strong_since = None
        if t - self._onset_s >= p.weak_max_hold_s:
            return self._weak(t, t)
        return None
