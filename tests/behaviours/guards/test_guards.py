"""Guards on the real MuJoCo scenes: they trip at servo rate and fail closed when blind."""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from ambidex.errors import BehaviourError, DriverError
from ambidex.session import ControllerSpec, ServoStatus
from behaviours.control.move_to_joints import MoveToJoints, MoveToJointsParams
from behaviours.control.squeeze_to_force import SqueezeToForce, SqueezeToForceParams
from behaviours.guards.common import FIRST_EVALUATION_WITHIN_S
from behaviours.guards.crush_guard import CrushGuard, CrushGuardParams
from behaviours.guards.limit_guard import LimitGuard, LimitGuardParams
from behaviours.guards.slip_guard import SlipGuard, SlipGuardParams
from drivers.interfaces import Arm
from drivers.scenes import build_world
from tests.behaviours.control.harness import Harness, set_key, torso_world
from tests.behaviours.guards.scripted_grip import KIND, ScriptedGripParams

TICK_S = 0.01


def _done(statuses: list[Status]) -> bool:
    return statuses[0] is not Status.RUNNING


def _tick_until_done(h: Harness, guard: py_trees.behaviour.Behaviour, seconds: float) -> float:
    """Tick ``guard`` until it finishes; the run time of the tick that finished it [s]."""
    statuses = h.run([guard], seconds, until=_done)
    assert statuses == [Status.FAILURE], guard.feedback_message
    return h.world.now_s()


def _servo_period_s(arm: Arm) -> float:
    return 1.0 / arm.servo_rate_hz


def test_slip_guard_fails_within_one_tick_when_a_hold_replaces_a_controller_that_raised() -> None:
    with torso_world() as world:
        h = Harness(world)
        arm = world.robot.arms["left"]
        grip = arm.open_session(ControllerSpec(KIND, ScriptedGripParams(raise_at_s=0.5)))
        guard = SlipGuard("slip", SlipGuardParams(arm="left", min_force_n=5.0))
        h.setup(guard)
        assert h.run([guard], 0.45) == [Status.RUNNING]
        assert guard.feedback_message.startswith("clear")
        failed_at = _tick_until_done(h, guard, 0.5)
        # the controller raised on the first servo step at or after 0.5 s; the next tick fails
        assert 0.5 <= failed_at <= 0.5 + TICK_S + 1e-9
        assert grip.status().state == "failed"
        assert KIND in (grip.status().error or "")
        trip = guard.last_report.trip if guard.last_report else None
        assert trip is not None and trip.monitor == "unobservable"
        assert 0.5 <= trip.stamp_s < 0.5 + 2 * _servo_period_s(arm)
        assert "grip force" in guard.feedback_message and "hold" in guard.feedback_message


def test_a_force_reported_under_another_name_fails_the_slip_guard_instead_of_looking_clear() -> (
    None
):
    # the measured defect: a controller whose force field was renamed made SlipLatch never trip.
    # The snapshot is a typed record, so the rename cannot be written at all...
    with pytest.raises(TypeError):
        ServoStatus(session="s", kind="k", arm="left", contact_force_n=0.5)  # type: ignore[call-arg]
    # ...and a force published anywhere but the typed field leaves the guard blind: it fails.
    with torso_world() as world:
        h = Harness(world)
        world.robot.arms["left"].open_session(
            ControllerSpec(KIND, ScriptedGripParams(force_n=0.5, report="detail"))
        )
        guard = SlipGuard("slip", SlipGuardParams(arm="left", min_force_n=5.0))
        h.setup(guard)
        assert h.run([guard], 0.01) == [Status.RUNNING]  # attached this tick: no step yet
        failed_at = _tick_until_done(h, guard, 0.1)
        assert failed_at == pytest.approx(TICK_S)  # the first tick after a servo step
        assert guard.feedback_message.startswith("unobservable")
        assert "grip force" in guard.feedback_message
        assert h.metrics.metrics["slip.tripped_s"] <= TICK_S


def test_slip_guard_trips_on_the_servo_step_the_typed_grip_force_falls() -> None:
    with torso_world() as world:
        h = Harness(world)
        world.robot.arms["left"].open_session(
            ControllerSpec(KIND, ScriptedGripParams(force_n=8.0, falls_to_n=0.5, fall_at_s=0.3))
        )
        guard = SlipGuard("slip", SlipGuardParams(arm="left", min_force_n=5.0))
        h.setup(guard)
        assert h.run([guard], 0.295) == [Status.RUNNING]
        failed_at = _tick_until_done(h, guard, 0.2)
        assert failed_at <= 0.3 + TICK_S + 1e-9
        trip = guard.last_report.trip if guard.last_report else None
        assert trip is not None and trip.monitor == "slip"
        assert trip.value == pytest.approx(0.5) and trip.threshold == pytest.approx(5.0)
        assert "0.50 N fell below the slip threshold 5.00 N" in guard.feedback_message


