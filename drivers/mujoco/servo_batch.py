"""Servo periods in one compiled call: the sample, the sessions, the monitors, drive and physics.

``MujocoWorld.advance`` runs servo periods one by one in Python (the fault switches, the servo
manager's step, the drive, ``mj_step``); where the next periods do nothing Python must see,
:class:`ServoBatch` runs up to all of them as one numba call, :func:`run_periods`, which per
period does what the Python path does, with the same compiled kernels in the same order:

    t = d->time (mj_getState)           stop: the watchdog would fire at t (before the period)
    stop if the joint state is not finite (the period's actuate would report the fault)
    buf = sample_plain(...)             the noise-free sample (``MujocoJointIO.read``)
    q = dls_step(q, ...)                the ``dls`` session (``TaskSpaceDls.step``), if any
    stop if q is not finite             (the manager fails the session: Python does it)
    stop if a monitor's check fails     (a trip or a slip monitor's arming: Python evaluates)
    values = holds' positions, q        the command of every joint (``io.write``)
    position_drive(...)                 ``PositionDrive.apply`` (dead-time line included)
    mj_step(m, d) x substeps            ``MujocoJointIO.simulate``

A stop leaves the stopping period untouched for the Python path (nothing of it was committed;
the kernels' scratch the Python step rewrites); the batch commits the periods it completed
(``ServoManager.commit_batch``, ``MujocoJointIO.commit_batch``), so the state afterwards is what
as many Python periods would have left, bit for bit (the tests compare whole runs).

What decides a batch (``ServoManager.batch_plan``, ``MujocoJointIO.batch_ready``): every
session a position hold or the one ``dls`` session with a fixed target, every monitor a
compiled check or tripped already, the manager active, no fault, noise, dropout, latency or
time-switched fault, a compiled position drive. Anything else runs period by period.

MuJoCo's C functions are called from the compiled code directly: the bindings' ``libmujoco``
(the same library, loaded once) is made visible to numba's linker and ``mj_step`` /
``mj_getState`` declared by their C signatures (``mujoco.h``: ``void mj_step(const mjModel*,
mjData*)``, ``void mj_getState(const mjModel*, const mjData*, mjtNum*, int)``, mjtNum double),
the model and data passed as their addresses (``MjModel._address``); the bindings' arrays
(``data.qpos``, ``ctrl``, ``sensordata``...) are views of that mjData, so the kernels read and
write the same memory. What a batch does not do: a MuJoCo *error* (``mju_error``, e.g. an arena
overflow) inside a batch has no Python frame to raise into; the Python path raises it.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import llvmlite.binding as llvm
import mujoco
import numpy as np
from numba import njit, types

from drivers.mujoco import fused_period
from drivers.mujoco.drives import PositionDrive
from drivers.mujoco.fused_period import position_drive, sample_plain
from drivers.mujoco.joint_io import MujocoJointIO
from drivers.servo_manager import ServoManager
from skills.control.kinds.dls import kernel_module
from skills.control.monitor import BATCH_CRUSH, BATCH_SLIP

dls_kernel = kernel_module()
dls_step = dls_kernel.dls_step

DONE, WATCHDOG, NOT_FINITE_STATE, NOT_FINITE_COMMAND, MONITOR = 0, 1, 2, 3, 4
"""Why :func:`run_periods` stopped (``DONE``: it ran every period asked for)."""

_STATE_TIME = int(mujoco.mjtState.mjSTATE_TIME)


def _load_libmujoco() -> None:
    """Make the bindings' ``libmujoco`` symbols resolvable by numba's JIT linker."""
    package = Path(mujoco.__file__).parent
    libraries = sorted(package.glob("libmujoco.so*")) + sorted(package.glob("libmujoco*.dylib"))
    if not libraries:
        raise ImportError(f"no libmujoco shared library in {package}")
    llvm.load_library_permanently(str(libraries[0]))


_load_libmujoco()
_mj_step = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))
_mj_get_state = types.ExternalFunction(
    "mj_getState", types.void(types.intp, types.intp, types.intp, types.intc)
)
_DEPENDS = hashlib.sha256(
    b"".join(Path(m.__file__).read_bytes() for m in (fused_period, dls_kernel))  # type: ignore[arg-type]
).hexdigest()
"""The called kernels' sources: numba's cache keys a function on its own file only, so this
enters the kernel as a closure constant (part of the cache key): a changed callee recompiles."""


def _build_kernel():  # type: ignore[no-untyped-def]
    depends = _DEPENDS

    @njit(cache=True, nogil=True)  # only arrays: other threads run meanwhile, as in mj_step
    def run_periods(  # type: ignore[no-untyped-def]
        n, substeps, model, data, keepalive_s, deadman_s, sample, dls_on, dls_pos, q, dls_args,
        targets, wrench_slots, hold_pos, hold_val, force_checks, bound_pos, bound_lo, bound_hi,
        values, drive, head,
    ):  # fmt: skip
        """Up to ``n`` servo periods (the module docstring); ``targets`` (n, k, 4, 4): each
        period's DLS targets (0 rows: ``dls_args``' own). Returns (periods run, why it
        stopped, the delay line's head, the last period's stamp [s], its sample buffer, its
        DLS set point, poses and status)."""
        if len(depends) == 0:  # never: keeps the callees' hash in the cache key
            n = 0
        qpos, qadr = sample[0], sample[3]
        codes, target, limits, dt_s, ring, ref, lag, alpha, ctrl, act = drive
        (
            q_full, cols, parents, placements, axes, prismatic, q_index, frame_joints,
            frame_placements, moves, n_task, fixed, gains, q_lo, q_hi, squeeze, sensor_rows,
            wrenches, potentials, band_lo, band_hi, status,
        ) = dls_args  # fmt: skip
        moving = targets.shape[0] > 0
        clock = np.empty(1)
        ran, why = 0, DONE
        t_last = math.nan
        buf_last = np.empty(0)
        poses_last = np.empty((0, 4, 4))
        status_last = status.copy()
        q_last = q
        while ran < n:
            _mj_get_state(model, data, clock.ctypes.data, _STATE_TIME)  # type: ignore[call-overload]
            t = clock[0]
            if t - keepalive_s > deadman_s:
                why = WATCHDOG
                break
            ss = 0.0
            for j in range(qadr.shape[0]):
                x = qpos[qadr[j]]
                ss += x * x
            if not ss < math.inf:
                why = NOT_FINITE_STATE
                break
            buf = sample_plain(*sample)
            poses = poses_last
            q_new = q
            if dls_on:
                for s in range(wrench_slots.shape[0]):
                    for a in range(6):
                        wrenches[s, a] = buf[wrench_slots[s] + a]
                poses, q_new = dls_step(
                    q, q_full, cols, parents, placements, axes, prismatic, q_index, frame_joints,
                    frame_placements, moves, n_task, targets[ran] if moving else fixed, gains,
                    q_lo, q_hi, squeeze, sensor_rows, wrenches, potentials, band_lo, band_hi,
                    status,
                )  # fmt: skip
                qq = 0.0
                for j in range(q_new.shape[0]):
                    qq += q_new[j] * q_new[j]
                if not qq < math.inf:
                    why = NOT_FINITE_COMMAND
                    break
            f = status[2 * n_task] if force_checks.shape[0] else math.nan
            tripped = False
            for r in range(force_checks.shape[0]):
                kind, limit, armed = force_checks[r, 0], force_checks[r, 1], force_checks[r, 2]
                if f != f:
                    tripped = True
                elif kind == BATCH_SLIP:
                    tripped = (f >= limit) if armed == 0.0 else (f < limit)
                elif kind == BATCH_CRUSH:
                    tripped = f > limit
                if tripped:
                    break
            for r in range(bound_pos.shape[0]):
                x = buf[bound_pos[r]]
                if x < bound_lo[r] or x > bound_hi[r]:
                    tripped = True
            if tripped:
                why = MONITOR
                break
            for j in range(hold_pos.shape[0]):
                values[hold_pos[j]] = hold_val[j]
            for j in range(dls_pos.shape[0]):
                values[dls_pos[j]] = q_new[j]
            head = position_drive(
                codes, values, target, limits, dt_s, ring, head, ref, lag, alpha, ctrl, act
            )
            for _ in range(substeps):
                _mj_step(model, data)
            q = q_new
            ran += 1
            t_last, buf_last, poses_last, q_last = t, buf, poses, q_new
            status_last[:] = status
        return ran, why, head, t_last, buf_last, q_last, poses_last, status_last

    return run_periods


run_periods = _build_kernel()


class ServoBatch:
    """Batches of servo periods of one world (see the module docstring).

    Args:
        model: the compiled model.
        data: its data.
        manager: the servo manager.
        io: the world's JointIO.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        manager: ServoManager,
        io: MujocoJointIO,
    ) -> None:
        self._model, self._data = model, data
        self._manager, self._io = manager, io
        self._sensors = io.ft_sensors
        self._slots = {
            name: 3 * len(io.joint_names) + 6 * i for i, name in enumerate(self._sensors)
        }
        self._no_dls = _idle_dls_args()
        self._no_wrenches = np.zeros(0, dtype=np.int64)
        self._no_targets = np.zeros((0, 1, 4, 4))
        self.periods = 0
        """Servo periods run in batches so far (for tests and benches)."""
        self._warm_up()

    def _warm_up(self) -> None:
        """Load the kernel's machine code (from numba's cache) now, at the world's build, with
        the argument types of every later call: not in the first batch inside a task (50 ms)."""
        io = self._io
        drive = io.drive
        if type(drive) is not PositionDrive:
            return
        state, head = drive.batch_state()
        q, args = self._no_dls
        none_i, none_f = np.zeros(0, dtype=np.int64), np.zeros(0)
        run_periods(
            0, io.substeps, self._model._address, self._data._address, 0.0, math.inf,
            io.kernel_args, False, none_i, q, args, self._no_targets, none_i, none_i, none_f,
            np.zeros((0, 3)), none_i, none_f, none_f, io.command_values,
            (io.command_codes, *state), head,
        )  # fmt: skip

    def run(self, periods: int) -> int:
        """Run up to ``periods`` servo periods as one batch; returns how many ran (0: the next
        period must run in Python, because it is not eligible or it stopped the batch)."""
        io, manager = self._io, self._manager
        drive = io.drive
        if periods <= 0 or type(drive) is not PositionDrive or not io.batch_ready(manager.modes):
            return 0
        plan = manager.batch_plan(self._sensors, periods)
        if plan is None:
            return 0
        state, head = drive.batch_state()
        kernel_drive = (io.command_codes, *state)
        form = plan.dls_form
        if form is not None:
            q0, dls_args, targets = form.q_cmd, form.args, form.targets
            names = form.sensor_names
            slots = (
                np.array([self._slots[names[0]], self._slots[names[1]]], dtype=np.int64)
                if names is not None and form.have_wrenches
                else self._no_wrenches
            )
        else:
            q0, dls_args, slots = self._no_dls[0], self._no_dls[1], self._no_wrenches
            targets = self._no_targets
        ran, _, head, t, buf, q, poses, status = run_periods(
            plan.periods, io.substeps, self._model._address, self._data._address,
            plan.keepalive_s, plan.deadman_s, io.kernel_args, form is not None,
            plan.dls_positions, q0, dls_args, targets, slots, plan.hold_positions,
            plan.hold_values, plan.force_checks, plan.bound_positions, plan.bound_lo,
            plan.bound_hi, io.command_values, kernel_drive, head,
        )  # fmt: skip
        drive.set_batch_head(head)
        if ran == 0:
            return 0
        m = io.commit_batch(t, buf, ran)
        manager.commit_batch(plan, ran, m, io.command_values, q, poses, status.tolist())
        self.periods += ran
        return int(ran)


def _idle_dls_args() -> tuple[np.ndarray, tuple[object, ...]]:
    """A set point and ``dls_step`` arguments of the types a session passes, for batches
    without a ``dls`` session (the kernel does not call it then)."""
    q = np.zeros(1)
    placements = np.zeros((1, 3, 4))
    frame_placements = np.zeros((1, 3, 4))
    args = (
        np.zeros(1), np.arange(1, dtype=np.int64), np.array([-1], dtype=np.int64), placements,
        np.array([[0.0, 0.0, 1.0]]), np.zeros(1, dtype=np.bool_), np.arange(1, dtype=np.int64),
        np.zeros(1, dtype=np.int64), frame_placements, np.ones((1, 1), dtype=np.bool_), 1,
        np.zeros((1, 4, 4)), np.zeros(6), q - 1.0, q + 1.0, np.zeros(len(dls_kernel.SQUEEZE)),
        np.zeros(2, dtype=np.int64), np.zeros((2, 6)), np.zeros((0, 11)), q - 1.0, q + 1.0,
        np.zeros(9),
    )  # fmt: skip
    return q, args
