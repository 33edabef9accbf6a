"""The driver's own servo controllers: hold, constant position, velocity and torque commands.

``Arm.hold()`` and ``Arm.command_*`` install one of these on the arm's servo loop, so a constant
command and a skill's controller share one mechanism (and one replacement rule).
"""

from __future__ import annotations

import numpy as np

from ambidex.errors import DriverError
from ambidex.servo import CommandMode, ServoInput


def _frozen(values: np.ndarray, n: int | None, what: str) -> np.ndarray:
    out = np.array(values, dtype=float).reshape(-1)
    if n is not None and out.shape != (n,):
        raise DriverError(f"{what} needs {n} values, got shape {np.shape(values)}")
    if not np.all(np.isfinite(out)):
        raise DriverError(f"{what} must be finite, got {out}")
    out.setflags(write=False)
    return out


class HoldPosition:
    """Hold the measured position seen on the first servo step."""

    mode = CommandMode.POSITION

    def __init__(self) -> None:
        self._q: np.ndarray | None = None

    def step(self, inp: ServoInput) -> np.ndarray:
        """Return the held position [rad]."""
        if self._q is None:
            self._q = np.array(inp.q, dtype=float)
        return self._q


class ConstantCommand:
    """Return the same command every servo step.

    Args:
        mode: command mode of ``values``.
        values: joint positions [rad], velocities [rad/s] or torques [N m], shape (n,).
        n: expected number of joints.
    """

    def __init__(self, mode: CommandMode, values: np.ndarray, n: int) -> None:
        self.mode = mode
        self._values = _frozen(values, n, f"{mode.value} command")

    @property
    def values(self) -> np.ndarray:
        """The command, shape (n,) (read-only)."""
        return self._values

    def step(self, inp: ServoInput) -> np.ndarray:
        """Return the constant command."""
        del inp
        return self._values
