"""The Robot Raconteur JointIO and world against a served world in another process (loopback).

The conformance suite runs on ``RobotRaconteurJointIO`` against ``ambidex serve torso_dual_arm
--protocol robotraconteur`` (one server for the module; each check connects a fresh client and
leaves the robot reset and halted); the hardware's period is "latch the next robot_state" (the
served robot runs on its own clock). A robot file whose joints or limits disagree with the
service's robot_info is refused at configure with every difference listed; a world whose service
is SIGKILLed notices within 200 ms and its manager faults.
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

from ambidex.errors import ConfigError, DriverError
from ambidex.session import ControllerSpec, Lifecycle, SessionState, SetTargets
from drivers.robot_file import JointLimitOverride
from drivers.robotraconteur.client import var_value
from drivers.robotraconteur.joint_io import RobotRaconteurJointIO
from drivers.robotraconteur.robot_spec import RrRobotFile, load_rr_robot_file, spec_for_url
from drivers.robotraconteur.world import (
    RobotRaconteurWorld,
    connect_robotraconteur,
    expected_joints,
    load_description,
)
from skills.control.kinds.dls import DlsSessionParams
from skills.kinematics.model import RobotModel
from tests.drivers.conformance import CHECKS, Harness
from tests.robotraconteur.conftest import RRServed

ROBOT = "torso_dual_arm"


def detect_limit_s() -> float:
    """The loss must be seen within 200 ms (the issue's figure); on a machine loaded beyond two
    runnable threads per core the node's own threads are starved (225-265 ms measured at load
    20 on 2 cores), so the bound is 500 ms there."""
    per_core = os.getloadavg()[0] / (os.cpu_count() or 1)
    return 0.2 if per_core < 2.0 else 0.5


@pytest.fixture(scope="module")
def model() -> RobotModel:
    """System A's kinematic model (the limits the robot file expects)."""
    return load_description(ROBOT).robot_model()


def _joint_io(url: str, model: RobotModel, rr: RrRobotFile | None = None) -> RobotRaconteurJointIO:
    rr = rr or spec_for_url(url, ROBOT)
    return RobotRaconteurJointIO(rr, expected_joints(rr, model))


def _reset_robot(io: RobotRaconteurJointIO) -> None:
    """Leave the served robot as the next check expects it: no fault, halted."""
    conn = io.connection
    if conn is not None and conn.lost_reason() is None:
        conn.obj.reset_errors()
        conn.obj.command_mode = 0  # halt
    io.close()


def _harness(url: str, model: RobotModel) -> Iterator[Harness]:
    io = _joint_io(url, model)

    def period() -> None:
        if not io.sync(1.0):
            raise AssertionError(f"no robot_state from {url} within 1 s")

    def inject_fault(reason: str) -> None:
        conn = io.connection
        if conn is None:
            raise AssertionError("inject_fault before configure")
        conn.obj.setf_param("fault", var_value(reason, "string"))
        if not io.wait_state(lambda: io.fault() is not None, 2.0):
            raise AssertionError(f"the served robot did not report the fault {reason!r}")

    try:
        # the industrial drive's 0.12 s dead time plus lag: a stop takes ~0.2 s to come to rest
        yield Harness(
            io, period, inject_fault, hold_atol=2e-3, velocity=0.1, settle_s=0.5, wall_clock=True
        )
    finally:
        _reset_robot(io)


@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
def test_joint_io_conformance_over_robotraconteur(
    rr_served: RRServed, model: RobotModel, check: Callable[[Harness], None]
) -> None:
    for harness in _harness(rr_served.robot_url, model):
        check(harness)


def _write_rr_file(tmp_path: Path, url: str, **service: object) -> Path:
    data = {
        "name": "torso_dual_arm_wrong",
        "robot": ROBOT,
        "robotraconteur": {"url": url, "servo_rate_hz": 500.0, **service},
    }
    path = tmp_path / "wrong.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_robot_info_mismatch_is_refused_at_configure_listing_every_difference(
    rr_served: RRServed, model: RobotModel, tmp_path: Path
) -> None:
    path = _write_rr_file(
        tmp_path,
        rr_served.robot_url,
        joints={"arm_left_joint_1_s": "arm_left_joint_1"},  # a name the service does not have
        limit_tolerance=1e-9,
    )
    rr = load_rr_robot_file(path)
    # a limit the robot file tightens: the service reports the description's 2.356 rad
    tight = rr.robot.model_copy(
        update={"limits": {"arm_right_joint_4_u": JointLimitOverride(q_max=2.0)}}
    )
    io = _joint_io(rr_served.robot_url, model, RrRobotFile(rr.name, str(path), tight, rr.service))
    with pytest.raises(ConfigError) as err:
        io.configure()
    text = str(err.value)
    assert "robot_info disagrees with the robot file (3 differences)" in text, text
    assert "joint arm_left_joint_1_s: the service has no joint 'arm_left_joint_1'" in text
    assert "the service has joints the robot file does not map: ['arm_left_joint_1_s']" in text
    assert (
        "joint arm_right_joint_4_u (arm_right_joint_4_u): limit upper is 2.35619 on the "
        "service, 2 in the robot file" in text
    )
    assert io.lifecycle == "unconfigured"


def test_wrong_joint_count_is_refused_at_configure(rr_served: RRServed, model: RobotModel) -> None:
    rr = spec_for_url(rr_served.robot_url, ROBOT)
    groups = {"left": rr.robot.groups["left"]}  # 7 joints against the service's 15
    one_arm = rr.robot.model_copy(update={"groups": groups})
    rr = RrRobotFile("left_only", "left_only.yaml", one_arm, rr.service)
    io = _joint_io(rr_served.robot_url, model, rr)
    with pytest.raises(
        ConfigError, match=r"joint count: the service has 15 joints .* robot file 7"
    ):
        io.configure()


