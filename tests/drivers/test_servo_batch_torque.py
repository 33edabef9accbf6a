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
    Freeze,
    JointLimitMonitor,
    Resume,
    SetForce,
    SetGoals,
    SetJointGoal,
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


def test_joint_trajectories_and_holds_on_torque_arms_batch_bit_for_bit() -> None:
    """Position sessions only (no ``hybrid`` session): the holds and the ``joint_trajectory``
    sessions' commands tabled ahead, through a retarget, a joint-limit trip mid-motion, a
    freeze mid-motion and a resume."""

    def script(world: MujocoWorld, t: int, own: dict[str, object]) -> None:
        arms = world.robot.arms
        if t == 5:
            for name, step in (("left", 0.3), ("right", -0.1)):
                ctx = arms[name].context()
                q = arms[name].state().q
                toward = np.where(ctx.q_max - q < q - ctx.q_min, 1.0, -1.0)  # the nearer limit
                own[f"goal_{name}"] = goal = q + abs(step) * toward
                own[name] = arms[name].open_session(ControllerSpec("joint_trajectory", {}))
                own[name].send(SetJointGoal(goal))  # type: ignore[attr-defined]
            arms["right"].attach_monitor(JointLimitMonitor())
        if t == 20:  # a margin the left arm crosses on its way to the goal: a trip mid-batch
            ctx = arms["left"].context()
            q, goal = arms["left"].state().q, own["goal_left"]
            now = min(np.minimum(q - ctx.q_min, ctx.q_max - q))
            then = min(np.minimum(goal - ctx.q_min, ctx.q_max - goal))  # type: ignore[operator]
            limit = JointLimitMonitor(margin_rad=(now + then) / 2)
            own["limit"] = arms["left"].attach_monitor(limit)
        if t == 40:
            own["right"].send(Freeze())  # type: ignore[attr-defined]
        if t == 50:
            own["right"].send(Resume())  # type: ignore[attr-defined]
        if t == 60:  # retarget the left arm (back half way)
            q = arms["left"].state().q
            own["left"].send(SetJointGoal(q + 0.5 * (q - own["goal_left"])))  # type: ignore[attr-defined, operator]
        world.keepalive()
        world.advance(TICK_S)

    own: dict[str, object] = {}
    batched = _twins(script, 90, own)
    assert batched.batch is not None and batched.batch.periods > 700, batched.batch.periods
    trip = batched.manager.monitor_report(own["limit"].monitor_id).trip  # type: ignore[attr-defined]
    assert trip is not None and trip.stamp_s > 0.2, trip
    kinds = sorted(s.kind for s in batched.manager.sessions())
    assert kinds == ["joint_trajectory"] * 2, kinds


def test_a_hybrid_setgoals_smoother_stepped_ahead_batches_bit_for_bit() -> None:
    """A ``hybrid`` session's ``SetGoals`` smoother, its poses done ahead for the batch
    (``HybridSession.batch_targets``), retargeted while it moves, under a crush monitor that
    trips mid-batch (the stopped period's smoother pose is taken by the Python step), then
    stopped by a ``SetTargets``; the other arm's plan ends meanwhile."""

    def script(world: MujocoWorld, t: int, own: dict[str, object]) -> None:
        arms = world.robot.arms
        if t == 0:
            for name in ("left", "right"):
                own[name] = arms[name].open_session(ControllerSpec("hybrid", HybridSessionParams()))
        tip = arms["left"].frame_pose(arms["left"].frames["tip"]).copy()
        if t in (5, 25):  # 4 cm along world x, then back 2 cm while it still moves
            tip[0, 3] += 0.04 if t == 5 else -0.02
            own["left"].send(SetGoals((tip,)))  # type: ignore[attr-defined]
        if t == 10:  # the observer's 0.8 mN as the tip moves trips it mid-batch
            own["crush"] = arms["left"].attach_monitor(CrushMonitor(max_force_n=4e-4))
        if t == 8:  # the right arm's short plan ends inside the smoother's batches
            T = arms["right"].frame_pose(arms["right"].frames["tip"]).copy()
            stamps = np.linspace(0.0, 0.1, 11)
            poses = np.repeat(T[None, None], stamps.size, axis=0)
            poses[:, 0, 2, 3] += 0.01 * stamps / 0.1
            own["right"].send(FollowPlan(stamps, poses, None))  # type: ignore[attr-defined]
        if t == 60:
            own["left"].send(SetTargets((tip,)))  # type: ignore[attr-defined]
        world.keepalive()
        world.advance(TICK_S)

    own: dict[str, object] = {}
    batched = _twins(script, 75, own)
    assert batched.batch is not None and batched.batch.periods > 650, batched.batch.periods
    finished = {s.arm: s.finished for s in batched.manager.sessions()}
    assert finished == {"left": True, "right": True}, finished
    trip = batched.manager.monitor_report(own["crush"].monitor_id).trip  # type: ignore[attr-defined]
    assert trip is not None and 0.1 < trip.stamp_s < 0.25, trip


def test_a_dls_session_on_a_torque_arm_runs_in_python_beside_batchable_holds() -> None:
    """A ``dls`` session on a torque arm is not the torque kernel's (it runs holds, tables and
    ``hybrid`` sessions only): its periods run in Python, so it steps and reports its frames
    (the torque batch once ignored it while the other arm's hold was batchable)."""

    def script(world: MujocoWorld, t: int, own: dict[str, object]) -> None:
        if t == 0:
            own["dls"] = world.robot.arms["left"].open_session(ControllerSpec("dls"))
        if t == 3:
            pose = np.array(own["dls"].status().frame_poses[0])  # type: ignore[attr-defined]
            pose[2, 3] += 0.02
            own["dls"].send(SetTargets((pose,)))  # type: ignore[attr-defined]
        world.keepalive()
        world.advance(TICK_S)

    own: dict[str, object] = {}
    _twins(script, 20, own)
    status = own["dls"].status()  # type: ignore[attr-defined]
    assert status.stamp_s > 0.0 and len(status.frame_poses) == 1, status
