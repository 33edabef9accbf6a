"""Metrics functions on signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.control.orientation import matrix_from_rotation_vector
from skills.metrics import (
    LiftRecord,
    force_error_stats,
    median_cartesian_jerk,
    phase_delay,
    rms,
    tilt_deg,
    tracking_rmse,
)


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


def test_tilt_is_the_angle_between_the_z_axes_and_ignores_turns_about_z() -> None:
    R0 = matrix_from_rotation_vector(np.array([0.1, 0.2, 0.0]))
    about_z = R0 @ matrix_from_rotation_vector(np.array([0.0, 0.0, 1.2]))
    assert tilt_deg(R0, about_z) == pytest.approx(0.0, abs=1e-5)
    axis = np.cross(R0[:, 2], [1.0, 0.0, 0.0])  # perpendicular to the z axis
    axis *= np.radians(30.0) / np.linalg.norm(axis)
    tipped = matrix_from_rotation_vector(axis) @ R0
    assert tilt_deg(R0, tipped) == pytest.approx(30.0, abs=1e-9)
    assert tilt_deg(np.eye(3), np.diag([1.0, -1.0, -1.0])) == pytest.approx(180.0)


def test_rms_of_a_sine_is_its_amplitude_over_root_two_and_empty_is_an_error() -> None:
    t = np.linspace(0.0, 1.0, 1000, endpoint=False)
    assert rms(0.3 * np.sin(2 * np.pi * 5 * t)) == pytest.approx(0.3 / np.sqrt(2), rel=1e-9)
    with pytest.raises(SkillError, match="no samples"):
        rms(np.array([]))


def test_lift_record_keeps_the_longest_unbroken_time_up_and_the_largest_lift() -> None:
    record = LiftRecord(0.08)
    for t, lift in ((0.0, 0.0), (1.0, 0.09), (2.5, 0.10), (3.0, 0.05), (4.0, 0.12), (4.5, 0.11)):
        record.update(t, lift)
    assert record.held_s == pytest.approx(1.5)  # 1.0-2.5 s; the later stretch is 0.5 s
    assert record.max_lift_m == pytest.approx(0.12)
    with pytest.raises(SkillError, match="min_lift_m"):
        LiftRecord(0.0)