def test_crush_guard_fails_within_one_tick_of_an_ft_dropout_naming_the_sensor() -> None:
    faults = {"faults": {"dropouts": [{"sensor": "left_ft", "start_s": 0.3}]}}
    with build_world("torso_dual_arm", 1, {"randomize": False, **faults}) as world:
        h = Harness(world)
        world.robot.arms["left"].hold()
        guard = CrushGuard("crush", CrushGuardParams(arm="left", max_force_n=25.0))
        h.setup(guard)
        assert h.run([guard], 0.3) == [Status.RUNNING]
        assert guard.feedback_message.startswith("clear")
        failed_at = _tick_until_done(h, guard, 0.1)
        assert failed_at <= 0.3 + TICK_S + 1e-9
        assert "unobservable" in guard.feedback_message and "left_ft" in guard.feedback_message


def test_on_unobservable_ignore_keeps_the_crush_guard_running_through_the_dropout() -> None:
    faults = {"faults": {"dropouts": [{"sensor": "left_ft", "start_s": 0.1}]}}
    with build_world("torso_dual_arm", 1, {"randomize": False, **faults}) as world:
        h = Harness(world)
        world.robot.arms["left"].hold()
        guard = CrushGuard(
            "crush", CrushGuardParams(arm="left", max_force_n=25.0, on_unobservable="ignore")
        )
        h.setup(guard)
        assert h.run([guard], 0.5) == [Status.RUNNING]


def test_a_guard_the_arm_can_never_observe_is_a_setup_error() -> None:
    # system C's Panda: position drive, no F/T sensor: no force can ever be seen on it
    with build_world("arm_hand", 0, {}) as world:
        h = Harness(world)
        guard = CrushGuard("crush", CrushGuardParams(arm="arm"))
        with pytest.raises(BehaviourError, match="crush: arm 'arm' cannot evaluate this guard"):
            h.setup(guard)


def test_a_monitor_that_no_servo_step_evaluates_is_not_clear() -> None:
    with torso_world() as world:
        h = Harness(world)
        guard = LimitGuard("limits", LimitGuardParams(arm="left"))
        h.setup(guard)
        assert h.run([guard], 0.05) == [Status.RUNNING]
        h.bus.deliver(world.now_s())
        guard.tick_once()  # sees the servo steps of the last advance
        evaluated = guard.last_report.stamp_s if guard.last_report else math.nan
        assert math.isfinite(evaluated) and guard.status is Status.RUNNING
        # the run's clock moves on but no servo step runs (a stalled driver)
        h.bus.deliver(world.now_s() + TICK_S)
        guard.tick_once()
        assert guard.status is Status.FAILURE
        assert f"not evaluated since t={evaluated:.3f} s" in guard.feedback_message


def test_a_first_evaluation_is_waited_for_within_the_deadman_period_then_blind() -> None:
    # a real-time remote world reports a new monitor's first evaluation a servo period and a
    # message after the attach, which can be after the next tick: it is waited for within
    # FIRST_EVALUATION_WITHIN_S, and a monitor still never evaluated after that fails
    with torso_world() as world:
        h = Harness(world)
        guard = LimitGuard("limits", LimitGuardParams(arm="left"))
        h.setup(guard)
        t0 = world.now_s()
        h.bus.deliver(t0)
        guard.tick_once()  # attaches; no servo step runs from here on (the world is not advanced)
        k = 1
        while k * TICK_S <= FIRST_EVALUATION_WITHIN_S - 1e-9:
            h.bus.deliver(t0 + k * TICK_S)
            guard.tick_once()
            assert guard.status is Status.RUNNING, k
            assert guard.feedback_message == "waiting for the first servo step"
            k += 1
        h.bus.deliver(t0 + FIRST_EVALUATION_WITHIN_S + TICK_S)
        guard.tick_once()
        assert guard.status is Status.FAILURE
        assert "was not evaluated on any servo step since it was attached" in guard.feedback_message


def test_limit_guard_latches_on_the_servo_step_a_joint_enters_the_margin() -> None:
    with torso_world() as world:
        h = Harness(world)
        arm = world.robot.arms["left"]
        k = 5  # arm_left_joint_6_b, from 1.59 rad towards its 1.92 rad limit
        goal = np.asarray(arm.home).copy()
        goal[k] = arm.limits.q_max[k] - 0.005
        move = MoveToJoints("move", MoveToJointsParams(arm="left", positions_rad=tuple(goal)))
        guard = LimitGuard("limits", LimitGuardParams(arm="left", joint_margin_rad=0.02))
        h.setup(move, guard)
        ticks: list[tuple[float, float]] = []
        statuses = h.run(
            [move, guard],
            6.0,
            until=lambda s: s[1] is Status.FAILURE,
            each=lambda t: ticks.append((t, float(arm.state().q[k]))),
        )
        assert statuses[1] is Status.FAILURE
        trip = guard.last_report.trip if guard.last_report else None
        assert trip is not None and trip.monitor == "joint_limit"
        assert "arm_left_joint_6_b" in trip.message
        edge = arm.limits.q_max[k] - 0.02
        # the trip lies strictly between the last tick outside the margin and the first inside:
        # it was caught on a servo step, not at the tick rate
        before = max(t for t, q in ticks if q <= edge)
        after = min(t for t, q in ticks if q > edge)
        assert before < trip.stamp_s <= after
        assert trip.value > edge


