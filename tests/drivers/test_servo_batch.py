"""Compiled batches of servo periods (``drivers.mujoco.servo_batch``) against the Python path.

Every test drives two worlds of system A's scene with the same seed through the same ticks, one
batching servo periods and one period by period (``world.batch = None``), and compares after
every tick everything a recording or a later tick reads, bit for bit.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable

import numpy as np
import pytest

from ambidex.session import (
    ControllerSpec,
    CrushMonitor,
    Freeze,
    Resume,
    SetForce,
    SetGoals,
    SetJointGoal,
    SetTargets,
    SlipMonitor,
    to_message,
)
from drivers.mujoco.world import MujocoWorld
from drivers.scenes import build_world
from skills.control.kinds.dls import DlsSessionParams
from skills.control.squeeze import SqueezeParams

TICK_S = 0.01


def _fingerprint(world: MujocoWorld) -> str:
    """What a recording and the next tick read of a world, as exact text."""
    d = world.data
    m = world.manager
    mm = m.measurement
    state = {
        "t": d.time.hex(),
        "arrays": [
            np.asarray(a).tobytes().hex()
            for a in (d.qpos, d.qvel, d.ctrl, d.act, d.qacc_warmstart, mm.q, mm.dq, mm.tau)
        ],
        "wrenches": {k: v.tobytes().hex() for k, v in mm.wrenches.items()},
        "stamp": float(mm.stamp_s).hex(),
        "steps": (m.steps, world.io.steps, m.lifecycle.value),
        "sessions": [repr(to_message(s)) for s in m.sessions()],
        "monitors": [repr(m.monitor_report(mid)) for mid in m.attached_monitors()],
    }
    return json.dumps(state)


Script = Callable[[MujocoWorld, int, dict[str, object]], None]
"""One tick of a test: (world, tick, the world's own scratch); it advances the world."""


def _twins(script: Script, ticks: int) -> tuple[MujocoWorld, MujocoWorld]:
    """Run ``ticks`` ticks of ``script`` on a batching and a Python world, comparing them
    after every tick."""
    batched = build_world("torso_dual_arm", seed=1)
    python = build_world("torso_dual_arm", seed=1)
    python.batch = None
    scratch: tuple[dict[str, object], dict[str, object]] = ({}, {})
    for tick in range(ticks):
        script(batched, tick, scratch[0])
        script(python, tick, scratch[1])
        if _fingerprint(batched) != _fingerprint(python):
            pytest.fail(f"tick {tick}: the batched world differs from the Python one")
    return batched, python


def _targets_beside_box(world: MujocoWorld) -> tuple[np.ndarray, ...]:
    both = world.robot.arms["both"]
    T_box = world.ground_truth.object_pose("box")
    targets = []
    for frame, side in (("left_gripper", 1.0), ("right_gripper", -1.0)):
        T = both.frame_pose(frame)
        T[:3, 3] = T_box[:3, 3] + [0.0, side * 0.152, 0.0]  # 2 mm off the 0.30 m wide box
        targets.append(T)
    return tuple(targets)


def test_a_squeeze_under_slip_and_crush_monitors_batches_bit_for_bit_through_a_trip() -> None:
    def script(world: MujocoWorld, t: int, own: dict[str, object]) -> None:
        both = world.robot.arms["both"]
        if t == 0:
            spec = ControllerSpec(
                "dls",
                DlsSessionParams(squeeze=SqueezeParams(force_n=10.0)),
                monitors=(SlipMonitor(min_force_n=4.0), CrushMonitor(max_force_n=9.0)),
            )
            own["grasp"] = both.open_session(spec)
        grasp = own["grasp"]
        if t == 0:
            grasp.send(SetTargets(_targets_beside_box(world)))  # type: ignore[attr-defined]
        if t == 250:
            grasp.send(SetForce(10.0))  # type: ignore[attr-defined]
        if t == 420:  # a smoother starts moving (the held box rises 2 cm)
            goals = [T.copy() for T in _targets_beside_box(world)]
            for T in goals:
                T[2, 3] += 0.02
            grasp.send(SetGoals(tuple(goals)))  # type: ignore[attr-defined]
            # a slip threshold 3 N below the force now: it arms at once, and the force, easing
            # by 0.3-0.4 N per tick in the lift, falls below it while the smoother moves
            force = grasp.status().squeeze_force_n  # type: ignore[attr-defined]
            both.attach_monitor(SlipMonitor(min_force_n=force - 3.0))
        world.keepalive()
        world.advance(TICK_S)

    batched, _ = _twins(script, 470)
    manager = batched.manager
    trips = [manager.monitor_report(mid).trip for mid in manager.attached_monitors()]
    assert batched.batch is not None and batched.batch.periods > 2000
    # slip (the squeeze's first contact), crush (the squeeze), slip (in the lift): each
    # stopped a batch where its evaluation changed
    seen = [(trip.monitor, trip.stamp_s > 4.2) for trip in trips if trip is not None]
    assert seen == [("slip", False), ("crush", False), ("slip", True)], trips


def test_a_lapsed_keepalive_and_a_nan_target_stop_a_batch_where_the_python_path_acts() -> None:
    def script(world: MujocoWorld, t: int, own: dict[str, object]) -> None:
        both = world.robot.arms["both"]
        if t == 0:
            own["dls"] = both.open_session(ControllerSpec("dls", DlsSessionParams()))
            targets = [both.frame_pose(f) for f in ("left_gripper", "right_gripper")]
            targets[0][0, 3] += 0.03
            own["dls"].send(SetTargets(tuple(targets)))  # type: ignore[attr-defined]
        if t == 60:  # the next keep-alive comes 0.137 s later: the watchdog fires mid-batch
            world.advance(0.137)
            assert world.manager.lifecycle.value == "held"
        elif t == 80:
            bad = [both.frame_pose(f) for f in ("left_gripper", "right_gripper")]
            bad[1][2, 3] = math.nan
            own["dls"].send(SetTargets(tuple(bad)))  # type: ignore[attr-defined]
        world.keepalive()
        world.advance(TICK_S)

    batched, _ = _twins(script, 100)
    states = [s.state.value for s in batched.manager.sessions()]
    assert batched.batch is not None and batched.batch.periods > 500
    assert states == ["running"] and batched.manager.sessions()[0].kind == "hold", states


def test_a_probe_wrapping_the_physics_step_sees_every_period() -> None:
    world = build_world("torso_dual_arm", seed=1)
    simulate = world.io.simulate
    calls = []

    def probe() -> None:
        simulate()
        calls.append(world.data.time)

    world.io.simulate = probe  # type: ignore[method-assign]
    for _ in range(20):
        world.keepalive()
        world.advance(TICK_S)
    assert world.batch is not None and world.batch.periods == 0
    assert len(calls) == world.manager.steps == 100


def test_a_joint_trajectory_batches_its_commands_tabled_ahead_bit_for_bit() -> None:
    """A ``joint_trajectory`` session beside holds (``JointTrajectorySession.batch_positions``),
    retargeted mid-motion, frozen and resumed."""

    def script(world: MujocoWorld, t: int, own: dict[str, object]) -> None:
        arm = world.robot.arms["left"]
        if t == 0:
            own["move"] = arm.open_session(ControllerSpec("joint_trajectory", {}))
            own["goal"] = arm.state().q + 0.2
            own["move"].send(SetJointGoal(own["goal"]))  # type: ignore[attr-defined]
        if t == 15:
            own["move"].send(SetJointGoal(own["goal"] - 0.3))  # type: ignore[attr-defined, operator]
        if t == 30:
            own["move"].send(Freeze())  # type: ignore[attr-defined]
        if t == 35:
            own["move"].send(Resume())  # type: ignore[attr-defined]
        world.keepalive()
        world.advance(TICK_S)

    batched, _ = _twins(script, 70)
    assert batched.batch is not None and batched.batch.periods > 300, batched.batch.periods
