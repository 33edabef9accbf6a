"""What an arm is, apart from what it does: the description half of ``drivers.interfaces.Arm``.

Every arm (``drivers.managed_arm.ManagedArm`` on a servo manager, the zenoh world's
``RemoteArm``) holds one :class:`ArmDescription` and inherits :class:`DescribedArm`, which reads
the ``Arm`` protocol's description properties (``name``, ``joint_names``, ``limits``, ``mode``,
``servo_rate_hz``, ``frames``, ``home``) and ``ft_sensors`` from it. What the arm does (state,
wrenches, sessions) stays in the arm.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ambidex.errors import DriverError
from ambidex.servo import CommandMode
from drivers.interfaces import JointLimits


@dataclass(frozen=True, eq=False)
class ArmDescription:
    """One joint group as the robot file (or the serving world) describes it; immutable.

    Attributes:
        name: group name from the robot file (``left``, ``right``, ``both``, ``torso``...).
        joint_names: the group's joints, base to tip (the order of every array of the arm).
        limits: the group's joint limits, arrays of shape (n,).
        mode: the robot's native command mode.
        servo_rate_hz: the servo rate of the group's JointIO [Hz].
        frames: frame name by role (``gripper``, ``tip``, ``camera``, ``ft``...), read-only.
        home: home position of the group's joints [rad], shape (n,), a read-only copy.
        ft_sensors: names of the group's F/T sensors (those of its ``ft*`` frames).

    Raises:
        DriverError: ``home`` or a limit array is not of shape (n,) for the n joints, or the
            servo rate is not a positive finite number; the message names the group.
    """

    name: str
    joint_names: tuple[str, ...]
    limits: JointLimits
    mode: CommandMode
    servo_rate_hz: float
    frames: Mapping[str, str]
    home: np.ndarray
    ft_sensors: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        home = np.array(self.home, dtype=float)
        home.setflags(write=False)
        shapes = {"home": home.shape}
        shapes.update((k, np.shape(getattr(self.limits, k))) for k in _LIMIT_FIELDS)
        wrong = {k: s for k, s in shapes.items() if s != (n,)}
        if wrong:
            raise DriverError(
                f"arm {self.name!r}: {', '.join(f'{k} has shape {s}' for k, s in wrong.items())}"
                f"; each must be ({n},), one value per joint of {list(self.joint_names)}"
            )
        rate = float(self.servo_rate_hz)
        if not (math.isfinite(rate) and rate > 0.0):
            raise DriverError(f"arm {self.name!r}: servo rate {rate} Hz must be > 0 and finite")
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        object.__setattr__(self, "servo_rate_hz", rate)
        object.__setattr__(self, "frames", MappingProxyType(dict(self.frames)))
        object.__setattr__(self, "home", home)
        object.__setattr__(self, "ft_sensors", tuple(self.ft_sensors))


_LIMIT_FIELDS = ("q_min", "q_max", "dq_max", "tau_max")


class DescribedArm:
    """Base of an arm: the description properties of ``drivers.interfaces.Arm``, read from the
    arm's :attr:`description` (which the subclass sets in its constructor)."""

    description: ArmDescription
    """What the arm is (name, joints, limits, mode, rate, frames, home, F/T sensors)."""

    @property
    def name(self) -> str:
        """Group name."""
        return self.description.name

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names, base to tip (the order of every array of this arm)."""
        return self.description.joint_names

    @property
    def limits(self) -> JointLimits:
        """Joint limits."""
        return self.description.limits

    @property
    def mode(self) -> CommandMode:
        """The robot's native command mode."""
        return self.description.mode

    @property
    def servo_rate_hz(self) -> float:
        """Servo rate [Hz]."""
        return self.description.servo_rate_hz

    @property
    def frames(self) -> Mapping[str, str]:
        """Frame name by role (read-only)."""
        return self.description.frames

    @property
    def ft_sensors(self) -> tuple[str, ...]:
        """Names of this group's F/T sensors."""
        return self.description.ft_sensors

    @property
    def home(self) -> np.ndarray:
        """Home position from the robot file [rad] (read-only)."""
        return self.description.home
