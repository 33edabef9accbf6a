"""The robot's servo loop: measured state, installed controllers, the drive and the physics steps.

Once per servo period :meth:`ServoLoop.step` (1) switches time-dependent faults, (2) takes the
measured state (with noise and latency as configured), (3) runs every installed controller once on
its joints with a ``ServoInput``, (4) hands the per-joint commands to the drive and (5) steps the
physics ``substeps`` times. Every joint is always driven by exactly one controller: the loop
starts with a hold of all joints, and installing a controller on some joints removes every
controller that drove any of them, holding the removed controllers' other joints where they are.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import mujoco
import numpy as np

from ambidex.errors import DriverError
from ambidex.servo import CommandMode, ServoController, ServoInput
from drivers.mujoco.controllers import HoldPosition
from drivers.mujoco.drives import MODE_CODES
from drivers.mujoco.faults import FaultInjector
from drivers.mujoco.ft_sensor import WristFtSensor


class Drive(Protocol):
    """What the loop needs of a drive (see ``drivers.mujoco.drives``)."""

    @property
    def supported(self) -> frozenset[CommandMode]: ...
    def reset(self, q: np.ndarray) -> None: ...
    def apply(
        self, modes: np.ndarray, values: np.ndarray, q: np.ndarray, dq: np.ndarray
    ) -> None: ...
    def applied_torque(self) -> np.ndarray: ...


@dataclass(frozen=True)
class Measurement:
    """One measured sample of the whole robot (driven joints in loop order).

    Attributes:
        stamp_s: time the sample was taken [s].
        q: joint positions [rad], shape (n,).
        dq: joint velocities [rad/s], shape (n,).
        tau_measured: joint torques the drives applied, gravity compensation included [N m].
        tau_commanded: the drive's command of the previous period [N m] (for torque drives the
            controller's torque without gravity, for position servos the applied torque).
        wrenches: F/T sensor name -> wrench (6,) in world axes at the sensor origin; sensors
            that dropped out are absent.
    """

    stamp_s: float
    q: np.ndarray
    dq: np.ndarray
    tau_measured: np.ndarray
    tau_commanded: np.ndarray
    wrenches: Mapping[str, np.ndarray] = field(default_factory=dict)


class JointState(NamedTuple):
    """Noise- and latency-free state of the driven joints, in loop order.

    Attributes:
        q: joint positions [rad], shape (n,).
        dq: joint velocities [rad/s], shape (n,).
    """

    q: np.ndarray
    dq: np.ndarray


@dataclass
class _Installed:
    owner: str
    index: np.ndarray
    controller: ServoController
    names: tuple[str, ...] = ()


class ServoLoop:
    """Servo loop of one robot.

    Args:
        model: compiled model.
        data: simulation data.
        joint_names: every driven joint, in the loop's order.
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
        self.joint_names = tuple(joint_names)
        self._index = {n: k for k, n in enumerate(self.joint_names)}
        jids = [model.joint(n).id for n in self.joint_names]
        self._qadr = np.array([model.jnt_qposadr[j] for j in jids], dtype=int)
        self._dofadr = np.array([model.jnt_dofadr[j] for j in jids], dtype=int)
        self.drive = drive
        self.ft_sensors = dict(ft_sensors)
        self.faults = faults
        self.dt_s = servo_dt_s
        self.substeps = substeps
        n = len(self.joint_names)
        self._modes = np.zeros(n, dtype=int)
        self._values = np.zeros(n)
        self._installed: list[_Installed] = []
        self._history: deque[Measurement] = deque(maxlen=faults.latency_steps + 1)
        self._latest_stamp = -1.0
        self.steps = 0
        self.reset()

    def reset(self) -> None:
        """Start at rest where the robot is: drive reset, every joint held, history cleared."""
        q = self._data.qpos[self._qadr].copy()
        self.drive.reset(q)
        self._modes[:] = MODE_CODES[CommandMode.POSITION]
        self._values[:] = q
        self._installed = [
            _Installed("robot", np.arange(len(self.joint_names)), HoldPosition(), self.joint_names)
        ]
        self._history.clear()
        self._latest_stamp = -1.0

    def index(self, joints: Sequence[str]) -> np.ndarray:
        """Loop indices of the named joints.

        Raises:
            DriverError: a joint is not driven by this loop.
        """
        try:
            return np.array([self._index[j] for j in joints], dtype=int)
        except KeyError as e:
            raise DriverError(
                f"joint {e.args[0]!r} is not driven; joints are {self.joint_names}"
            ) from e

    def true_state(self) -> JointState:
        """Noise- and latency-free joint positions and velocities now."""
        return JointState(self._data.qpos[self._qadr].copy(), self._data.qvel[self._dofadr].copy())

    def _sample(self) -> Measurement:
        noise = self.faults.options.noise
        t = float(self._data.time)
        wrenches: dict[str, np.ndarray] = {}
        for name, sensor in self.ft_sensors.items():
            if self.faults.dropped(name, t):
                continue
            w = sensor.read()
            w[:3] = self.faults.noisy(w[:3], noise.force_std_n)
            w[3:] = self.faults.noisy(w[3:], noise.torque_std_nm)
            wrenches[name] = w
        return Measurement(
            stamp_s=t,
            q=self.faults.noisy(self._data.qpos[self._qadr], noise.q_std_rad),
            dq=self.faults.noisy(self._data.qvel[self._dofadr], noise.dq_std_rad_s),
            tau_measured=self.faults.noisy(
                self._data.qfrc_actuator[self._dofadr], noise.tau_std_nm
            ),
            tau_commanded=self.drive.applied_torque(),
            wrenches=wrenches,
        )

    def measurement(self) -> Measurement:
        """The measurement delivered now (taken ``latency_s`` ago when latency is injected)."""
        if self._latest_stamp != self._data.time:
            sample = self._sample()
            if not self._history:
                self._history.extend([sample] * self._history.maxlen)  # type: ignore[operator]
            else:
                self._history.append(sample)
            self._latest_stamp = float(self._data.time)
        return self._history[0]

    def controller_of(self, joints: np.ndarray) -> ServoController | None:
        """The controller driving exactly these joints, if one does."""
        for item in self._installed:
            if np.array_equal(item.index, joints):
                return item.controller
        return None

    def install(self, owner: str, index: np.ndarray, controller: ServoController | None) -> None:
        """Drive the joints ``index`` with ``controller`` (None: hold) from the next servo step.

        Every controller that drove one of these joints is removed; its other joints are held.

        Raises:
            DriverError: the drive cannot realise the controller's command mode.
        """
        ctrl: ServoController = HoldPosition() if controller is None else controller
        if ctrl.mode not in self.drive.supported:
            raise DriverError(
                f"{owner}: the drive cannot execute {ctrl.mode.value} commands; it supports "
                f"{sorted(m.value for m in self.drive.supported)}"
            )
        taken = set(index.tolist())
        keep: list[_Installed] = []
        for item in self._installed:
            overlap = taken & set(item.index.tolist())
            if not overlap:
                keep.append(item)
                continue
            rest = np.array([k for k in item.index if k not in taken], dtype=int)
            if len(rest):
                keep.append(_Installed(item.owner, rest, HoldPosition()))
        keep.append(_Installed(owner, np.array(index, dtype=int), ctrl))
        for item in keep:
            item.names = tuple(self.joint_names[k] for k in item.index)
        self._installed = keep

    def step(self) -> None:
        """One servo period: faults, measurement, controllers, drive, physics."""
        self.faults.update(float(self._data.time))
        m = self.measurement()
        for item in self._installed:
            idx = item.index
            inp = ServoInput(
                stamp_s=m.stamp_s,
                dt_s=self.dt_s,
                joint_names=item.names,
                q=m.q[idx],
                dq=m.dq[idx],
                tau_measured=m.tau_measured[idx],
                tau_commanded=m.tau_commanded[idx],
                wrenches=dict(m.wrenches),
            )
            try:
                out = np.asarray(item.controller.step(inp), dtype=float)
            except Exception:
                self.install(item.owner, idx, None)  # leave the joints held, then report
                raise
            if out.shape != (len(idx),) or not np.all(np.isfinite(out)):
                self.install(item.owner, idx, None)
                raise DriverError(
                    f"{item.owner}: controller {type(item.controller).__name__} returned "
                    f"{out!r}; expected {len(idx)} finite {item.controller.mode.value} values"
                )
            self._modes[idx] = MODE_CODES[item.controller.mode]
            self._values[idx] = out
        q, dq = self.true_state()
        self.drive.apply(self._modes, self._values, q, dq)
        for _ in range(self.substeps):
            mujoco.mj_step(self._model, self._data)
        self.steps += 1
