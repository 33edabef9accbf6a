"""Industrial-controller emulation: a trajectory generator with dead time and first-order lag.

An industrial arm (system A's SDA10 behind its controller) accepts a joint position correction
every servo period (2 ms) but executes it only after a dead time of 100-150 ms, smoothed by the
controller's trajectory generator. This emulation delays each command by a whole number of servo
periods, then passes it through an exact discrete first-order lag whose per-period increment is
clipped to the joint velocity limits. Its output is the reference of the stiff joint servo.
"""

from __future__ import annotations

import numpy as np

from ambidex.errors import ConfigError


class DeadTimeLagGenerator:
    """Delay a joint position command stream by a dead time, then low-pass and rate-limit it.

    Args:
        q0: initial reference and initial content of the delay line [rad], shape (n,).
        dt_s: servo period [s].
        dead_time_s: command dead time [s], rounded to whole servo periods.
        lag_time_constant_s: first-order lag time constant [s] (0: none).
        dq_max: velocity limits [rad/s], shape (n,).
    """

    def __init__(
        self,
        q0: np.ndarray,
        dt_s: float,
        dead_time_s: float,
        lag_time_constant_s: float,
        dq_max: np.ndarray,
    ) -> None:
        if dt_s <= 0 or dead_time_s < 0 or lag_time_constant_s < 0:
            raise ConfigError(
                f"trajectory generator needs dt_s > 0, dead_time_s >= 0, lag >= 0; got "
                f"{dt_s}, {dead_time_s}, {lag_time_constant_s}"
            )
        self._dt = dt_s
        self._delay_steps = round(dead_time_s / dt_s)
        self._alpha = (
            1.0 if lag_time_constant_s == 0 else 1.0 - float(np.exp(-dt_s / lag_time_constant_s))
        )
        self._step_max = np.asarray(dq_max, dtype=float) * dt_s
        self._step_min = -self._step_max
        self._lag = np.array([self._step_min, self._step_max])
        """(step_min, step_max) per period [rad], shape (2, n): the compiled drive's copy."""
        self._ref = np.array(q0, dtype=float)
        self._ring = np.empty((self._delay_steps + 1, len(self._ref)))
        """The delay line: the commands of the last ``d`` periods from row ``_head`` on
        (cyclically), one free row for this period's (a deque's append, then popleft)."""
        self._head = 0
        self.reset(q0)

    @property
    def dead_time_s(self) -> float:
        """The dead time actually emulated (whole servo periods) [s]."""
        return self._delay_steps * self._dt

    @property
    def reference(self) -> np.ndarray:
        """The current servo reference [rad] (a copy)."""
        return self._ref.copy()

    def reset(self, q: np.ndarray) -> None:
        """Fill the delay line and the lag state with ``q`` [rad] (robot at rest at ``q``)."""
        self._ref = np.array(q, dtype=float)
        self._ring[:] = self._ref
        self._head = 0

    def kernel_state(self) -> tuple[np.ndarray, int, np.ndarray, np.ndarray, float]:
        """The arrays ``drivers.mujoco.fused_period.position_drive`` steps in place: (delay
        line, its head, reference, (step_min, step_max), alpha); pass the head it returns to
        :meth:`set_head`."""
        return self._ring, self._head, self._ref, self._lag, self._alpha

    def set_head(self, head: int) -> None:
        """The delay line's head after a compiled step (see :meth:`kernel_state`)."""
        self._head = head

    def step(self, q_command: np.ndarray) -> np.ndarray:
        """Accept this period's command [rad]; return this period's servo reference [rad]
        (the numpy reference of the compiled step)."""
        rows = self._delay_steps + 1
        self._ring[(self._head + rows - 1) % rows] = q_command
        delayed = self._ring[self._head]
        self._head = (self._head + 1) % rows
        # np.clip(x, lo, hi) is minimum(maximum(x, lo), hi), without np.clip's dispatch
        increment = np.minimum(
            np.maximum(self._alpha * (delayed - self._ref), self._step_min), self._step_max
        )
        self._ref = self._ref + increment
        return self._ref
