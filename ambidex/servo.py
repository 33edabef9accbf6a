"""What passes between a robot's servo loop and the controllers installed on it.

A controller (a skill) is installed on a set of joints of a robot; the driver calls its ``step``
once per servo period with a ``ServoInput`` and applies the returned command in the robot's
command mode. Nothing here imports a simulator or a network library.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np


class CommandMode(StrEnum):
    """How a robot's joints are commanded."""

    POSITION = "position"
    VELOCITY = "velocity"
    TORQUE = "torque"


@dataclass(frozen=True)
class ServoInput:
    """The state one controller sees on one servo step.

    Attributes:
        stamp_s: time on the run's clock [s].
        dt_s: servo period [s].
        joint_names: names of the controller's joints, in the order of the arrays below.
        q: joint positions [rad or m], shape (n,).
        dq: joint velocities [rad/s or m/s], shape (n,).
        tau_measured: measured (or commanded, where unmeasured) joint torques [N m], shape (n,).
        tau_commanded: the torque applied on the previous step [N m], shape (n,).
        wrenches: wrench per force/torque sensor name, shape (6,) = (force [N], torque [N m]),
            expressed in the world frame at the sensor origin. Sensors that dropped out are absent.
    """

    stamp_s: float
    dt_s: float
    joint_names: tuple[str, ...]
    q: np.ndarray
    dq: np.ndarray
    tau_measured: np.ndarray
    tau_commanded: np.ndarray
    wrenches: dict[str, np.ndarray] = field(default_factory=dict)


class ServoController(Protocol):
    """A controller that runs at the robot's servo rate.

    ``step`` returns one value per joint of ``inp.joint_names`` in ``mode``: joint positions
    [rad] for POSITION, velocities [rad/s] for VELOCITY, torques [N m] for TORQUE.
    """

    @property
    def mode(self) -> CommandMode:
        """The command mode of the values ``step`` returns."""

    def step(self, inp: ServoInput) -> np.ndarray:
        """Compute this servo period's command from the robot state."""
