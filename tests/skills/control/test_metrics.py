"""Metrics functions on signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from skills.metrics import force_error_stats, median_cartesian_jerk, phase_delay, tracking_rmse


def test_tracking_rmse_of_a_constant_offset_is_the_offset() -> None:
    ref = np.zeros((50, 3))
    assert tracking_rmse(ref, ref + np.array([0.0, 0.03, 0.04])) == pytest.approx(0.05)


def test_median_jerk_of_a_cubic_is_its_constant_third_derivative() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    p = np.stack([2.0 * t**3, np.zeros_like(t), np.zeros_like(t)], axis=1)
    assert median_cartesian_jerk(p, 0.01) == pytest.approx(12.0, rel=1e-6)


def test_force_error_stats() -> None:
    s = force_error_stats(np.array([9.0, 11.0, 10.0, 12.0]), 10.0)
    assert s.mean_n == pytest.approx(0.5)
    assert s.max_abs_n == pytest.approx(2.0)
    assert s.rmse_n == pytest.approx(np.sqrt(1.5))


def test_phase_delay_of_a_shifted_sinusoid() -> None:
    dt = 0.002
    t = np.arange(0.0, 10.0, dt)
    ref = np.sin(2 * np.pi * 0.2 * t)
    resp = np.sin(2 * np.pi * 0.2 * (t - 0.137))
    assert phase_delay(ref, resp, dt) == pytest.approx(0.137, abs=0.003)
