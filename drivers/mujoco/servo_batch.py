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
    values = holds', tables' rows, q    the command of every joint (``io.write``)
    position_drive(...)                 ``PositionDrive.apply`` (dead-time line included)
    mj_step(m, d) x substeps            ``MujocoJointIO.simulate``

A stop leaves the stopping period untouched for the Python path (nothing of it was committed;
the kernels' scratch the Python step rewrites); the batch commits the periods it completed
(``ServoManager.commit_batch``, ``MujocoJointIO.commit_batch``), so the state afterwards is what
as many Python periods would have left, bit for bit (the tests compare whole runs).

A "table" is a session whose commands do not read the measurement once started, done ahead
for the batch's periods in Python (``JointTrajectorySession.batch_positions``: a started
``joint_trajectory``'s ruckig steps; the periods the batch does not run are taken by the next
Python steps, in order).

A torque arm (an ``ImpedanceDrive``, system B) runs :func:`run_torque_periods` instead: per
period the sample, each ``hybrid`` session's step (``hybrid_kernel.hybrid_period``, up to two
sessions, each on its fixed target, a started plan whose targets are sampled for the periods'
times in one compiled call, or a started ``SetGoals`` smoother stepped ahead,
``HybridSession.batch_targets``), the monitors on the sessions' grip forces, the holds and
tables, ``impedance_drive`` and ``mj_step``; a stop restores the stopping period's session
state (observer, task inertia, force PID, status, target), so Python redoes it.

What decides a batch (``ServoManager.batch_plan``, ``MujocoJointIO.batch_ready``): every
session a position hold, a table, the one ``dls`` session (fixed targets or a started
smoother) or on a torque arm up to two ``hybrid`` sessions, every monitor a compiled check or
tripped already, the manager active, no fault, noise, dropout, latency or time-switched fault,
a compiled drive. Anything else runs period by period.

