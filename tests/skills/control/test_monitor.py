"""Guard latches keep the first servo step on which their condition held."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from ambidex.errors import SkillError
from ambidex.servo import ServoInput
from skills.control.monitor import CrushLatch, LimitLatch, MonitorList, SlipLatch
from skills.control.orientation import matrix_from_rotation_vector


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


def _pose(rotvec: tuple[float, float, float], p_m: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = matrix_from_rotation_vector(np.array(rotvec))
    T[:3, 3] = p_m
    return T


def test_slip_latch_trips_when_the_object_moves_in_the_gripper_frame_not_with_the_gripper() -> None:
    latch = SlipLatch(5.0, max_object_motion_m=0.02)
    T_g = _pose((0.0, 0.0, 0.5), (0.4, 0.1, 0.9))
    T_box = _pose((0.1, 0.0, 0.0), (0.5, 0.1, 0.9))
    latch.observe_object(0.0, T_g, T_box)  # the reference
    # gripper and box turn and move together by 10 cm and 0.8 rad: no slip
    T_move = _pose((0.0, 0.8, 0.0), (0.1, -0.05, 0.02))
    latch.observe_object(0.1, T_move @ T_g, T_move @ T_box)
    assert latch.trip is None
    T_slid = T_box.copy()
    T_slid[:3, 3] += T_g[:3, :3] @ np.array([0.0, 0.0, -0.015])
    latch.observe_object(0.2, T_g, T_slid)  # 15 mm in the gripper frame: below 20 mm
    assert latch.trip is None
    T_slid[:3, 3] += T_g[:3, :3] @ np.array([0.0, 0.0, -0.01])
    latch.observe_object(0.3, T_g, T_slid)
    latch.observe_object(0.4, T_g, T_box @ _pose((0, 0, 0), (0.0, 0.0, -0.2)))
    trip = latch.trip
    assert trip is not None and trip.guard == "slip" and trip.stamp_s == 0.3
    assert trip.value == pytest.approx(0.025) and trip.threshold == 0.02
    assert "25.0 mm" in trip.message and "20.0 mm" in trip.message
    latch.reset()
    latch.observe_object(0.5, T_g, T_slid)  # a reset takes a new reference
    assert latch.trip is None


def test_slip_latch_without_a_motion_threshold_ignores_the_object_and_rejects_bad_ones() -> None:
    latch = SlipLatch(5.0)
    latch.observe_object(0.0, np.eye(4), np.eye(4))
    latch.observe_object(0.1, np.eye(4), _pose((0, 0, 0), (1.0, 0.0, 0.0)))
    assert latch.trip is None
    with pytest.raises(SkillError, match=r"-0\.01"):
        SlipLatch(5.0, max_object_motion_m=-0.01)
    with pytest.raises(SkillError, match=r"got 0\.0"):
        SlipLatch(0.0)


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
