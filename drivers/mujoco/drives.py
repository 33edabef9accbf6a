"""Drives: how each servo period's joint commands become MuJoCo actuator controls.

A drive receives one command per joint (mode and value, written through the JointIO by the
servo manager's sessions) and writes the robot's actuator controls:

- :class:`PositionDrive` (systems A and C): MuJoCo position servos (stiff PD with gravity
  compensation). Velocity commands are integrated into position corrections. With a
  :class:`~drivers.mujoco.industrial.DeadTimeLagGenerator` the reference first passes the
  industrial controller's dead time and lag (system A).
- :class:`ImpedanceDrive` (system B): torque-controlled joints at the servo rate, gravity
  compensated by the drive (as the Franka's controller does). Torque commands go straight to the
  motors; position and velocity commands are realised by a joint impedance
  ``tau = K (q_d - q) + D (dq_d - dq)``.

Each period's arithmetic is one compiled call (``drivers.mujoco.fused_period``); the numpy
``apply_reference`` of each drive is what it is tested against, bit for bit.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ambidex.servo import CommandMode
from drivers.mujoco.fused_period import impedance_drive, position_drive
from drivers.mujoco.industrial import DeadTimeLagGenerator

MODE_CODES: dict[CommandMode, int] = {
    CommandMode.POSITION: 0,
    CommandMode.VELOCITY: 1,
    CommandMode.TORQUE: 2,
}
_POS = MODE_CODES[CommandMode.POSITION]
_VEL = MODE_CODES[CommandMode.VELOCITY]
_TRQ = MODE_CODES[CommandMode.TORQUE]


def contiguous(ids: np.ndarray) -> slice | np.ndarray:
    """``ids`` as a slice when they are consecutive (assignment through a view is cheaper)."""
    k = [int(i) for i in ids]
    if k and k == list(range(k[0], k[0] + len(k))):
        return slice(k[0], k[0] + len(k))
    return np.asarray(ids, dtype=int)


class PositionDrive:
    """Joint position servos; optionally behind an industrial trajectory generator.

    Args:
        data: the simulation data.
        actuator_ids: actuator per joint (position servos), shape (n,).
        dof_ids: velocity index per joint, shape (n,).
        dt_s: servo period [s].
        q_min: lower position limits [rad], shape (n,).
        q_max: upper position limits [rad], shape (n,).
        generator: the industrial trajectory generator, or None for a direct servo.
        compiled: one compiled call per period (``fused_period.position_drive``); False: the
            numpy reference it is tested against.
    """

    supported = frozenset({CommandMode.POSITION, CommandMode.VELOCITY})

    def __init__(
        self,
        data: mujoco.MjData,
        actuator_ids: np.ndarray,
        dof_ids: np.ndarray,
        dt_s: float,
        q_min: np.ndarray,
        q_max: np.ndarray,
        generator: DeadTimeLagGenerator | None = None,
        compiled: bool = True,
    ) -> None:
        self._data = data
        self._act = np.asarray(actuator_ids, dtype=int)
        self._ctrl = contiguous(self._act)
        self._dof = np.asarray(dof_ids, dtype=int)
        self._dofsel = contiguous(self._dof)
        self._dt = dt_s
        self._q_min = np.asarray(q_min, dtype=float)
        self._q_max = np.asarray(q_max, dtype=float)
        self._generator = generator
        self.compiled = compiled
        self._limits = np.array([self._q_min, self._q_max])
        self._no_ring = np.empty((0, len(self._act)))
        self._target = np.zeros(len(self._act))
        self._modes: np.ndarray | None = None
        self._all_position = True
        self._is_position = np.ones(len(self._act), dtype=bool)

    @property
    def generator(self) -> DeadTimeLagGenerator | None:
        """The industrial trajectory generator, if any."""
        return self._generator

    @property
    def target(self) -> np.ndarray:
        """The latest commanded position (before dead time and lag) [rad]."""
        return self._target.copy()

    def reset(self, q: np.ndarray) -> None:
        """Start at rest at ``q`` [rad]."""
        self._target = np.clip(np.array(q, dtype=float), self._q_min, self._q_max)
        if self._generator is not None:
            self._generator.reset(self._target)
        self._data.ctrl[self._act] = self._target

    def apply(self, modes: np.ndarray, values: np.ndarray, q: np.ndarray, dq: np.ndarray) -> None:
        """Write this servo period's controls from per-joint ``modes`` and ``values``."""
        if not self.compiled:
            self.apply_reference(modes, values, q, dq)
            return
        gen = self._generator
        if gen is None:  # no delay line (0 rows): the reference and lag arguments are unused
            position_drive(
                modes, values, self._target, self._limits, self._dt, self._no_ring, 0,
                self._target, self._limits, 1.0, self._data.ctrl, self._act,
            )  # fmt: skip
            return
        ring, head, ref, lag, alpha = gen.kernel_state()
        ctrl = self._data.ctrl
        head = position_drive(
            modes, values, self._target, self._limits, self._dt, ring, head, ref, lag, alpha,
            ctrl, self._act,
        )  # fmt: skip
        gen.set_head(head)

    def batch_state(self) -> tuple[tuple[object, ...], int]:
        """``fused_period.position_drive``'s arguments after the codes and values, without the
        head, and the head, as :meth:`apply` passes them (a batch of servo periods,
        ``drivers.mujoco.servo_batch``, steps them in place; :meth:`set_batch_head` after)."""
        gen = self._generator
        if gen is None:
            state = (self._target, self._limits, self._dt, self._no_ring)
            return (*state, self._target, self._limits, 1.0, self._data.ctrl, self._act), 0
        ring, head, ref, lag, alpha = gen.kernel_state()
        state = (self._target, self._limits, self._dt, ring)
        return (*state, ref, lag, alpha, self._data.ctrl, self._act), head

    def set_batch_head(self, head: int) -> None:
        """The delay line's head after a batch (see :meth:`batch_state`)."""
        if self._generator is not None:
            self._generator.set_head(head)

    def apply_reference(
        self, modes: np.ndarray, values: np.ndarray, q: np.ndarray, dq: np.ndarray
    ) -> None:
        """:meth:`apply` in numpy (the compiled call's reference)."""
        del q, dq
        if modes is not self._modes:  # the JointIO passes one array per set of modes
            self._modes = modes
            self._all_position = bool(np.all(modes == _POS))
            self._is_position = modes == _POS
        if self._all_position:
            target = values
        else:
            target = np.where(self._is_position, values, self._target + values * self._dt)
        # np.clip(t, lo, hi) is minimum(maximum(t, lo), hi), without np.clip's dispatch (the
        # minimum in place: maximum made a fresh array)
        clipped = np.maximum(target, self._q_min)
        self._target = np.minimum(clipped, self._q_max, out=clipped)
        ref = clipped if self._generator is None else self._generator.step(clipped)
        self._data.ctrl[self._ctrl] = ref

    def applied_torque(self) -> np.ndarray:
        """Joint torque the servos applied on the last physics step (gravity compensation incl.)."""
        sel = self._dofsel
        tau = self._data.qfrc_actuator[sel]
        return tau.copy() if type(sel) is slice else tau  # fancy indexing copies already