MuJoCo's C functions are called from the compiled code directly: the bindings' ``libmujoco``
(the same library, loaded once) is made visible to numba's linker and ``mj_step`` /
``mj_getState`` declared by their C signatures (``mujoco.h``: ``void mj_step(const mjModel*,
mjData*)``, ``void mj_getState(const mjModel*, const mjData*, mjtNum*, int)``, mjtNum double),
the model and data passed as their addresses (``MjModel._address``); the bindings' arrays
(``data.qpos``, ``ctrl``, ``sensordata``...) are views of that mjData, so the kernels read and
write the same memory. What a batch does not do: a MuJoCo *error* (``mju_error``, e.g. an arena
overflow) inside a batch has no Python frame to raise into; the Python path raises it. Nor
does a batch fail a session whose kernel raises (``dls_step``'s coinciding squeeze sensors,
``hybrid_step``'s mass matrix not positive definite): the error leaves ``advance``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import llvmlite.binding as llvm
import mujoco
import numpy as np
from numba import njit, types

from ambidex.kernel_sources import sources_hash
from drivers.mujoco import fused_period
from drivers.mujoco.drives import ImpedanceDrive, PositionDrive
from drivers.mujoco.fused_period import impedance_drive, position_drive, sample_plain
from drivers.mujoco.joint_io import MujocoJointIO
from drivers.servo_manager import ServoManager
from skills.control.kinds.dls import kernel_module
from skills.control.kinds.hybrid import kernel_modules
from skills.control.monitor import BATCH_CRUSH, BATCH_SLIP

dls_kernel = kernel_module()
dls_step = dls_kernel.dls_step
_step_session: Any = None
hybrid_period: Any = None
"""``skills.control.hybrid_kernel.hybrid_period``, imported with the torque kernel's build
(:func:`torque_kernel`): worlds without torque arms do not load it."""

DONE, WATCHDOG, NOT_FINITE_STATE, NOT_FINITE_COMMAND, MONITOR, STAMP = 0, 1, 2, 3, 4, 5
"""Why :func:`run_periods` / :func:`run_torque_periods` stopped (``DONE``: it ran every period
asked for; ``STAMP``: a period's time was not the one its plan's targets were sampled for)."""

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
_DEPENDS = sources_hash(fused_period, dls_kernel)
"""The called kernels' sources, a closure constant of the kernel (``ambidex.kernel_sources``): a
changed callee recompiles."""


@njit(cache=True, nogil=True)
def _state_finite(qpos, qadr):  # type: ignore[no-untyped-def]
    """Whether the driven joints' positions are finite (their sum of squares, in index order,
    is below inf: the period's ``actuate`` would report the fault otherwise)."""
    ss = 0.0
    for j in range(qadr.shape[0]):
        x = qpos[qadr[j]]
        ss += x * x
    return ss < math.inf


@njit(cache=True, nogil=True)
def _force_trips(kind, limit, armed, f):  # type: ignore[no-untyped-def]
    """Whether a force monitor's evaluation on grip force ``f`` [N] would change more than its
    stamp (``skills.control.monitor.BatchCheck``): a NaN force, a slip monitor arming
    (``armed`` 0) or tripping, a crush over its limit."""
    if f != f:
        return True
    if kind == BATCH_SLIP:
        return (f >= limit) if armed == 0.0 else (f < limit)
    if kind == BATCH_CRUSH:
        return f > limit
    return False


@njit(cache=True, nogil=True)
def _out_of_bounds(buf, bound_pos, bound_lo, bound_hi):  # type: ignore[no-untyped-def]
    """Whether a joint-limit monitor's measured position (in the sample ``buf``) is outside
    its bounds [rad]."""
    out = False
    for r in range(bound_pos.shape[0]):
        x = buf[bound_pos[r]]
        if x < bound_lo[r] or x > bound_hi[r]:
            out = True
    return out


@njit(cache=True, nogil=True)
def _squares_finite(v):  # type: ignore[no-untyped-def]
    """Whether the sum of ``v``'s squares, left to right, is finite (a command a drive may
    take: a NaN or an overflow stops the batch)."""
    vv = 0.0
    for j in range(v.shape[0]):
        vv += v[j] * v[j]
    return vv < math.inf


@njit(cache=True, nogil=True)
def _write_commands(values, hold_pos, hold_val, table_pos, table_val, ran):  # type: ignore[no-untyped-def]
    """The holds' values and period ``ran``'s row of the tabled sessions' commands into the
    drive's ``values`` (at their JointIO positions)."""
    for j in range(hold_pos.shape[0]):
        values[hold_pos[j]] = hold_val[j]
    for j in range(table_pos.shape[0]):
        values[table_pos[j]] = table_val[ran, j]


def _build_kernel():  # type: ignore[no-untyped-def]
    depends = _DEPENDS

    @njit(cache=True, nogil=True)  # only arrays: other threads run meanwhile, as in mj_step
    def run_periods(  # type: ignore[no-untyped-def]
        n, substeps, model, data, keepalive_s, deadman_s, sample, dls_on, dls_pos, q, dls_args,
        targets, wrench_slots, hold_pos, hold_val, table_pos, table_val, force_checks, bound_pos,
        bound_lo, bound_hi, values, drive, head,
    ):  # fmt: skip
        """Up to ``n`` servo periods (the module docstring); ``targets`` (n, k, 4, 4): each
        period's DLS targets (0 rows: ``dls_args``' own); ``table_val`` (n, len ``table_pos``):
        each period's commands of the joints at ``table_pos`` (tabled sessions). Returns
        (periods run, why it stopped, the delay line's head, the last period's stamp [s], its
        sample buffer, its DLS set point, poses and status)."""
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
            if not _state_finite(qpos, qadr):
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
                if not _squares_finite(q_new):
                    why = NOT_FINITE_COMMAND
                    break
            f = status[2 * n_task] if force_checks.shape[0] else math.nan
            tripped = False
            for r in range(force_checks.shape[0]):
                tripped = _force_trips(
                    force_checks[r, 0], force_checks[r, 1], force_checks[r, 2], f
                )
                if tripped:
                    break
            if _out_of_bounds(buf, bound_pos, bound_lo, bound_hi):
                tripped = True
            if tripped:
                why = MONITOR
                break
            _write_commands(values, hold_pos, hold_val, table_pos, table_val, ran)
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


@njit(cache=True, nogil=True)
def _backup(h):  # type: ignore[no-untyped-def]
    """A copy of a hybrid session's state arrays in :func:`_save`'s order, for :func:`_restore`
    (observer, task inertia, force state, status, target, target velocity)."""
    return (h[5].copy(), h[13].copy(), h[14].copy(), h[15].copy(), h[16].copy(),
            h[17].copy(), h[18].copy(), h[6].copy(), h[7].copy())  # fmt: skip


@njit(cache=True, nogil=True)
def _save(h, backup):  # type: ignore[no-untyped-def]
    """Copy a hybrid session's state arrays (``HybridForceImpedance.batch_args``: observer,
    task inertia, force state, status, target, target velocity) to ``backup``."""
    backup[0][:] = h[5]
    backup[1][:] = h[13]
    backup[2][:] = h[14]
    backup[3][:] = h[15]
    backup[4][:] = h[16]
    backup[5][:] = h[17]
    backup[6][:] = h[18]
    backup[7][:] = h[6]
    backup[8][:] = h[7]


@njit(cache=True, nogil=True)
def _restore(h, backup):  # type: ignore[no-untyped-def]
    """Copy :func:`_save`'s ``backup`` back into the session's state arrays."""
    h[5][:] = backup[0]
    h[13][:] = backup[1]
    h[14][:] = backup[2]
    h[15][:] = backup[3]
    h[16][:] = backup[4]
    h[17][:] = backup[5]
    h[18][:] = backup[6]
    h[6][:] = backup[7]
    h[7][:] = backup[8]


def _build_torque_kernel(depends: str, force_at: int):  # type: ignore[no-untyped-def]
    global _step_session

    @njit(cache=True, nogil=True)
    def step_session(h, pos, buf, nj, tau_before, values, steps, dt_s):  # type: ignore[no-untyped-def]
        """One ``hybrid`` session's step in a batch: its joints' q, dq (of the sample ``buf``)
        and previous torque, :func:`hybrid_period`, its torques into ``values``. Returns
        (whether the torques are not finite, the wrench, the point's pose)."""
        if len(depends) == 0:  # never: keeps the callees' hash in the cache key
            dt_s = 0.0
        m = pos.shape[0]
        q = np.empty(m)
        dq = np.empty(m)
        tp = np.empty(m)
        for j in range(m):
            q[j] = buf[pos[j]]
            dq[j] = buf[nj + pos[j]]
            tp[j] = tau_before[pos[j]]
        u, w, T = hybrid_period(
            h[0], h[1], h[2], h[3], q, dq, tp, dt_s, h[4], h[5], h[6], h[7], h[8], h[9], h[10],
            h[11], h[12], steps % h[20] == 0, h[13], h[14], h[15], h[16], h[17], h[18],
        )  # fmt: skip
        if not _squares_finite(u):
            return True, w, T
        for j in range(m):
            values[pos[j]] = u[j]
        return False, w, T

    _step_session = step_session  # a global of the kernel below (a closure would key its cache)

    @njit(cache=True, nogil=True)
    def run_torque_periods(  # type: ignore[no-untyped-def]
        n, substeps, model, data, keepalive_s, deadman_s, sample, dt_s, stamps, n_hybrid, h0,
        pos0, plan0, vel0, h1, pos1, plan1, vel1, hold_pos, hold_val, table_pos, table_val,
        force_checks, bound_pos, bound_lo, bound_hi, values, codes, last, target, gains, tau,
        ctrl, act,
    ):  # fmt: skip
        """Up to ``n`` servo periods of a torque (impedance) drive with ``n_hybrid`` (0, 1 or 2)
        ``hybrid`` sessions (``h0`` / ``h1``: ``HybridForceImpedance.batch_args``, on the
        JointIO positions ``pos0`` / ``pos1``; ``plan0`` / ``vel0``: each period's target pose
        and velocity, 0 rows: the target stays; with 0 sessions ``h0`` / ``h1`` are not
        stepped), position holds and tabled sessions (as :func:`run_periods`), the periods at
        ``stamps``
        [s] (0 rows: any; a period at another time stops the batch), as :func:`run_periods`
        does for a position drive. ``force_checks`` rows: (kind, limit, armed, reads h0,
        reads h1). A stop restores the stopping period's session state. Returns (periods
        run, why it stopped, the last period's stamp [s], its sample buffer, its commanded
        torque before the period (the sample's ``tau_commanded``), and per session the
        last step's wrench and point pose)."""
        if len(depends) == 0:  # never: keeps the callees' hash in the cache key
            n = 0
        qpos, qadr = sample[0], sample[3]
        nj = qadr.shape[0]
        clock = np.empty(1)
        ran, why = 0, DONE
        t_last = math.nan
        buf_last = np.empty(0)
        tau_cmd_last = tau.copy()
        w0, T0, w1, T1 = np.zeros(6), np.eye(4), np.zeros(6), np.eye(4)
        b0, b1 = _backup(h0), _backup(h1)
        steps0, steps1 = h0[19], h1[19]
        prev = last
        while ran < n:
            _mj_get_state(model, data, clock.ctypes.data, _STATE_TIME)  # type: ignore[call-overload]
            t = clock[0]
            if t - keepalive_s > deadman_s:
                why = WATCHDOG
                break
            if stamps.shape[0] > 0 and t != stamps[ran]:
                why = STAMP
                break
            if not _state_finite(qpos, qadr):
                why = NOT_FINITE_STATE
                break
            buf = sample_plain(*sample)
            tau_before = tau.copy()
            bad, w0n, T0n = False, w0, T0
            if n_hybrid > 0:
                _save(h0, b0)
            if n_hybrid > 1:
                _save(h1, b1)
            if n_hybrid > 0:
                if plan0.shape[0] > 0:
                    h0[6][:, :] = plan0[ran]
                    h0[7][:3] = vel0[ran]
                bad, w0n, T0n = _step_session(
                    h0, pos0, buf, nj, tau_before, values, steps0 + ran, dt_s
                )
            w1n, T1n = w1, T1
            if n_hybrid > 1 and not bad:
                if plan1.shape[0] > 0:
                    h1[6][:, :] = plan1[ran]
                    h1[7][:3] = vel1[ran]
                bad, w1n, T1n = _step_session(
                    h1, pos1, buf, nj, tau_before, values, steps1 + ran, dt_s
                )
            tripped = False
            if not bad:
                f0 = h0[18][force_at]
                f1 = h1[18][force_at] if n_hybrid > 1 else math.nan
                for r in range(force_checks.shape[0]):
                    kind, limit, armed = force_checks[r, 0], force_checks[r, 1], force_checks[r, 2]
                    use0, use1 = force_checks[r, 3] != 0.0, force_checks[r, 4] != 0.0
                    if (use0 and f0 != f0) or (use1 and f1 != f1):
                        tripped = True
                        break
                    # the pair's weaker grip for slip, the stronger for crush (as the monitors)
                    f = f0 if use0 else f1
                    if use0 and use1:
                        f = min(f0, f1) if kind == BATCH_SLIP else max(f0, f1)
                    tripped = _force_trips(kind, limit, armed, f)
                    if tripped:
                        break
                if _out_of_bounds(buf, bound_pos, bound_lo, bound_hi):
                    tripped = True
            if bad or tripped:
                if n_hybrid > 0:
                    _restore(h0, b0)
                if n_hybrid > 1:
                    _restore(h1, b1)
                why = NOT_FINITE_COMMAND if bad else MONITOR
                break
            _write_commands(values, hold_pos, hold_val, table_pos, table_val, ran)
            impedance_drive(
                codes, prev, values, buf[:nj], buf[nj : 2 * nj], target, gains, dt_s, tau,
                ctrl, act,
            )  # fmt: skip
            prev = codes
            for _ in range(substeps):
                _mj_step(model, data)
            ran += 1
            t_last, buf_last, tau_cmd_last = t, buf, tau_before
            if n_hybrid > 0:
                w0, T0 = w0n, T0n
            if n_hybrid > 1:
                w1, T1 = w1n, T1n
        return ran, why, t_last, buf_last, tau_cmd_last, w0, T0, w1, T1

    return run_torque_periods


_torque: list[object] = []


def torque_kernel():  # type: ignore[no-untyped-def]
    """:func:`run_torque_periods`, built (and loaded from numba's cache) on the first call."""
    if not _torque:
        global hybrid_period
        hybrid_kernel, dynamics_kernel = kernel_modules()
        hybrid_period = hybrid_kernel.hybrid_period
        # every file whose code the torque kernel compiles in (hybrid_period's callees too)
        depends = sources_hash(fused_period, dls_kernel, hybrid_kernel, dynamics_kernel)
        force_at = hybrid_kernel.STATUS_FIELDS.index("contact_force_n")
        _torque.append(_build_torque_kernel(depends, force_at))
    return _torque[0]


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
        self._slot_arrays: dict[tuple[str, str], np.ndarray] = {}
        self._no_targets = np.zeros((0, 1, 4, 4))
        self._no_stamps = np.zeros(0)
        self._still = (np.zeros((0, 4, 4)), np.zeros((0, 3)))
        """A torque session's targets that stay (``HybridSession.batch_targets``' 0 rows)."""
        self._no_hybrid: tuple[object, ...] = ()
        """``hybrid_period``'s arguments of a synthetic chain (:meth:`_warm_up_torque`), passed
        for the sessions of a torque batch without ``hybrid`` sessions (not stepped then)."""
        self.periods = 0
        """Servo periods run in batches so far (for tests and benches)."""
        self._warm_up()

    def _warm_up(self) -> None:
        """Load the kernel's machine code (from numba's cache) now, at the world's build, with
        the argument types of every later call: not in the first batch inside a task (50 ms)."""
        io = self._io
        drive = io.drive
        if type(drive) is ImpedanceDrive:
            self._warm_up_torque(drive)
            return
        if type(drive) is not PositionDrive:
            return
        state, head = drive.batch_state()
        q, args = self._no_dls
        none_i, none_f = np.zeros(0, dtype=np.int64), np.zeros(0)
        run_periods(
            0, io.substeps, self._model._address, self._data._address, 0.0, math.inf,
            io.kernel_args, False, none_i, q, args, self._no_targets, none_i, none_i, none_f,
            none_i, np.zeros((0, 0)), np.zeros((0, 3)), none_i, none_f, none_f, io.command_values,
            (io.command_codes, *state), head,
        )  # fmt: skip

    def _warm_up_torque(self, drive: ImpedanceDrive) -> None:
        """:meth:`_warm_up` of :func:`run_torque_periods` (0 periods, a synthetic 7-joint
        chain for the sessions' arguments, of the types ``HybridForceImpedance.batch_args``
        gives)."""
        hybrid_kernel, dynamics_kernel = kernel_modules()
        io, n = self._io, 7
        kernel = torque_kernel()
        inertia = (np.eye(6), np.eye(6), np.eye(n), np.zeros((6, n)))
        h = (
            *dynamics_kernel.chain_for_warm_up(n), False, 100.0, np.zeros(2 * n + 1), np.eye(4),
            np.zeros(6), np.full(3, np.nan), np.zeros(n), np.ones(len(hybrid_kernel.GAINS)),
            10.0, True, *inertia, np.zeros(len(hybrid_kernel.FORCE_STATE)),
            np.zeros(len(hybrid_kernel.STATUS_FIELDS)), 0, 1,
        )  # fmt: skip
        self._no_hybrid = h
        codes = np.zeros(len(io.joint_names), dtype=int)
        pos = np.zeros(0, dtype=np.int64)
        none_f = np.zeros(0)
        plan, vel = np.zeros((0, 4, 4)), np.zeros((0, 3))
        kernel(
            0, io.substeps, self._model._address, self._data._address, 0.0, math.inf,
            io.kernel_args, drive.dt_s, none_f, 1, h, pos, plan, vel, h, pos, plan, vel, pos,
            none_f, pos, np.zeros((0, 0)), np.zeros((0, 5)), pos, none_f, none_f,
            io.command_values, codes, codes,
            np.zeros(len(codes)), np.zeros((4, len(codes))), np.zeros(len(codes)),
            self._data.ctrl, codes,
        )  # fmt: skip

    def run(self, periods: int) -> int:
        """Run up to ``periods`` servo periods as one batch; returns how many ran (0: the next
        period must run in Python, because it is not eligible or it stopped the batch)."""
        io, manager = self._io, self._manager
        drive = io.drive
        if periods <= 0 or not io.batch_ready(manager.modes):
            return 0
        if type(drive) is ImpedanceDrive:
            return self._run_torque(drive, periods)
        if type(drive) is not PositionDrive:
            return 0
        plan = manager.batch_plan(self._sensors, periods)
        if plan is None or plan.hybrids:
            return 0
        state, head = drive.batch_state()
        kernel_drive = (io.command_codes, *state)
        form = plan.dls_form
        if form is not None:
            q0, dls_args, targets = form.q_cmd, form.args, form.targets
            names = form.sensor_names
            slots = (
                self._wrench_slots(names)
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
            plan.hold_values, plan.table_positions, plan.table_values, plan.force_checks,
            plan.bound_positions, plan.bound_lo, plan.bound_hi, io.command_values, kernel_drive,
            head,
        )  # fmt: skip
        drive.set_batch_head(head)
        if ran == 0:
            return 0
        m = io.commit_batch(t, buf, ran)
        manager.commit_batch(plan, ran, m, io.command_values, q, poses, status.tolist())
        self.periods += ran
        return int(ran)

    def _wrench_slots(self, names: tuple[str, str]) -> np.ndarray:
        """Where the two sensors' wrenches are in a sample buffer (int64), made once."""
        slots = self._slot_arrays.get(names)
        if slots is None:
            slots = self._slot_arrays[names] = np.array(
                [self._slots[names[0]], self._slots[names[1]]], dtype=np.int64
            )
        return slots

    def _stamps(self, n: int) -> np.ndarray:
        """The times [s] of the next ``n`` servo periods: ``d->time`` as ``mj_step`` adds the
        timestep once per substep (a sequential sum, ``np.add.accumulate``; the kernel checks
        each; a mismatch stops the batch)."""
        substeps = self._io.substeps
        steps = np.full(n * substeps, float(self._model.opt.timestep))
        steps[0] = float(self._data.time)
        return np.ascontiguousarray(np.add.accumulate(steps)[::substeps])

    def _run_torque(self, drive: ImpedanceDrive, periods: int) -> int:
        """:meth:`run` on a torque (impedance) drive: ``hybrid`` sessions, holds and tabled
        sessions."""
        io, manager = self._io, self._manager
        state = drive.batch_state(io.command_codes)
        if state is None:
            return 0
        plan = manager.batch_plan(self._sensors, periods)
        if plan is None or plan.dls is not None:  # the torque kernel runs no DLS session
            return 0
        codes, last, target, gains, tau, ctrl, act = state
        n = plan.periods
        stamps = self._stamps(n)
        targets = []
        for s in plan.hybrids:
            got = s.runner.batch_targets(stamps)  # type: ignore[attr-defined]
            if got is None:
                return 0
            if got[0].shape[0]:
                n = min(n, got[0].shape[0])
            targets.append(got)
        moving = any(poses.shape[0] for poses, _ in targets)
        stamps_arr = stamps[:n] if moving else self._no_stamps
        if plan.hybrids:
            h0, pos0 = plan.hybrid_args[0], plan.hybrid_positions[0]
            plan0, vel0 = targets[0]
        else:
            h0, pos0 = self._no_hybrid, self._no_wrenches
            plan0, vel0 = self._still
        two = len(plan.hybrids) > 1
        h1 = plan.hybrid_args[1] if two else h0
        pos1 = plan.hybrid_positions[1] if two else pos0
        plan1, vel1 = targets[1] if two else (plan0, vel0)
        ran, _, t, buf, tau_cmd, w0, T0, w1, T1 = torque_kernel()(
            n, io.substeps, self._model._address, self._data._address,
            plan.keepalive_s, plan.deadman_s, io.kernel_args, drive.dt_s, stamps_arr,
            len(plan.hybrids), h0, pos0, plan0, vel0, h1, pos1, plan1, vel1,
            plan.hold_positions, plan.hold_values, plan.table_positions, plan.table_values,
            plan.force_checks, plan.bound_positions, plan.bound_lo, plan.bound_hi,
            io.command_values, codes, last, target, gains, tau, ctrl, act,
        )  # fmt: skip
        if ran == 0:
            return 0
        drive.commit_batch()
        m = io.commit_batch(t, buf, ran, tau_cmd)
        steps = ((w0, T0), (w1, T1))[: len(plan.hybrids)]
        manager.commit_batch(
            plan, ran, m, io.command_values, self._no_dls[0], self._no_targets[:, 0], [], steps
        )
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
