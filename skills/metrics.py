"""Task metrics as plain functions: tracking RMSE, Cartesian jerk, force error, phase delay,
tilt."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ambidex.errors import SkillError


def _as_2d(x: np.ndarray) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    return a[:, None] if a.ndim == 1 else a


def tracking_rmse(reference: np.ndarray, response: np.ndarray) -> float:
    """Root-mean-square of the error norm between two equally sampled signals.

    Args:
        reference: shape (N,) or (N, d) [any unit].
        response: same shape as ``reference``.

    Returns:
        ``sqrt(mean_k |response_k - reference_k|^2)`` in the signals' unit.
    """
    r, y = _as_2d(reference), _as_2d(response)
    if r.shape != y.shape or r.shape[0] == 0:
        raise SkillError(f"tracking_rmse: shapes differ or are empty: {r.shape} vs {y.shape}")
    return float(np.sqrt(np.mean(np.sum((y - r) ** 2, axis=1))))


def rms(values: np.ndarray) -> float:
    """Root mean square of a sampled signal (any shape; every entry counts) [its unit]."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        raise SkillError("rms: no samples")
    return float(np.sqrt(np.mean(v**2)))


def median_cartesian_jerk(positions_m: np.ndarray, dt_s: float) -> float:
    """Median norm of the third derivative of a sampled path [m/s^3].

    Args:
        positions_m: shape (N, 3) with N >= 4, sampled every ``dt_s``.
        dt_s: sample period [s].
    """
    p = _as_2d(positions_m)
    if p.shape[0] < 4 or dt_s <= 0:
        raise SkillError(f"median_cartesian_jerk: need >= 4 samples and dt > 0, got {p.shape}")
    jerk = np.diff(p, n=3, axis=0) / dt_s**3
    return float(np.median(np.linalg.norm(jerk, axis=1)))


@dataclass(frozen=True)
class ForceErrorStats:
    """Statistics of ``force - desired`` [N]."""

    mean_n: float
    std_n: float
    rmse_n: float
    max_abs_n: float


def force_error_stats(force_n: np.ndarray, desired_n: np.ndarray | float) -> ForceErrorStats:
    """Mean, standard deviation, RMS and largest magnitude of the force error [N]."""
    f = np.asarray(force_n, dtype=float).reshape(-1)
    if f.size == 0:
        raise SkillError("force_error_stats: no samples")
    e = f - np.broadcast_to(np.asarray(desired_n, dtype=float), f.shape)
    return ForceErrorStats(
        float(e.mean()), float(e.std()), float(np.sqrt(np.mean(e**2))), float(np.abs(e).max())
    )


def phase_delay(reference: np.ndarray, response: np.ndarray, dt_s: float) -> float:
    """Delay of ``response`` behind ``reference`` [s] from the cross-correlation peak.

    Both are 1-D and equally sampled; means are removed; the peak is refined by a parabola
    through its neighbours. Positive when the response lags.
    """
    r = np.asarray(reference, dtype=float).reshape(-1)
    y = np.asarray(response, dtype=float).reshape(-1)
    if r.shape != y.shape or r.size < 3 or dt_s <= 0:
        raise SkillError(
            f"phase_delay: need equal 1-D signals of >= 3 samples, got {r.shape}, {y.shape}"
        )
    r, y = r - r.mean(), y - y.mean()
    c = np.correlate(y, r, mode="full")
    k = int(np.argmax(c))
    shift = float(k - (r.size - 1))
    if 0 < k < c.size - 1:
        den = c[k - 1] - 2 * c[k] + c[k + 1]
        if den != 0:
            shift += 0.5 * (c[k - 1] - c[k + 1]) / den
    return shift * dt_s


def tilt_deg(R_reference: np.ndarray, R: np.ndarray) -> float:
    """Angle between the z axes of two orientations (3x3 each) [deg]: how far an object tipped."""
    c = float(np.clip(np.asarray(R_reference)[:, 2] @ np.asarray(R)[:, 2], -1.0, 1.0))
    return math.degrees(math.acos(c))


class LiftRecord:
    """Grasp-success record of a lift: largest lift [m] and longest time held up [s].

    Fed one sample per tick (:meth:`update`); the object counts as up while its lift is at least
    ``min_lift_m``, and ``held_s`` is the longest unbroken stretch up so far.
    """

    def __init__(self, min_lift_m: float) -> None:
        """Args:
        min_lift_m: lift that counts as lifted [m] (> 0; system C: 8 cm).
        """
        if min_lift_m <= 0:
            raise SkillError(f"lift record: min_lift_m must be > 0 m, got {min_lift_m}")
        self.min_lift_m = float(min_lift_m)
        self.max_lift_m = 0.0
        self.held_s = 0.0
        self._up_since_s: float | None = None

    def update(self, stamp_s: float, lift_m: float) -> None:
        """Take the lift ``lift_m`` [m] at time ``stamp_s`` [s]."""
        self.max_lift_m = max(self.max_lift_m, float(lift_m))
        if lift_m >= self.min_lift_m:
            if self._up_since_s is None:
                self._up_since_s = float(stamp_s)
            self.held_s = max(self.held_s, float(stamp_s) - self._up_since_s)
        else:
            self._up_since_s = None