class ImpedanceDrive:
    """Torque-controlled joints with gravity compensation and a joint impedance for q / dq commands.

    Args:
        data: the simulation data.
        actuator_ids: motor actuator per joint, shape (n,).
        dof_ids: velocity index per joint, shape (n,).
        dt_s: servo period [s].
        stiffness: joint impedance stiffness [N m/rad], shape (n,).
        damping: joint impedance damping [N m s/rad], shape (n,).
        tau_max: torque limits [N m], shape (n,).
        compiled: one compiled call per period (``fused_period.impedance_drive``); False: the
            numpy reference it is tested against.
    """

    supported = frozenset(CommandMode)

    def __init__(
        self,
        data: mujoco.MjData,
        actuator_ids: np.ndarray,
        dof_ids: np.ndarray,
        dt_s: float,
        stiffness: np.ndarray,
        damping: np.ndarray,
        tau_max: np.ndarray,
        compiled: bool = True,
    ) -> None:
        self.compiled = compiled
        self._data = data
        self._act = np.asarray(actuator_ids, dtype=int)
        self._ctrl = contiguous(self._act)
        self._dof = np.asarray(dof_ids, dtype=int)
        self._dt = dt_s
        self._K = np.asarray(stiffness, dtype=float)
        self._D = np.asarray(damping, dtype=float)
        self._tau_max = np.asarray(tau_max, dtype=float)
        self._target = np.zeros(len(self._act))
        self._tau_min = -self._tau_max
        self._tau = np.zeros(len(self._act))
        self._last_modes = np.zeros(len(self._act), dtype=int)
        """The modes of the previous period (what a joint leaves when its mode changes)."""
        self._modes_now = self._last_modes
        self._modes: np.ndarray | None = None
        self._masks = (self._last_modes == _POS, self._last_modes == _VEL, self._last_modes == _TRQ)
        self._all_torque = False
        self._no_velocity = True
        self._gains = np.array([self._K, self._D, self._tau_min, self._tau_max])

    @property
    def target(self) -> np.ndarray:
        """The latest position target of the impedance [rad]."""
        return self._target.copy()

    def reset(self, q: np.ndarray) -> None:
        """Start at rest at ``q`` [rad] with zero commanded torque."""
        self._target = np.array(q, dtype=float)
        self._tau = np.zeros(len(self._act))
        self._data.ctrl[self._act] = 0.0

    def apply(self, modes: np.ndarray, values: np.ndarray, q: np.ndarray, dq: np.ndarray) -> None:
        """Write this servo period's motor torques (gravity compensation is added by MuJoCo)."""
        if not self.compiled:
            self.apply_reference(modes, values, q, dq)
            return
        if modes is not self._modes:  # the JointIO passes one array per set of modes
            self._see(modes)
        impedance_drive(
            self._modes_now, self._last_modes, values, q, dq, self._target, self._gains,
            self._dt, self._tau, self._data.ctrl, self._act,
        )  # fmt: skip
        self._last_modes = self._modes_now

    def batch_state(self, modes: np.ndarray) -> tuple[np.ndarray, ...] | None:
        """``fused_period.impedance_drive``'s arrays for a batch of servo periods commanded
        ``modes`` (``drivers.mujoco.servo_batch``, which steps them in place and calls
        :meth:`commit_batch` after): (codes, the previous period's codes, target, gains, tau,
        ctrl, actuators); None unless the latest :meth:`apply` took these ``modes``."""
        if modes is not self._modes or not self.compiled:
            return None
        return (
            self._modes_now, self._last_modes, self._target, self._gains, self._tau,
            self._data.ctrl, self._act,
        )  # fmt: skip

    def commit_batch(self) -> None:
        """After a batch of at least one period: every joint had its mode a period already."""
        self._last_modes = self._modes_now

    @property
    def dt_s(self) -> float:
        """The servo period [s]."""
        return self._dt

    def apply_reference(
        self, modes: np.ndarray, values: np.ndarray, q: np.ndarray, dq: np.ndarray
    ) -> None:
        """:meth:`apply` in numpy (the compiled call's reference)."""
        if modes is not self._modes:  # the JointIO passes one array per set of modes
            self._see(modes)
        steady = self._last_modes is self._modes_now  # no joint changed mode this period
        if steady and self._all_torque:
            # every joint in torque mode since the previous period: the general case below
            # gives target = q and tau = values (clipped), computed directly
            self._target = np.array(q, dtype=float)
            self._tau = np.minimum(np.maximum(values, self._tau_min), self._tau_max)
            self._data.ctrl[self._ctrl] = self._tau
            return
        if steady and self._no_velocity:
            # position and torque joints only (e.g. one arm squeezing, the other holding): the
            # general case's arithmetic per joint, with its no-op selections left out
            trq = self._masks[2]
            self._target = np.where(trq, q, values)
            tau = np.where(trq, values, self._K * (self._target - q) + self._D * (0.0 - dq))
            self._tau = np.minimum(np.maximum(tau, self._tau_min), self._tau_max)
            self._data.ctrl[self._ctrl] = self._tau
            return
        pos, vel, trq = self._masks
        # A joint leaving torque mode starts its impedance at the measured position.
        base = np.where(self._last_modes == _TRQ, q, self._target)
        self._target = np.where(pos, values, np.where(vel, base + values * self._dt, q))
        dq_d = np.where(vel, values, 0.0)
        tau_imp = self._K * (self._target - q) + self._D * (dq_d - dq)
        tau = np.where(trq, values, tau_imp)
        # np.clip(t, lo, hi) is minimum(maximum(t, lo), hi), without np.clip's dispatch
        self._tau = np.minimum(np.maximum(tau, self._tau_min), self._tau_max)
        self._last_modes = self._modes_now
        self._data.ctrl[self._ctrl] = self._tau

    def _see(self, modes: np.ndarray) -> None:
        """A new set of modes from this period on (what each joint leaves is kept)."""
        self._last_modes = self._modes_now
        self._modes = modes
        self._modes_now = modes.copy()
        self._masks = (modes == _POS, modes == _VEL, modes == _TRQ)
        self._all_torque = bool(self._masks[2].all())
        self._no_velocity = not self._masks[1].any()

    def applied_torque(self) -> np.ndarray:
        """The commanded torque of the last period, gravity excluded [N m] (Franka's tau_d)."""
        return self._tau.copy()
