"""Compiled batches of a torque arm's servo periods (``servo_batch.run_torque_periods``: the
``hybrid`` sessions, holds, the impedance drive) against the Python path, on system B's scene.

Two worlds of the ``dual_panda`` scene with the same seed run the same ticks, one batching and
one period by period (``world.batch = None``); after every tick everything a recording or a
later tick reads must be equal bit for bit (``test_servo_batch._fingerprint``).
"""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.session import (
    ControllerSpec,
    CrushMonitor,
    FollowPlan,
    SetForce,
    SetTargets,
    SlipMonitor,
)
from drivers.mujoco.world import MujocoWorld
from drivers.scenes import build_world
from skills.control.kinds.hybrid import HybridSessionParams
from tests.drivers.test_servo_batch import TICK_S, _fingerprint


def _twins(script, ticks: int, own: dict[str, object]) -> MujocoWorld:  # type: ignore[no-untyped-def]
    batched = build_world("dual_panda", seed=1, options={"randomize": False})
    python = build_world("dual_panda", seed=1, options={"randomize": False})
    python.batch = None
    scratch: tuple[dict[str, object], dict[str, object]] = (own, {})
    for tick in range(ticks):
        script(batched, tick, scratch[0])
        script(python, tick, scratch[1])
        if _fingerprint(batched) != _fingerprint(python):
            pytest.fail(f"tick {tick}: the batched world differs from the Python one")
    return batched


def test_two_hybrid_sessions_retarget_push_and_follow_a_plan_bit_for_bit() -> None:
    def script(world: MujocoWorld, t: int, own: dict[str, object]) -> None:
        arms = world.robot.arms
        if t == 0:
            for name in ("left", "right"):
                own[name] = arms[name].open_session(ControllerSpec("hybrid", HybridSessionParams()))
                arms[name].attach_monitor(CrushMonitor(max_force_n=500.0))
        if t == 20:
            T = arms["left"].frame_pose(arms["left"].frames["tip"]).copy()
            T[:3, 3] += (0.0, 0.02, 0.01)
            own["left"].send(SetTargets((T,)))  # type: ignore[attr-defined]
        if t == 40:
            own["right"].send(SetForce(5.0, enabled=True))  # type: ignore[attr-defined]
            arms["right"].attach_monitor(SlipMonitor(min_force_n=1.0))
        if t == 50:  # a 0.25 s plan: 2 cm up, its targets sampled ahead for the batch
            T = arms["right"].frame_pose(arms["right"].frames["tip"]).copy()
            stamps = np.linspace(0.0, 0.25, 26)
            poses = np.repeat(T[None, None], stamps.size, axis=0)
            poses[:, 0, 2, 3] += 0.02 * stamps / 0.25
            velocities = np.zeros((stamps.size, 1, 3))
            velocities[:-1, 0, 2] = 0.08
            own["right"].send(FollowPlan(stamps, poses, velocities))  # type: ignore[attr-defined]
        if t in (52, 74) and world.batch is not None:
            own[f"batched_{t}"] = world.batch.periods
        world.keepalive()
        world.advance(TICK_S)

    own: dict[str, object] = {}
    batched = _twins(script, 90, own)
    moving = own["batched_74"] - own["batched_52"]  # type: ignore[operator]
    assert moving > 200, moving  # of the plan's 220 periods in between
    assert batched.batch is not None and batched.batch.periods > 700, batched.batch.periods
    right = batched.robot.arms["right"]
    finished = [s.finished for s in batched.manager.sessions() if s.arm == "right"]
    assert finished == [True], finished  # the plan ended (in Python, its last period)
    assert right.frame_pose(right.frames["tip"])[2, 3] > 0.0
