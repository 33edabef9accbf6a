"""A MuJoCo arm: one joint group of the robot's servo loop, named as the robot file says."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType

import numpy as np

from ambidex.errors import DriverError
from ambidex.servo import CommandMode, ServoController
from drivers.interfaces import ArmState, JointLimits
from drivers.mujoco.controllers import ConstantCommand
from drivers.mujoco.servo_loop import ServoLoop


class MujocoArm:
    """A joint group (an arm, the torso, or several together) on a robot's servo loop.

    Args:
        name: group name from the robot file.
        joint_names: the group's joints, base to tip.
        loop: the robot's servo loop.
        limits: the group's joint limits.
        mode: the robot's native command mode.
        frames: frame name by role (``gripper``, ``tip``, ``camera``, ``ft``...).
        ft_sensor_by_frame: F/T sensor name by its frame name.
        frame_pose: ``T_world_frame`` of a named frame at the measured configuration.
        home: home position of the group's joints [rad].
    """

    def __init__(
        self,
        name: str,
        joint_names: tuple[str, ...],
        loop: ServoLoop,
        limits: JointLimits,
        mode: CommandMode,
        frames: Mapping[str, str],
        ft_sensor_by_frame: Mapping[str, str],
        frame_pose: Callable[[str], np.ndarray],
        home: np.ndarray,
    ) -> None:
        self._name = name
        self._joints = joint_names
        self._loop = loop
        self._index = loop.index(joint_names)
        self._limits = limits
        self._mode = mode
        self._frames = MappingProxyType(dict(frames))
        self._ft_sensors = tuple(
            ft_sensor_by_frame[f] for role, f in frames.items() if role.split("_")[0] == "ft"
        )
        self._frame_pose = frame_pose
        self._home = np.array(home, dtype=float)
        self._home.setflags(write=False)

    @property
    def name(self) -> str:
        """Group name."""
        return self._name

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names, base to tip (the order of every array of this arm)."""
        return self._joints

    @property
    def limits(self) -> JointLimits:
        """Joint limits."""
        return self._limits

    @property
    def mode(self) -> CommandMode:
        """The robot's native command mode."""
        return self._mode

    @property
    def servo_rate_hz(self) -> float:
        """Servo loop rate [Hz]."""
        return 1.0 / self._loop.dt_s

    @property
    def frames(self) -> Mapping[str, str]:
        """Frame name by role."""
        return self._frames

    @property
    def home(self) -> np.ndarray:
        """Home position from the robot file [rad] (read-only)."""
        return self._home

    @property
    def controller(self) -> ServoController | None:
        """The controller driving exactly this group now (None if it drives other joints too)."""
        return self._loop.controller_of(self._index)

    def state(self) -> ArmState:
        """The latest measured joint state (with the configured noise and latency)."""
        m = self._loop.measurement()
        i = self._index
        return ArmState(stamp_s=m.stamp_s, q=m.q[i], dq=m.dq[i], tau_measured=m.tau_measured[i])

    def wrench(self) -> np.ndarray | None:
        """Wrist wrench (force [N], torque [N m]) in world axes at the sensor origin.

        For a group with several sensors (``ft_left``, ``ft_right``) the one with the largest
        force. None without a sensor or while every sensor of the group has dropped out.
        """
        readings = self.wrenches()
        if not readings:
            return None
        return max(readings.values(), key=lambda w: float(np.linalg.norm(w[:3])))

    def wrenches(self) -> dict[str, np.ndarray]:
        """Wrench per F/T sensor of this group by sensor name (sensors that dropped out: absent)."""
        measured = self._loop.measurement().wrenches
        return {n: measured[n].copy() for n in self._ft_sensors if n in measured}

    def frame_pose(self, frame: str) -> np.ndarray:
        """``T_world_frame`` of a named frame (or link) at the measured configuration."""
        return self._frame_pose(frame)

    def install(self, controller: ServoController | None) -> None:
        """Run ``controller`` on this group from the next servo step (None: hold).

        Raises:
            DriverError: the robot's drive cannot execute the controller's command mode.
        """
        self._loop.install(self._name, self._index, controller)

    def hold(self) -> None:
        """Hold the measured position (gravity compensated by the drive)."""
        self._loop.install(self._name, self._index, None)

    def command_position(self, q: np.ndarray) -> None:
        """Track a constant joint position [rad]; it must lie within the limits.

        Raises:
            DriverError: wrong size, not finite, or outside the position limits.
        """
        cmd = ConstantCommand(CommandMode.POSITION, q, len(self._joints))
        bad = (cmd.values < self._limits.q_min) | (cmd.values > self._limits.q_max)
        if np.any(bad):
            names = [self._joints[k] for k in np.flatnonzero(bad)]
            raise DriverError(f"{self._name}: position command outside the limits of {names}")
        self.install(cmd)

    def command_velocity(self, dq: np.ndarray) -> None:
        """Track a constant joint velocity [rad/s] (clipped at the position limits by the drive)."""
        self.install(ConstantCommand(CommandMode.VELOCITY, dq, len(self._joints)))

    def command_torque(self, tau: np.ndarray) -> None:
        """Apply a constant joint torque [N m] on top of gravity compensation.

        Raises:
            DriverError: the robot is not torque controlled.
        """
        if CommandMode.TORQUE not in self._loop.drive.supported:
            raise DriverError(
                f"{self._name}: this robot is position controlled; no torque commands"
            )
        self.install(ConstantCommand(CommandMode.TORQUE, tau, len(self._joints)))
