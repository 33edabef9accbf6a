"""The JointIO of a MuJoCo robot: measured joints and wrenches (with faults), commands to a drive.

``read`` samples the driven joints and F/T sensors once per simulated instant, with the fault
injector's noise, latency (whole servo periods) and sensor dropouts; ``write`` stores one command
per joint for the next period. The world calls, per servo period, ``faults.update``, the servo
manager's step (read, controllers, write), :meth:`MujocoJointIO.actuate` (the drive turns the
commands into actuator controls) and :meth:`MujocoJointIO.simulate` (the physics steps).

Outside ``active`` (inactive, estop) or in fault the drive holds the true position it had when
commanding stopped, as a real drive's own hold or brakes would. A fault is reported when the
simulation state turns non-finite or one is injected (:meth:`inject_fault`, for tests).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from typing import NamedTuple, Protocol

import mujoco
import numpy as np

from ambidex.errors import DriverError
from ambidex.servo import CommandMode
from drivers.interfaces import Measurement
from drivers.mujoco.drives import MODE_CODES, contiguous
from drivers.mujoco.faults import FaultInjector
from drivers.mujoco.ft_sensor import WristFtSensor
from drivers.mujoco.fused_period import sample_plain


class Drive(Protocol):
    """What the JointIO needs of a drive (see ``drivers.mujoco.drives``)."""

    compiled: bool
    """One compiled call per period (False: the numpy reference path)."""

    @property
    def supported(self) -> frozenset[CommandMode]: ...
    def reset(self, q: np.ndarray) -> None: ...
    def apply(
        self, modes: np.ndarray, values: np.ndarray, q: np.ndarray, dq: np.ndarray
    ) -> None: ...
    def applied_torque(self) -> np.ndarray: ...


class JointState(NamedTuple):
    """Noise- and latency-free state of the driven joints, in JointIO order.

    Attributes:
        q: joint positions [rad], shape (n,).
        dq: joint velocities [rad/s], shape (n,).
    """

    q: np.ndarray
    dq: np.ndarray


_POSITION = MODE_CODES[CommandMode.POSITION]


class MujocoJointIO:
    """The driven joints of a MuJoCo robot behind the JointIO protocol.

    Args:
        model: compiled model.
        data: simulation data.
        joint_names: every driven joint, in the order of the measurement arrays.
        drive: the drive realising the commands.
        ft_sensors: wrist sensors by name.
        faults: the fault injector.
        servo_dt_s: servo period [s].
        substeps: physics steps per servo period.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        joint_names: Sequence[str],
        drive: Drive,
        ft_sensors: Mapping[str, WristFtSensor],
        faults: FaultInjector,
        servo_dt_s: float,
        substeps: int,
    ) -> None:
        self._model = model
        self._data = data
        self._joints = tuple(joint_names)
        jids = [model.joint(n).id for n in self._joints]
        self._qadr = np.array([model.jnt_qposadr[j] for j in jids], dtype=int)
        self._dofadr = np.array([model.jnt_dofadr[j] for j in jids], dtype=int)
        # the simulation's arrays (views, fixed for the data's life) and the joints' entries as
        # slices where consecutive: a servo period reads each with one indexing and one copy
        self._qpos, self._qvel, self._qfrc = data.qpos, data.qvel, data.qfrc_actuator
        self._qsel = contiguous(self._qadr)
        self._dofsel = contiguous(self._dofadr)
        self.drive = drive
        self._sensors = dict(ft_sensors)
        self._sensor_items = tuple(self._sensors.items())
        self.faults = faults
        noise = faults.options.noise
        self._plain = not faults.options.dropouts and not (
            noise.force_std_n > 0
            or noise.torque_std_nm > 0
            or noise.q_std_rad > 0
            or noise.dq_std_rad_s > 0
            or noise.tau_std_nm > 0
        )
        """No noise and no dropouts (the options are frozen): a sample copies the state (with
        F/T sensors in one compiled call, ``fused_period.sample_plain``; without, three numpy
        copies cost less than the call's boxing)."""
        k = len(self._sensor_items)
        self._kernel_args = (
            data.qpos,
            data.qvel,
            data.qfrc_actuator,
            self._qadr.astype(np.int64),
            self._dofadr.astype(np.int64),
            data.site_xmat,
            data.sensordata,
            np.array([s.kernel_index for _, s in self._sensor_items], dtype=np.int64).reshape(k, 3),
            np.array([s.kernel_values for _, s in self._sensor_items], dtype=float).reshape(k, 6),
        )
        n = len(self._joints)
        self._cuts = (n, 2 * n, 3 * n)
        self._wrench_cuts = tuple(
            (name, 3 * n + 6 * i, 3 * n + 6 * i + 6)
            for i, (name, _) in enumerate(self._sensor_items)
        )
        self._all_valid = dict.fromkeys(self._sensors, True)
        self._dt = servo_dt_s
        self.substeps = substeps
        n = len(self._joints)
        self._codes = np.full(n, _POSITION, dtype=int)
        # one array: drives cache per array (writeable, as the compiled drives' other mode
        # arrays: a read-only one would be a second machine-code variant to compile)
        self._hold_codes = np.full(n, _POSITION, dtype=int)
        self._values = np.zeros(n)
        self._modes_seen: Sequence[CommandMode] | None = None
        self._commanded = False
        self._hold_q: np.ndarray | None = None
        self._lifecycle = "unconfigured"
        self._fault: str | None = None
        self._history: deque[Measurement] = deque(maxlen=faults.latency_steps + 1)
        self._latest_stamp = -1.0
        self.steps = 0
        self.reset()

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every driven joint, in measurement order."""
        return self._joints

    @property
    def ft_sensors(self) -> tuple[str, ...]:
        """The wrist F/T sensors' names."""
        return tuple(self._sensors)

    @property
    def supported_modes(self) -> frozenset[CommandMode]:
        """Command modes the drive realises."""
        return self.drive.supported

    @property
    def dt_s(self) -> float:
        """Servo period [s]."""
        return self._dt

    @property
    def lifecycle(self) -> str:
        """``unconfigured``, ``inactive``, ``active`` or ``estop``."""
        return self._lifecycle

    def reset(self) -> None:
        """Start at rest where the robot is: the drive holds, measurement history cleared."""
        q = self._data.qpos[self._qadr].copy()
        self.drive.reset(q)
        self._commanded = False
        self._hold_q = None
        self._history.clear()
        self._latest_stamp = -1.0

    def use_reference_paths(self) -> None:
        """Sample and drive through the numpy reference paths from now on (the general sample,
        which draws noise and dropouts, and the drive's ``apply_reference``): what the compiled
        calls are tested against."""
        self._plain = False
        self.drive.compiled = False

    def true_state(self) -> JointState:
        """Noise- and latency-free joint positions and velocities now (tests and metrics)."""
        return JointState(self._data.qpos[self._qadr].copy(), self._data.qvel[self._dofadr].copy())

    def _sample(self) -> Measurement:
        t = float(self._data.time)
        if self._plain and not self._sensor_items:  # no noise, dropouts or sensors
            return Measurement(
                t,
                self._take(self._qpos, self._qsel),
                self._take(self._qvel, self._dofsel),
                self._take(self._qfrc, self._dofsel),
                self.drive.applied_torque(),
                {},
                {},
            )
        if self._plain:  # no noise and no dropouts: the sample is the state, copied
            buf = sample_plain(*self._kernel_args)  # fresh: views of it are the sample's own
            return self._plain_measurement(t, buf, self.drive.applied_torque())
        faults = self.faults
        noise = faults.options.noise
        wrenches = {}
        valid: dict[str, bool] = {}
        for name, sensor in self._sensor_items:
            if faults.dropped(name, t):
                valid[name] = False
                continue
            w = sensor.read()  # a fresh array
            if noise.force_std_n > 0:
                w[:3] = faults.noisy(w[:3], noise.force_std_n)
            if noise.torque_std_nm > 0:
                w[3:] = faults.noisy(w[3:], noise.torque_std_nm)
            wrenches[name] = w
            valid[name] = True
        return Measurement(
            stamp_s=t,
            q=self._noisy(self._qpos, self._qsel, noise.q_std_rad),
            dq=self._noisy(self._qvel, self._dofsel, noise.dq_std_rad_s),
            tau=self._noisy(self._qfrc, self._dofsel, noise.tau_std_nm),
            tau_commanded=self.drive.applied_torque(),
            wrenches=wrenches,
            valid=valid,
        )

    def _plain_measurement(
        self, t: float, buf: np.ndarray, tau_commanded: np.ndarray
    ) -> Measurement:
        """The record of a :func:`sample_plain` buffer taken at ``t`` [s] (views of it)."""
        a, b, c = self._cuts
        return Measurement(
            t,
            buf[:a],
            buf[a:b],
            buf[b:c],
            tau_commanded,
            {name: buf[i:j] for name, i, j in self._wrench_cuts},
            self._all_valid.copy(),
        )

    @property
    def kernel_args(self) -> tuple[np.ndarray, ...]:
        """:func:`sample_plain`'s arguments (the simulation's arrays and the sensors' rows)."""
        return self._kernel_args

    @property
    def command_codes(self) -> np.ndarray:
        """The command mode code per joint of the latest write (``drives.MODE_CODES``)."""
        return self._codes

    @property
    def command_values(self) -> np.ndarray:
        """The command values of the latest write (written in place by a batch of periods)."""
        return self._values

    def batch_ready(self, modes: Sequence[CommandMode]) -> bool:
        """Whether the next servo periods can run as one compiled batch
        (``drivers.mujoco.servo_batch``): active and commanding (with ``modes``, the ones the
        latest write took), no fault, noise- and dropout-free samples without latency, no
        time-dependent faults to switch, and a compiled drive (the batch checks its type)."""
        return (
            self._plain
            and self._commanded
            and self._fault is None
            and self._lifecycle == "active"
            and modes is self._modes_seen
            and self._history.maxlen == 1
            and not self.faults.timed
            and self.drive.compiled
        )

    def commit_batch(
        self, t: float, buf: np.ndarray, periods: int, tau_commanded: np.ndarray | None = None
    ) -> Measurement:
        """Take the last period of a batch of ``periods`` servo periods: its sample ``buf``
        (a :func:`sample_plain` buffer) taken at ``t`` [s] becomes the latest measurement, as
        :meth:`read` would have left it; returns it. ``tau_commanded`` [N m]: the drive's
        torque at the sample (a torque drive's command before that period); None: the
        actuator torque, the sample's own (a position drive)."""
        _, b, c = self._cuts
        if tau_commanded is None:
            tau_commanded = buf[b:c].copy()
        m = self._plain_measurement(t, buf, tau_commanded)
        self._history.append(m)
        self._latest_stamp = t
        self._commanded = True
        self.steps += periods
        return m

    @staticmethod
    def _take(values: np.ndarray, sel: slice | np.ndarray) -> np.ndarray:
        """The joints' entries of ``values``, a fresh array (fancy indexing copies already)."""
        return values[sel].copy() if type(sel) is slice else values[sel]

    def _noisy(self, values: np.ndarray, sel: slice | np.ndarray, std: float) -> np.ndarray:
        """The joints' entries of ``values`` with the fault injector's noise (a fresh array; the
        same draws as ``faults.noisy``, which is skipped at zero noise: it would only copy)."""
        out = self._take(values, sel)
        return self.faults.noisy(out, std) if std > 0 else out

    def read(self) -> Measurement:
        """The measurement delivered now (taken ``latency_s`` ago when latency is injected).

        One sample per simulated instant: reading twice without physics in between returns the
        same record (so state queries between ticks draw no extra noise).
        """
        if self._latest_stamp != self._data.time:
            sample = self._sample()
            if not self._history:
                self._history.extend([sample] * self._history.maxlen)  # type: ignore[operator]
            else:
                self._history.append(sample)
            self._latest_stamp = float(self._data.time)
        return self._history[0]

    def write(self, modes: Sequence[CommandMode], values: np.ndarray) -> None:
        """Command every joint for the next period (see ``JointIO.write``).

        Raises:
            DriverError: not active, in fault, wrong shapes or an unsupported mode.
        """
        if self._lifecycle != "active" or self._fault is not None:
            raise DriverError(
                f"MuJoCo joints are {self._lifecycle}"
                + (f" in fault ({self._fault})" if self._fault else "")
                + ": writes are refused; activate (after reset_fault) first"
            )
        if modes is not self._modes_seen:
            if len(modes) != len(self._joints):
                raise DriverError(f"need {len(self._joints)} command modes, got {len(modes)}")
            bad = sorted({m.value for m in modes} - {m.value for m in self.drive.supported})
            if bad:
                raise DriverError(
                    f"the drive cannot execute {bad} commands; it supports "
                    f"{sorted(m.value for m in self.drive.supported)}"
                )
            self._codes = np.array([MODE_CODES[m] for m in modes], dtype=int)
            self._modes_seen = modes
        shape = values.shape if type(values) is np.ndarray else np.shape(values)
        if shape != (len(self._joints),):
            raise DriverError(f"need {len(self._joints)} command values, got shape {shape}")
        self._values[:] = values
        self._commanded = True

    def actuate(self) -> None:
        """Turn this period's commands into actuator controls (or hold, when not commanding).

        The drive gets the joints' entries of the state as they are now (views where the
        joints are consecutive): it reads them within the call and keeps copies only.
        """
        q = self._qpos[self._qsel]
        dq = self._qvel[self._dofsel]
        # q . q is NaN or inf when any value is: one dot product instead of isfinite().all()
        if self._fault is None and not q.dot(q) < math.inf:
            self._fault = "the simulated joint state is not finite"
        if self._commanded and self._fault is None and self._lifecycle == "active":
            self._hold_q = None
            self.drive.apply(self._codes, self._values, q, dq)
            return
        if self._hold_q is None:
            self._hold_q = np.nan_to_num(q)  # a copy
        self.drive.apply(self._hold_codes, self._hold_q, q, dq)

    def simulate(self) -> None:
        """Step the physics through one servo period."""
        mujoco.mj_step(self._model, self._data, self.substeps)  # the same steps, one call
        self.steps += 1

    def fault(self) -> str | None:
        """Why the joints are in fault, or None."""
        return self._fault

    def inject_fault(self, reason: str) -> None:
        """Report a drive fault from now on (tests: e.g. an encoder or bus error)."""
        self._fault = reason

    def configure(self) -> None:
        """unconfigured -> inactive."""
        if self._lifecycle == "unconfigured":
            self._lifecycle = "inactive"

    def activate(self) -> None:
        """inactive -> active (commands take effect from the first write).

        Raises:
            DriverError: not inactive, or in fault.
        """
        if self._lifecycle != "inactive" or self._fault is not None:
            raise DriverError(
                f"cannot activate MuJoCo joints from {self._lifecycle}"
                + (f" in fault ({self._fault}); reset_fault first" if self._fault else "")
            )
        self._lifecycle = "active"
        self._commanded = False

    def deactivate(self) -> None:
        """active -> inactive: the drive holds where the joints are."""
        if self._lifecycle == "active":
            self._lifecycle = "inactive"
            self._commanded = False

    def estop(self) -> None:
        """Emergency stop: hold where the joints are, refuse writes until ``reset_fault``."""
        self._lifecycle = "estop"
        self._commanded = False

    def reset_fault(self) -> None:
        """fault or estop -> inactive."""
        self._fault = None
        if self._lifecycle in ("estop", "active"):
            self._lifecycle = "inactive"
            self._commanded = False
