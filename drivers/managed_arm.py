"""An arm on a servo manager: one joint group of a robot, named as the robot file says.

Simulator-free (the MuJoCo, zenoh-served and Robot Raconteur worlds all build their arms from it):
it reads the JointIO protocol and talks to ``drivers/servo_manager.py`` only.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType

import numpy as np
from pydantic import ValidationError

from ambidex.errors import SessionError
from ambidex.servo import CommandMode, SessionContext
from ambidex.session import ControllerSpec, MonitorSpec
from drivers.arm_description import ArmDescription, DescribedArm
from drivers.interfaces import ArmState, JointIO, JointLimits
from drivers.servo_manager import ServoManager, sensing_of
from drivers.session_handles import LocalControllerHandle, LocalMonitorHandle
from skills.control.kinds.hold import ConstantParams
from skills.kinematics.model import RobotModel


class ManagedArm(DescribedArm):
    """A joint group (an arm, the torso, or several together) on a robot's servo manager.

    Args:
        name: group name from the robot file.
        joint_names: the group's joints, base to tip.
        manager: the robot's servo manager.
        io: the robot's JointIO (measurements).
        limits: the group's joint limits.
        mode: the robot's native command mode.
        frames: frame name by role (``gripper``, ``tip``, ``camera``, ``ft``...).
        ft_sensor_by_frame: F/T sensor name by its frame name (the whole robot's).
        frame_pose: ``T_world_frame`` of a named frame at the measured configuration.
        q_model: the measured configuration of the whole robot in the model's joint order [rad].
        model: the whole robot's kinematic model.
        home: home position of the group's joints [rad].
    """

    def __init__(
        self,
        name: str,
        joint_names: tuple[str, ...],
        manager: ServoManager,
        io: JointIO,
        limits: JointLimits,
        mode: CommandMode,
        frames: Mapping[str, str],
        ft_sensor_by_frame: Mapping[str, str],
        frame_pose: Callable[[str], np.ndarray],
        q_model: Callable[[], np.ndarray],
        model: RobotModel,
        home: np.ndarray,
    ) -> None:
        ft_sensors = tuple(
            ft_sensor_by_frame[f] for role, f in frames.items() if role.split("_")[0] == "ft"
        )
        self.description = ArmDescription(
            name, joint_names, limits, mode, 1.0 / io.dt_s, frames, home, ft_sensors
        )
        self._manager = manager
        self._io = io
        position = {n: k for k, n in enumerate(io.joint_names)}
        self._index = np.array([position[j] for j in joint_names], dtype=int)
        self._ft_by_frame = MappingProxyType(dict(ft_sensor_by_frame))
        self._frame_pose = frame_pose
        self._q_model = q_model
        self._model = model

    def state(self) -> ArmState:
        """The latest measured joint state (with the configured noise and latency)."""
        m = self._io.read()
        i = self._index
        return ArmState(stamp_s=m.stamp_s, q=m.q[i], dq=m.dq[i], tau_measured=m.tau[i])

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
        measured = self._io.read().wrenches
        return {n: measured[n].copy() for n in self.ft_sensors if n in measured}

    def frame_pose(self, frame: str) -> np.ndarray:
        """``T_world_frame`` of a named frame (or link) at the measured configuration."""
        return self._frame_pose(frame)

    def context(self) -> SessionContext:
        """What a controller kind is built with on this group now."""
        d = self.description
        lim = d.limits
        return SessionContext(
            arm=d.name,
            joint_names=d.joint_names,
            frames=d.frames,
            ft_sensors=self._ft_by_frame,
            model=self._model,
            q_full=self._q_model(),
            q_min=lim.q_min,
            q_max=lim.q_max,
            dq_max=lim.dq_max,
            dt_s=self._io.dt_s,
            supported_modes=self._io.supported_modes,
        )

    def open_session(self, spec: ControllerSpec) -> LocalControllerHandle:
        """Open a controller session on this group from the next servo step.

        Raises:
            SessionError: see ``drivers.interfaces.Arm.open_session``.
        """
        return self._manager.open_session(spec, self.context())

    def attach_monitor(self, spec: MonitorSpec) -> LocalMonitorHandle:
        """Evaluate ``spec`` at servo rate on the sessions driving this group's joints.

        Raises:
            SessionError: the arm can never observe the monitor's signal, or bad thresholds.
        """
        return self._manager.attach_monitor(spec, sensing_of(self.context()))

    def hold(self) -> LocalControllerHandle:
        """Hold the measured position (gravity compensated by the drive)."""
        return self.open_session(ControllerSpec("hold"))

    def command_position(self, q: np.ndarray) -> LocalControllerHandle:
        """Track a constant joint position [rad]; it must lie within the limits.

        Raises:
            SessionError: wrong size, not finite, or outside the position limits.
        """
        return self._constant(CommandMode.POSITION, q)

    def command_velocity(self, dq: np.ndarray) -> LocalControllerHandle:
        """Track a constant joint velocity [rad/s] (clipped at the position limits by the drive).

        Raises:
            SessionError: wrong size or not finite.
        """
        return self._constant(CommandMode.VELOCITY, dq)

    def command_torque(self, tau: np.ndarray) -> LocalControllerHandle:
        """Apply a constant joint torque [N m] on top of gravity compensation.

        Raises:
            SessionError: the robot is not torque controlled, wrong size or not finite.
        """
        return self._constant(CommandMode.TORQUE, tau)

    def _constant(self, mode: CommandMode, values: np.ndarray) -> LocalControllerHandle:
        flat = tuple(float(v) for v in np.asarray(values, dtype=float).reshape(-1))
        try:
            params = ConstantParams(mode=mode, values=flat)
        except ValidationError as e:
            raise SessionError(
                self.name, "", f"{mode.value} command {list(flat)} must be finite: {e}"
            ) from e
        return self.open_session(ControllerSpec("constant", params))
