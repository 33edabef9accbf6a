"""Guard latches keep the first servo step on which their condition held."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ambidex.servo import ServoInput
from skills.control.monitor import CrushLatch, LimitLatch, MonitorList, SlipLatch


@dataclass
class _Status:
    squeeze_force_n: float
    frame_positions_m: tuple[np.ndarray, ...] = ()


def _inp(t: float, q: np.ndarray | None = None) -> ServoInput:
    q = np.zeros(2) if q is None else q
    return ServoInput(t, 0.002, ("a", "b"), q, q * 0, q * 0, q * 0)


def test_slip_latch_arms_on_the_grasp_and_keeps_the_first_low_force_step() -> None:
    latch = SlipLatch(5.0)
    monitors = MonitorList()
    monitors.attach(latch)
    forces = [0.0, 2.0, 9.0, 10.0, 6.0, 4.9, 3.0, 8.0]
    for k, f in enumerate(forces):
        monitors.observe(_inp(0.002 * k), _Status(f))
    assert latch.trip is not None
    assert latch.trip.stamp_s == 0.002 * 5 and latch.trip.value == 4.9  # not the 0 before the grasp
    latch.reset()
    assert latch.trip is None and not latch.armed


def test_slip_latch_trips_on_a_lost_reading_after_the_grasp() -> None:
    latch = SlipLatch(5.0)
    latch.observe(_inp(0.0), _Status(10.0))
    latch.observe(_inp(0.002), _Status(float("nan")))
    assert latch.trip is not None and "lost" in latch.trip.message


def test_crush_latch_names_force_and_threshold() -> None:
    latch = CrushLatch(25.0)
    for k, f in enumerate([10.0, 24.9, 25.1, 30.0]):
        latch.observe(_inp(0.002 * k), _Status(f))
    assert latch.trip is not None and latch.trip.stamp_s == 0.004
    assert "25.10 N" in latch.trip.message and "25.00 N" in latch.trip.message


def test_limit_latch_catches_joints_and_workspace() -> None:
    latch = LimitLatch(("a", "b"), np.array([-1.0, -1.0]), np.array([1.0, 1.0]), 0.05)
    latch.observe(_inp(0.0, np.array([0.9, 0.0])), None)
    assert latch.trip is None
    latch.observe(_inp(0.002, np.array([0.96, 0.0])), None)
    assert latch.trip is not None and latch.trip.guard == "joint_limit"
    assert "joint a" in latch.trip.message
    ws = LimitLatch(("a", "b"), -np.ones(2), np.ones(2), 0.0, np.zeros(3), np.ones(3))
    ws.observe(_inp(0.0), _Status(0.0, (np.array([0.5, 0.5, 0.5]),)))
    assert ws.trip is None
    ws.observe(_inp(0.002), _Status(0.0, (np.array([0.5, 1.2, 0.5]),)))
    assert ws.trip is not None and ws.trip.guard == "workspace"
