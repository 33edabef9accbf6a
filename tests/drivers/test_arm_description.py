"""One description record behind every arm: what ManagedArm and RemoteArm say they are."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from ambidex.errors import DriverError
from ambidex.servo import CommandMode
from drivers.arm_description import ArmDescription
from drivers.double_integrator import DoubleIntegrator
from drivers.interfaces import JointLimits
from drivers.managed_arm import ManagedArm
from drivers.servo_manager import ServoManager
from drivers.world_streams import NoOperatorStreams

JOINTS = ("x0", "x2")
FRAMES = {"gripper": "palm", "ft": "wrist"}


def _limits(n: int = 2) -> JointLimits:
    return JointLimits(-np.ones(n), np.ones(n), 2 * np.ones(n), 10 * np.ones(n))


def _managed(home: np.ndarray) -> ManagedArm:
    io = DoubleIntegrator(3, dt_s=2e-3)
    return ManagedArm(
        "left", JOINTS, ServoManager(io), io, _limits(), CommandMode.POSITION, FRAMES,
        {"wrist": "left_ft"}, lambda frame: np.eye(4), lambda: np.zeros(3),
        None,  # type: ignore[arg-type]  # the kinematic model: only sessions read it
        home,
    )  # fmt: skip


def _remote(home: np.ndarray) -> Any:
    from drivers.zenoh.remote_world import RemoteArm

    lim = _limits()
    info = {
        "joint_names": list(JOINTS), "mode": "position", "servo_rate_hz": 500.0,
        "limits": {k: getattr(lim, k).tolist() for k in ("q_min", "q_max", "dq_max", "tau_max")},
        "frames": dict(FRAMES), "home": home.tolist(), "ft_sensors": ["left_ft"],
    }  # fmt: skip
    return RemoteArm(None, "left", info, ("x0", "x1", "x2"))  # type: ignore[arg-type]


def test_a_managed_and_a_remote_arm_of_one_group_describe_it_alike() -> None:
    home = np.array([0.1, -0.2])
    for arm in (_managed(home), _remote(home)):
        assert (arm.name, arm.joint_names, arm.mode) == ("left", JOINTS, CommandMode.POSITION)
        assert arm.servo_rate_hz == pytest.approx(500.0)
        assert dict(arm.frames) == FRAMES and arm.ft_sensors == ("left_ft",)
        np.testing.assert_array_equal(arm.home, home)
        np.testing.assert_array_equal(arm.limits.dq_max, [2.0, 2.0])
        assert arm.description.name == "left"


def test_the_description_keeps_read_only_copies_of_home_and_frames() -> None:
    home = np.array([0.1, -0.2])
    frames = dict(FRAMES)
    d = ArmDescription("left", JOINTS, _limits(), CommandMode.POSITION, 500.0, frames, home)
    home[0], frames["tip"] = 9.0, "nail"  # the caller's objects change; the description not
    assert d.home[0] == 0.1 and "tip" not in d.frames
    with pytest.raises(ValueError, match="read-only"):
        d.home[1] = 0.0
    with pytest.raises(TypeError):
        d.frames["tip"] = "nail"  # type: ignore[index]


@pytest.mark.parametrize(
    ("home", "limits", "rate", "says"),
    [
        (np.zeros(3), _limits(), 500.0, r"home has shape \(3,\); each must be \(2,\)"),
        (np.zeros(2), _limits(1), 500.0, r"q_min has shape \(1,\).*each must be \(2,\)"),
        (np.zeros(2), _limits(), 0.0, "servo rate 0.0 Hz must be > 0"),
        (np.zeros(2), _limits(), float("nan"), "servo rate nan Hz must be > 0"),
    ],
)
def test_a_description_that_does_not_fit_its_joints_is_refused_naming_the_arm(
    home: np.ndarray, limits: JointLimits, rate: float, says: str
) -> None:
    with pytest.raises(DriverError, match=f"arm 'left': .*{says}"):
        ArmDescription("left", JOINTS, limits, CommandMode.POSITION, rate, FRAMES, home)


def test_worlds_without_operator_streams_say_so_through_one_base() -> None:
    from drivers.mujoco.world import MujocoWorld
    from drivers.robotraconteur.world import RobotRaconteurWorld
    from drivers.zenoh.remote_world import RemoteWorld

    for world in (MujocoWorld, RobotRaconteurWorld, RemoteWorld):
        assert issubclass(world, NoOperatorStreams)
        assert "skeleton" not in vars(world) and "event_sources" not in vars(world)
    base = NoOperatorStreams()
    assert (base.skeleton, base.emg, tuple(base.event_sources)) == (None, None, ())