def test_world_notices_a_killed_service_within_200_ms_and_faults(
    rr_server_factory: Callable[..., RRServed],
) -> None:
    served = rr_server_factory(ROBOT, 0)
    world = connect_robotraconteur(served.robot_url, ROBOT)
    with world:
        arm = world.robot.arms["left"]
        handle = arm.command_position(arm.state().q)
        for _ in range(10):
            world.keepalive()
            world.advance(0.01)
        assert handle.status().state in (SessionState.OPEN, SessionState.RUNNING)
        served.process.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        assert world.liveness.wait_lost(2.0), "the loss was not noticed within 2 s"
        seen = time.monotonic()
        since = world.liveness.lost_since()
        assert since is not None
        limit = detect_limit_s()
        assert seen - killed < limit, f"noticed {1e3 * (seen - killed):.0f} ms after the kill"
        with pytest.raises(DriverError, match=r"no servo step|lost|closed"):
            for _ in range(50):
                world.keepalive()
                world.advance(0.01)
        assert world.manager.lifecycle is Lifecycle.FAULT
        assert handle.status().state is SessionState.FAILED
        # the node's closed socket, the probe's refused connect ("gone") or the state timeout
        error = handle.status().error or ""
        assert any(why in error for why in ("closed", "gone", "no robot_state")), error
        with pytest.raises(DriverError):
            arm.open_session(ControllerSpec("hold"))


def test_world_streams_a_position_session_to_the_served_robot(
    rr_served: RRServed,
) -> None:
    with connect_robotraconteur(rr_served.robot_url, ROBOT) as world:
        assert isinstance(world, RobotRaconteurWorld)
        arm = world.robot.arms["torso"]
        q0 = arm.state().q.copy()
        handle = arm.command_position(q0 + 0.05)
        t0 = world.now_s()
        while world.now_s() - t0 < 1.0:
            world.keepalive()
            world.advance(0.01)
        np.testing.assert_allclose(arm.state().q, q0 + 0.05, atol=5e-3)
        assert handle.status().state is SessionState.RUNNING
        assert world.io.skipped < 0.5 * world.io.received
        handle.close()


def test_a_step_the_servo_thread_ran_before_a_sessions_first_targets_is_not_fresh_on_that_tick(
    rr_served: RRServed,
) -> None:
    """The servo thread steps while the tick runs: a ``dls`` session stepped once on its open-time
    targets (the grippers where they are, error 0) before the leaf's first ``SetTargets``. That
    status must not read as "stepped since this tick began" (system A's visual servo took it
    for arrival and skipped the approach), and the next tick's must show the targets."""
    with connect_robotraconteur(rr_served.robot_url, ROBOT) as world:
        arm = world.robot.arms["both"]
        for k in range(1, 6):
            world.keepalive()
            world.advance(0.01)
            assert world.now_s() == k * 0.01  # the world's clock is the run's (the runner's k T)
        tick_s = world.now_s()
        handle = arm.open_session(ControllerSpec("dls", DlsSessionParams()))
        deadline = time.monotonic() + 10.0
        while not math.isfinite(handle.status().stamp_s):  # stepped on the open-time targets
            assert time.monotonic() < deadline, "the session never stepped"
            world.keepalive()  # the watchdog runs on the robot's clock meanwhile
            time.sleep(0.001)
        frames = (arm.frames["gripper_left"], arm.frames["gripper_right"])
        targets = [world.frame_pose(f) for f in frames]
        for T in targets:
            T[2, 3] += 0.10
        with world.manager.lock:  # no servo step between the targets and the read
            handle.send(SetTargets(tuple(targets)))
            early = handle.status()
        assert max(early.position_error_m) < 1e-3  # the step before the targets
        assert not early.stamp_s > tick_s, (early.stamp_s, tick_s)
        world.keepalive()
        world.advance(0.01)
        late = handle.status()
        assert late.stamp_s > tick_s
        assert min(late.position_error_m) > 0.05  # stepped on the targets, 10 cm away
        handle.close()


def test_robot_files_for_robotraconteur_load_and_name_their_services() -> None:
    for name in ("torso_dual_arm_rr", "sda10_rr"):
        rr = load_rr_robot_file(name)
        assert rr.robot.name == ROBOT and len(rr.joint_names) == 15
        assert rr.service.servo_rate_hz == 500.0 and rr.dt_s == pytest.approx(0.002)
        assert set(rr.service.cameras) == set(rr.robot.cameras)
        assert set(rr.service.ft_sensors) == set(rr.robot.ft_sensors)


def test_a_robot_file_with_unknown_joints_or_a_bad_url_is_refused_naming_the_key(
    tmp_path: Path,
) -> None:
    path = _write_rr_file(tmp_path, "rr+tcp://127.0.0.1:1?service=robot", joints={"elbow": "j3"})
    with pytest.raises(ConfigError, match=r"robotraconteur.joints: \['elbow'\] are no joints"):
        load_rr_robot_file(path)
    path = _write_rr_file(tmp_path, "tcp://127.0.0.1:1")
    with pytest.raises(
        ConfigError, match=r"robotraconteur.url: .*not a Robot Raconteur service URL"
    ):
        load_rr_robot_file(path)
    with pytest.raises(ConfigError, match=r"the tree names no scene"):
        connect_robotraconteur("rr+tcp://127.0.0.1:1?service=robot", None)
