"""Synthetic two-channel surface EMG: band-limited noise amplitude-modulated by an activation.

Each channel is Gaussian noise shaped to the surface-EMG band (20-250 Hz, most power near
60-120 Hz), scaled by the muscle's activation after first-order activation dynamics, plus a little
crosstalk from the other muscle, a white amplifier noise floor and 50 Hz mains hum. Generation is
streaming and seeded: the same seed gives the same samples for any chunking. A posture other than
the calibration's changes the signal (``channel_gain``, ``tonic_activation``: the limb-position
effect, ``skills.operator.emg_limb_position``). The profile is read as samples are generated, so
a ``LiveActivationProfile`` extended while the run goes (a closed-loop operator) is rendered as
it is extended.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ambidex.errors import SkillError
from skills.operator.emg_classes import EmgClass
from skills.operator.emg_filter import SosStream

CLASS_ACTIVATION: Mapping[EmgClass, tuple[float, float]] = {
    EmgClass.REST: (0.0, 0.0),
    EmgClass.WEAK_FLEXION: (0.25, 0.0),
    EmgClass.WEAK_EXTENSION: (0.0, 0.25),
    EmgClass.STRONG_FLEXION: (0.7, 0.0),
}
"""Activation (flexor, extensor) as a fraction of maximum voluntary contraction per class."""


@dataclass(frozen=True)
class EmgSynthesisParams:
    """Signal model.

    Attributes:
        rate_hz: sampling rate [Hz]. 1500 Hz.
        gain_mv: RMS of a channel at full activation [mV]. 1.0 mV, typical forearm sEMG at MVC.
        band_hz: pass band of the EMG carrier [Hz]. (20, 250).
        noise_floor_mv: RMS of the white amplifier noise [mV]. 0.005 mV.
        hum_mv: amplitude of the mains hum [mV]. 0.02 mV.
        hum_hz: mains frequency [Hz]. 50 Hz.
        crosstalk: fraction of each muscle's signal seen on the other channel. 0.1.
        activation_tau_s: time constant of the activation dynamics [s]. 0.03 s.
        channel_gain: factor on each electrode's muscle signal (flexor, extensor) against the
            calibration posture (muscle and skin move under the electrodes). (1, 1).
        tonic_activation: activation (flexor, extensor) added throughout, the co-contraction
            that holds the limb in its posture [fraction of MVC]. (0, 0).
    """

    rate_hz: float = 1500.0
    gain_mv: float = 1.0
    band_hz: tuple[float, float] = (20.0, 250.0)
    noise_floor_mv: float = 0.005
    hum_mv: float = 0.02
    hum_hz: float = 50.0
    crosstalk: float = 0.1
    activation_tau_s: float = 0.03
    channel_gain: tuple[float, float] = (1.0, 1.0)
    tonic_activation: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 500.0 <= self.rate_hz <= 100_000.0):
            raise SkillError(f"rate_hz must be within 500-100000 Hz, got {self.rate_hz}")
        lo, hi = self.band_hz
        if not 0 < lo < hi < 0.5 * self.rate_hz:
            raise SkillError(f"band_hz must satisfy 0 < lo < hi < rate/2, got {self.band_hz}")
        for name in ("gain_mv", "activation_tau_s"):
            if not getattr(self, name) > 0:
                raise SkillError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("noise_floor_mv", "hum_mv", "crosstalk"):
            if getattr(self, name) < 0:
                raise SkillError(f"{name} must be >= 0, got {getattr(self, name)}")
        gains = tuple(float(g) for g in self.channel_gain)
        tonic = tuple(float(a) for a in self.tonic_activation)
        if len(gains) != 2 or not all(math.isfinite(g) and g > 0 for g in gains):
            raise SkillError(f"channel_gain must be two finite factors > 0, got {gains}")
        if len(tonic) != 2 or not all(math.isfinite(a) and 0 <= a <= 1 for a in tonic):
            raise SkillError(f"tonic_activation must be two levels in [0, 1], got {tonic}")
        object.__setattr__(self, "channel_gain", gains)  # a YAML list read as the tuple
        object.__setattr__(self, "tonic_activation", tonic)


class ActivationProfile:
    """Piecewise-constant activation (flexor, extensor) over time, each in [0, 1].

    Args:
        times_s: keyframe times [s], increasing; the level holds until the next keyframe.
        levels: shape (k, 2), the activation from each keyframe on; zero before the first.
    """

    def __init__(self, times_s: Sequence[float], levels: Sequence[Sequence[float]]) -> None:
        t = np.asarray(times_s, dtype=float).reshape(-1)
        a = np.asarray(levels, dtype=float).reshape(-1, 2)
        if t.size != a.shape[0]:
            raise SkillError(f"{t.size} keyframe times but {a.shape[0]} activation levels")
        if t.size and np.any(np.diff(t) < 0):
            raise SkillError(f"activation keyframe times must not decrease: {t.tolist()}")
        if np.any(a < 0) or np.any(a > 1):
            raise SkillError("activation levels must lie in [0, 1]")
        self.times_s = t
        self.levels = a

    @classmethod
    def from_classes(
        cls, schedule: Sequence[tuple[float, EmgClass]], strengths: Sequence[float] | None = None
    ) -> ActivationProfile:
        """A profile holding the ``CLASS_ACTIVATION`` level of each class from its time on.

        Args:
            schedule: (time [s], class) in time order.
            strengths: optional factor per entry on the class's level (an operator who
                contracts harder or softer than at calibration), clipped to [0, 1] activation.
        """
        factors = [1.0] * len(schedule) if strengths is None else list(strengths)
        if len(factors) != len(schedule):
            raise SkillError(f"{len(factors)} strengths for {len(schedule)} schedule entries")
        levels = [
            tuple(min(1.0, f * a) for a in CLASS_ACTIVATION[c])
            for (_, c), f in zip(schedule, factors, strict=True)
        ]
        return cls([t for t, _ in schedule], levels)

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        """Activation at times ``t_s``, shape (n, 2)."""
        idx = np.searchsorted(self.times_s, t_s, side="right") - 1
        out = np.zeros((np.size(t_s), 2))
        valid = idx >= 0
        out[valid] = self.levels[idx[valid]]
        return out

    def sample_increasing(self, t_s: np.ndarray) -> np.ndarray:
        """:meth:`sample` of increasing times ``t_s`` (n,): one level when they all fall between
        the same two keyframes (a streaming block of a few ms, nearly always), shape (n, 2)."""
        n = np.size(t_s)
        if n == 0:
            return np.zeros((0, 2))
        first, last = (np.searchsorted(self.times_s, (t_s[0], t_s[-1]), side="right") - 1).tolist()
        if first != last:
            return self.sample(t_s)
        out = np.zeros((n, 2))
        if first >= 0:
            out[:] = self.levels[first]
        return out


class LiveActivationProfile(ActivationProfile):
    """An activation profile extended while it is rendered, starting at rest.

    Keyframes are appended in time order; a keyframe is only ever appended for a time no sample
    has been generated for yet (the caller's rule: a closed-loop operator appends at the
    current time or later, and the synthesizer generates up to the current time).
    """

    def __init__(self) -> None:
        super().__init__([0.0], [(0.0, 0.0)])

    def append(self, t_s: float, flexor: float, extensor: float) -> None:
        """Hold activation (``flexor``, ``extensor``) [fraction of MVC] from ``t_s`` [s] on.

        Raises:
            SkillError: ``t_s`` before the last keyframe, or a level outside [0, 1].
        """
        if not (math.isfinite(t_s) and t_s >= self.times_s[-1]):
            raise SkillError(f"a keyframe at {t_s} s cannot follow the one at {self.times_s[-1]} s")
        if not (0.0 <= flexor <= 1.0 and 0.0 <= extensor <= 1.0):
            raise SkillError(f"activation levels must lie in [0, 1], got {(flexor, extensor)}")
        self.times_s = np.append(self.times_s, t_s)
        self.levels = np.vstack([self.levels, [flexor, extensor]])


class EmgSynthesizer:
    """Streaming generator of two-channel raw EMG [mV] from an activation profile.

    Args:
        profile: the commanded activation.
        params: the signal model.
        seed: seeds the carrier, the noise floor and the hum phase independently.
        start_s: time of the first sample [s].
    """

    def __init__(
        self,
        profile: ActivationProfile,
        params: EmgSynthesisParams | None = None,
        seed: int = 0,
        start_s: float = 0.0,
    ) -> None:
        from scipy import signal  # here: a second of start-up that systems without EMG skip

        self.profile = profile
        self.params = p = params or EmgSynthesisParams()
        carrier_seq, noise_seq, phase_seq = np.random.SeedSequence(seed).spawn(3)
        self._carrier_rng = np.random.default_rng(carrier_seq)
        self._noise_rng = np.random.default_rng(noise_seq)
        self._hum_phase = np.random.default_rng(phase_seq).uniform(0, 2 * np.pi, size=2)
        self._sos = signal.butter(2, p.band_hz, btype="bandpass", fs=p.rate_hz, output="sos")
        impulse = np.zeros(1 << 14)  # about 11 s: the band-pass response has long decayed
        impulse[0] = 1.0
        self._carrier_scale = 1.0 / float(np.sqrt(np.sum(signal.sosfilt(self._sos, impulse) ** 2)))
        self._carrier = SosStream(self._sos, 2)
        alpha = 1.0 - np.exp(-1.0 / (p.activation_tau_s * p.rate_hz))
        # first-order activation dynamics y[n] = alpha x[n] + (1 - alpha) y[n-1] as one section
        self._activation = SosStream(np.array([[alpha, 0.0, 0.0, 1.0, alpha - 1.0, 0.0]]), 2)
        self._tonic = np.asarray(p.tonic_activation) if any(p.tonic_activation) else None
        self._channel_gain = None if p.channel_gain == (1.0, 1.0) else np.asarray(p.channel_gain)
        self._muscle_scale = p.gain_mv * self._carrier_scale
        self._mix = np.array([[1.0, p.crosstalk], [p.crosstalk, 1.0]])
        self.start_s = start_s
        self.samples_done = 0

    def time_of(self, index: int) -> float:
        """Time of sample ``index`` counted from the first [s]."""
        return self.start_s + index / self.params.rate_hz

    def generate(self, n: int) -> np.ndarray:
        """The next ``n`` samples, shape (n, 2) [mV]."""
        p = self.params
        if n <= 0:
            return np.zeros((0, 2))
        k = self.samples_done + np.arange(n)
        t = self.start_s + k / p.rate_hz
        target = self.profile.sample_increasing(t)
        if self._tonic is not None:
            target = np.minimum(1.0, target + self._tonic)
        # channel-major through the filters (their kernel runs along contiguous rows)
        activation = self._activation.process(target.T).T
        white = self._carrier_rng.standard_normal((n, 2))
        carrier = self._carrier.process(white.T).T
        muscle = self._muscle_scale * carrier * activation
        emg = muscle @ self._mix.T
        if self._channel_gain is not None:
            emg = emg * self._channel_gain
        emg += p.noise_floor_mv * self._noise_rng.standard_normal((n, 2))
        emg += p.hum_mv * np.sin(2 * np.pi * p.hum_hz * t[:, None] + self._hum_phase[None, :])
        self.samples_done += n
        return np.asarray(emg)

    def generate_until(self, t_s: float) -> np.ndarray:
        """Every sample whose time is before ``t_s`` and not yet generated."""
        last = int(np.ceil((t_s - self.start_s) * self.params.rate_hz - 1e-9))
        return self.generate(max(0, last - self.samples_done))
