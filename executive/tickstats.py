"""Tick timing statistics: durations, overruns and start jitter."""

from __future__ import annotations

from array import array
from typing import Any

import numpy as np


class TickStats:
    """Per-tick wall durations and start lateness, summarised at the end of a run.

    A tick overruns when its wall duration (event polling, delivery, the tree tick and the
    recording) exceeds the period; with a simulated clock this says the run could not have kept
    real time. Jitter is how late each tick started against its schedule (wall clock only).
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.durations_s = array("d")
        self.lateness_s = array("d")
        self.overruns = 0

    def add(self, duration_s: float, lateness_s: float) -> None:
        """Account one tick."""
        self.durations_s.append(duration_s)
        self.lateness_s.append(lateness_s)
        if duration_s > self.period_s:
            self.overruns += 1

    def summary(self) -> dict[str, Any]:
        """Counts and millisecond statistics (mean, p50, p99, max) for summary.json."""
        n = len(self.durations_s)
        out: dict[str, Any] = {"ticks": n, "period_s": self.period_s, "overruns": self.overruns}
        if n == 0:
            return out
        d = np.frombuffer(self.durations_s, dtype=np.float64) * 1e3
        j = np.frombuffer(self.lateness_s, dtype=np.float64) * 1e3
        over = d[d > self.period_s * 1e3] - self.period_s * 1e3
        out["duration_ms"] = _stats(d)
        out["jitter_ms"] = _stats(j)
        out["max_overrun_ms"] = float(over.max()) if over.size else 0.0
        return out


def _stats(values: np.ndarray) -> dict[str, float]:
    return {
        "mean": float(values.mean()),
        "p50": float(np.percentile(values, 50)),
        "p99": float(np.percentile(values, 99)),
        "max": float(values.max()),
    }