def test_slip_guard_fails_when_the_box_estimate_slides_2_cm_along_the_gripper() -> None:
    with torso_world() as world:
        h = Harness(world)
        arm = world.robot.arms["both"]
        T_box = np.eye(4)
        T_box[:3, 3] = arm.frame_pose("left_gripper")[:3, 3] + [0.0, -0.15, 0.0]
        set_key("/box/pose", T_box)
        # nothing squeezes here: the force check is opted out explicitly, the box check stays
        guard = SlipGuard(
            "slip", SlipGuardParams(box_pose_key="/box/pose", on_unobservable="ignore")
        )
        h.setup(guard)
        assert h.run([guard], 0.05) == [Status.RUNNING]
        T_slid = T_box.copy()
        T_slid[2, 3] -= 0.021
        set_key("/box/pose", T_slid)
        assert h.run([guard], 0.02, until=_done) == [Status.FAILURE]
        assert "21.0 mm" in guard.feedback_message and "20.0 mm" in guard.feedback_message
        py_trees.blackboard.Blackboard.clear()


def test_a_guard_detaches_its_monitor_when_halted() -> None:
    with torso_world() as world:
        h = Harness(world)
        guard = LimitGuard("limits", LimitGuardParams(arm="left"))
        h.setup(guard)
        assert h.run([guard], 0.03) == [Status.RUNNING]
        handle = guard._monitor
        assert handle is not None
        guard.stop(Status.INVALID)
        assert guard._monitor is None
        with pytest.raises(DriverError, match="is not attached"):
            handle.report()


def test_slip_guard_beside_a_real_squeeze_fails_within_one_tick_of_an_ft_dropout() -> None:
    faults = {"faults": {"dropouts": [{"sensor": "right_ft", "start_s": 0.3}]}}
    with build_world("torso_dual_arm", 1, {"randomize": False, **faults}) as world:
        h = Harness(world)
        squeeze = SqueezeToForce("squeeze", SqueezeToForceParams())  # the dls kind's squeeze
        guard = SlipGuard("slip", SlipGuardParams(arm="both", min_force_n=5.0))
        h.setup(squeeze, guard)
        assert h.run([guard, squeeze], 0.3) == [Status.RUNNING, Status.RUNNING]
        assert guard.feedback_message.startswith("clear")
        statuses = h.run([guard, squeeze], 0.1, until=_done)
        assert statuses[0] is Status.FAILURE, guard.feedback_message
        assert world.now_s() <= 0.3 + TICK_S + 1e-9
        assert guard.feedback_message.startswith("unobservable at t=0.30")
        assert "grip force" in guard.feedback_message
        py_trees.blackboard.Blackboard.clear()


def test_a_workspace_box_is_watched_while_an_arm_homes_and_is_blind_under_a_hold() -> None:
    with torso_world() as world:
        h = Harness(world)
        arm = world.robot.arms["left"]
        z = float(arm.frame_pose(arm.frames["gripper"])[2, 3])
        box = {"workspace_lower_m": (-5.0, -5.0, -5.0), "workspace_upper_m": (5.0, 5.0, z - 0.05)}
        home = MoveToJoints(
            "home", MoveToJointsParams(arm="left", positions_rad=tuple(np.asarray(arm.home)))
        )
        guard = LimitGuard("limits", LimitGuardParams(arm="left", **box))
        h.setup(home, guard)
        statuses = h.run([home, guard], 0.1, until=lambda s: s[1] is Status.FAILURE)
        assert statuses[1] is Status.FAILURE
        trip = guard.last_report.trip if guard.last_report else None
        assert trip is not None and trip.monitor == "workspace"
        assert trip.value == pytest.approx(z, abs=0.01) and trip.threshold == pytest.approx(
            z - 0.05
        )
        # a hold reports no task frames: the same box cannot be watched, and the guard says so
        arm.hold()
        blind = LimitGuard("limits_blind", LimitGuardParams(arm="left", **box))
        h.setup(blind)
        assert h.run([blind], 0.1, until=_done) == [Status.FAILURE]
        assert "unobservable" in blind.feedback_message
        assert "task frames" in blind.feedback_message
