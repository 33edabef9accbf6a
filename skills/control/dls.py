"""Damped least-squares task-space controller with potential fields (Kruse et al., eq. 3-7).

Joint rates for a stacked task of k frames (k = 2 for system A's grippers: 12 x 15 with the
shared torso joint)::

    q_dot = -J_a^T (J_a J_a^T + beta I)^-1 K e  -  sum_k gamma_k grad_q U_k          (eq. 3, 4)

``e`` stacks, per frame, the position error saturated to ``max_position_error_m`` (the paper
found the clamp essential against jerk and force instability) and the vector part of the error
quaternion; ``J_a`` is the geometric Jacobian with the angular rows mapped through the
representation Jacobian (:mod:`skills.control.orientation`). Two optional extensions:

- squeeze (eq. 6): a :class:`~skills.control.squeeze.GeneralizedDamperSqueeze` moves both
  gripper position targets along the line between the two F/T sensors;
- held object (eq. 7): after :meth:`TaskSpaceDls.hold_object` the targets follow an object pose
  through the grasp fixed at that moment (``T_world_frame_d = T_world_object_d T_object_frame``),
  so each gripper's error is, to first order, the object's error mapped through the grasp
  matrix, ``G^T e_object`` (tested against :func:`skills.control.grasp.grasp_matrix`); the exact
  composition keeps the grasp rigid also for large object motions.

:class:`TaskSpaceDls` is a ``ServoController`` in POSITION mode: it integrates ``q_dot`` into a
joint set point. On a position interface with dead time (system A, 100-150 ms) the kinematics
are evaluated at that set point (closed-loop inverse kinematics), which keeps the loop free of
the interface delay; the measured joints only seed the set point when the controller starts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.linalg.lapack import dposv as _posv

from ambidex.errors import SkillError
from ambidex.servo import CommandMode, ServoInput
from skills.control.identity import identity
from skills.control.orientation import (
    orientation_error,
    quaternion_wxyz,
    representation_jacobian,
)
from skills.control.potentials import KeepInView, Potential, kernel_rows
from skills.control.squeeze import GeneralizedDamperSqueeze
from skills.kinematics.model import FrameKinematics, KinematicTree


class DlsModel(Protocol):
    """The part of ``skills.kinematics.model.RobotModel`` the controller uses."""

    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def q_min(self) -> np.ndarray: ...
    @property
    def q_max(self) -> np.ndarray: ...
    def neutral(self) -> np.ndarray: ...
    def joint_index(self, names: Sequence[str]) -> np.ndarray: ...
    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray: ...
    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray: ...
    def frame_kinematics(
        self, q: np.ndarray, frames: Sequence[str], jacobians: int | None = None
    ) -> FrameKinematics: ...


class DlsParams(BaseModel):
    """Parameters of the task-space DLS controller (SI units; Kruse et al.'s values).

    The gains give a 0.5 s time constant on each task row, slow enough for system A's
    100-150 ms position interface; the 5 cm clamp is the paper's remedy against jerk and force
    instability on large errors.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    position_gain_per_s: float = Field(
        default=2.0, gt=0, le=50, description="K, position rows [1/s]"
    )
    orientation_gain_per_s: float = Field(
        default=2.0, gt=0, le=50, description="K, quaternion-vector rows [1/s]"
    )
    damping: float = Field(default=1e-3, ge=0, le=1, description="beta of the DLS inverse [m^2]")
    max_position_error_m: float = Field(
        default=0.05, gt=0, le=1, description="clamp on each frame's position error norm [m]"
    )
    max_joint_speed_rad_s: float = Field(
        default=0.5, gt=0, le=5, description="clamp on each joint rate [rad/s]"
    )


def saturate_norm(v: np.ndarray, max_norm: float) -> np.ndarray:
    """``v`` scaled down to norm ``max_norm`` if longer."""
    n = math.sqrt(float(v @ v))
    return v * (max_norm / n) if n > max_norm else v


def dls_rates(J: np.ndarray, e: np.ndarray, K: np.ndarray, damping: float) -> np.ndarray:
    """``-J^T (J J^T + beta I)^-1 K e`` (eq. 3); ``K`` a vector of per-row gains [1/s].

    ``J J^T + beta I`` is symmetric positive definite for ``beta > 0``: a Cholesky solve
    (LAPACK ``posv``, a quarter of ``numpy.linalg.solve``'s call overhead at servo rate); a
    general solve where it is only semi-definite (``beta = 0`` at a singularity).
    """
    return _solve_rates(J, -(K * e), damping * identity(J.shape[0]))


def _solve_rates(J: np.ndarray, b: np.ndarray, damping_eye: np.ndarray) -> np.ndarray:
    """``J^T (J J^T + beta I)^-1 b`` (:func:`dls_rates` with ``b = -K e`` given)."""
    A = J.dot(J.T) + damping_eye
    _, x, info = _posv(A, b, overwrite_a=True)
    if info != 0:
        x = np.linalg.solve(J.dot(J.T) + damping_eye, b)
    return x.dot(J)


def pose_error(
    T: np.ndarray, T_desired: np.ndarray, max_position_error_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Task error (6,) ``[saturated p - p_d; eps]`` and the 3x3 representation Jacobian."""
    e = np.empty(6)
    e[:3] = saturate_norm(T[:3, 3] - T_desired[:3, 3], max_position_error_m)
    eps, eta = orientation_error(T[:3, :3], T_desired[:3, :3])
    e[3:] = eps
    return e, representation_jacobian(eps, eta)


def analytic_jacobian(J: np.ndarray, J_reps: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    """Stacked geometric Jacobian (6k x n) with each angular block mapped by its ``J_rep``.

    ``J_reps``: k matrices 3x3, or one array (k, 3, 3); one batched product maps all blocks.
    """
    Jr = np.asarray(J_reps, dtype=float)
    k = Jr.shape[0]
    Ja = J.copy()
    if k == 1:
        Ja[3:] = Jr[0].dot(J[3:])
    else:
        Ja.reshape(k, 6, -1)[:, 3:] = Jr @ J.reshape(k, 6, -1)[:, 3:]
    return Ja


@dataclass(frozen=True)
class SqueezeSetup:
    """Which frames squeeze: the two grippers (task frames 0 and 1) and their F/T sensors.

    Attributes:
        sensor_frames: model frames of the left and right F/T sensors.
        sensor_names: keys of ``ServoInput.wrenches`` for the same sensors.
    """

    sensor_frames: tuple[str, str]
    sensor_names: tuple[str, str]


@dataclass
class DlsStatus:
    """What the controller saw on its latest step (read by leaves and guards).

    Attributes:
        stamp_s: time of the step [s].
        position_error_m: unsaturated position error norm per task frame [m].
        orientation_error_rad: orientation error angle per task frame [rad].
        squeeze_force_n: projected squeeze force [N] (NaN when not squeezing or no reading).
        palm_forces_n: each sensor's force along the squeeze line (left, right) [N] (NaN as
            ``squeeze_force_n``); their mean is ``squeeze_force_n``.
        squeeze_offset_m: inward set-point travel of the squeeze [m].
        missing_sensors: F/T sensors absent from the latest input.
        frame_poses: task frames' poses (4x4) at the kinematics configuration [m] (fresh
            arrays of each step's kinematics record, never written afterwards).
    """

    stamp_s: float = float("nan")
    position_error_m: tuple[float, ...] = ()
    orientation_error_rad: tuple[float, ...] = ()
    squeeze_force_n: float = float("nan")
    palm_forces_n: tuple[float, float] = (float("nan"), float("nan"))
    squeeze_offset_m: float = 0.0
    missing_sensors: tuple[str, ...] = field(default_factory=tuple)
    frame_poses: tuple[np.ndarray, ...] = ()


class DlsBatchForm(NamedTuple):
    """A :class:`TaskSpaceDls` step's compiled form for a batch of servo periods.

    Attributes:
        q_cmd: the set point the next period starts from [rad], shape (n,) (not written).
        args: ``dls_kernel.dls_step``'s arguments after ``q`` (the controller's own arrays: the
            squeeze offset and the status are stepped in place).
        sensor_names: the squeeze's left and right F/T sensors, or None without a squeeze.
        have_wrenches: whether both are read every period (then the batch copies their
            wrenches into ``args``' wrench array, entry 17, before each step).
        targets: per period the task frames' targets (periods, k, 4, 4), where a smoother
            moves them (``args``' targets unused then); shape (0, k, 4, 4): fixed targets.
    """

    q_cmd: np.ndarray
    args: tuple[Any, ...]
    sensor_names: tuple[str, str] | None
    have_wrenches: bool
    targets: np.ndarray


class _StepKinematics:
    """Poses of every frame a step needs and the task frames' Jacobians, one kinematics pass.

    Stands in for the model when the potentials are evaluated, so each step runs forward
    kinematics and the joint Jacobians once, whatever the number of frames. The other frames'
    Jacobians (a wall's or a camera's, needed only while its potential is active) are computed
    on demand, once per step.
    """

    def __init__(self, model: DlsModel, frames: Sequence[str], n_task: int) -> None:
        self._model = model
        self._frames = tuple(frames)
        self._n_task = n_task
        self._row = {f: k for k, f in enumerate(self._frames)}
        self.poses: tuple[np.ndarray, ...] = ()
        self.J = np.zeros((0, 0))
        self._extra_J: dict[str, np.ndarray] = {}

    def update(self, q: np.ndarray) -> None:
        kin = self._model.frame_kinematics(q, self._frames, self._n_task)
        self.poses = kin.poses
        self.J = kin.jacobian
        self._extra_J = {}

    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray:
        k = self._row.get(frame)
        return self._model.frame_pose(q, frame) if k is None else self.poses[k]

    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        k = self._row.get(frame)
        if k is not None and k < self._n_task:
            return self.J[6 * k : 6 * k + 6]
        J = self._extra_J.get(frame)
        if J is None:
            J = self._extra_J[frame] = self._model.frame_jacobian(q, frame)
        return J


class TaskSpaceDls:
    """Task-space DLS over k frames with potentials, optional squeeze and held object."""

    mode = CommandMode.POSITION

    def __init__(
        self,
        model: DlsModel,
        joint_names: Sequence[str],
        frames: Sequence[str],
        params: DlsParams | None = None,
        potentials: Sequence[Potential] = (),
        squeeze: GeneralizedDamperSqueeze | None = None,
        squeeze_setup: SqueezeSetup | None = None,
        compiled: bool = True,
    ) -> None:
        """Args:
        model: robot model (full configuration; joints outside ``joint_names`` stay neutral).
        joint_names: the servo group's joints, in the order of ``ServoInput.q``.
        frames: task frames (grippers), in order; targets are given in this order.
        params: controller parameters.
        potentials: repelling potentials evaluated at the full configuration.
        squeeze: squeeze law; needs ``squeeze_setup`` and exactly two frames.
        squeeze_setup: the F/T sensors of frames 0 and 1.
        compiled: run each step as one compiled call (``skills.control.dls_kernel``) where the
            model and the potentials allow it (a ``RobotModel`` of 1-DoF joints; joint-limit,
            wall and keep-in-view potentials); False: the numpy and pinocchio path (the
            reference the kernel is tested against; equal to rounding).
        """
        if not frames:
            raise SkillError("DLS: needs at least one task frame")
        if squeeze is not None and (squeeze_setup is None or len(frames) != 2):
            raise SkillError("DLS: a squeeze needs two task frames and their F/T sensors")
        self.params = params or DlsParams()
        self._model = model
        self._joint_names = tuple(joint_names)
        self._idx = model.joint_index(self._joint_names)
        n = len(self._idx)
        contiguous = n > 0 and np.array_equal(self._idx, np.arange(self._idx[0], self._idx[0] + n))
        # the group's columns of the model: a slice (a view, no copy per step) where contiguous
        self._cols: slice | np.ndarray = (
            slice(int(self._idx[0]), int(self._idx[0]) + n) if contiguous else self._idx
        )
        self._frames = tuple(frames)
        self._potentials = tuple(potentials)
        self._squeeze = squeeze
        self._squeeze_setup = squeeze_setup
        self._q_full = model.neutral()
        self._q_min = np.asarray(model.q_min)[self._idx]
        self._q_max = np.asarray(model.q_max)[self._idx]
        k = len(self._frames)
        self._gains = (self.params.position_gain_per_s, self.params.orientation_gain_per_s)
        self._targets: list[np.ndarray] | None = None
        self._targets_stack: tuple[list[np.ndarray], np.ndarray] | None = None
        """The latest targets list (``set_targets``, ``set_object_target``) and the (k, 4, 4)
        array its entries are views of."""
        self._finite_targets: list[np.ndarray] | None = None
        """The latest targets list :meth:`batch_form` found finite."""
        self._object_target: np.ndarray | None = None
        self._T_object_frames: list[np.ndarray] | None = None
        self._object_frames_stack = np.zeros((0, 4, 4))
        """``_T_object_frames`` stacked, shape (k, 4, 4) (while an object is held)."""
        self._T_frame0_object: np.ndarray | None = None
        self._held_offset_m = 0.0
        self._last_shifts: list[tuple[float, float, float]] = [
            (0.0, 0.0, 0.0) for _ in self._frames
        ]
        self._q_cmd: np.ndarray | None = None
        self.status = DlsStatus()
        extra = [getattr(p, "frame", None) for p in self._potentials]
        if squeeze_setup is not None:
            extra += list(squeeze_setup.sensor_frames)
        all_frames = list(self._frames)
        for f in extra:
            if isinstance(f, str) and f not in all_frames:
                all_frames.append(f)
        self._kin = _StepKinematics(model, all_frames, len(self._frames))
        self._damping_eye = self.params.damping * identity(6 * k)
        # the representation map blockdiag(I, J_rep_1, I, J_rep_2, ...) (6k x 6k): the position
        # blocks stay identity, each step writes the J_rep entries (flat indices below) in one go
        self._rep_map = np.eye(6 * k)
        self._rep_flat = self._rep_map.reshape(-1)
        self._rep_index = np.array(
            [
                (6 * i + 3 + r) * 6 * k + 6 * i + 3 + c
                for i in range(k)
                for r in range(3)
                for c in range(3)
            ]
        )
        self._targets_rows: list[list[list[float]]] = []  # the targets' .tolist()
        self._targets_rows_of: list[np.ndarray] | None = None  # the list they were made of
        self._compiled = _CompiledStep.build(self, model, all_frames) if compiled else None

    @property
    def compiled(self) -> bool:
        """Whether the steps run compiled (``skills.control.dls_kernel``)."""
        return self._compiled is not None

    def set_gains(self, position_gain_per_s: float, orientation_gain_per_s: float) -> None:
        """Retarget K of the position and quaternion-vector rows [1/s] while running."""
        if position_gain_per_s <= 0 or orientation_gain_per_s <= 0:
            raise SkillError("DLS: gains must be > 0")
        self._gains = (float(position_gain_per_s), float(orientation_gain_per_s))

    def set_rest_configuration(self, q_full: np.ndarray) -> None:
        """Positions of the model's joints outside the servo group (default: neutral) [rad]."""
        q_full = np.asarray(q_full, dtype=float)
        if q_full.shape != self._q_full.shape:
            raise SkillError(f"DLS: rest configuration must have shape {self._q_full.shape}")
        self._q_full[:] = q_full  # in place: the compiled step holds this array

    def setpoint_poses(self) -> list[np.ndarray]:
        """The targets shifted by the running squeeze: where the set points are driven."""
        if self._targets is None:
            return []
        return [_shifted(T, dp) for T, dp in zip(self._targets, self._last_shifts, strict=True)]

    def hold_setpoints(self) -> None:
        """Safe state without removing the controller: stop where the set points are now.

        The targets become the current poses (at the integrated set point) and the squeeze
        integrator stops (zero squeeze increment), so a held object stays held.
        """
        if self._squeeze is not None:
            self._squeeze.freeze()
        k = len(self._frames)
        if len(self._kin.poses) < k:
            return
        poses = [
            _shifted(T, dp, -1.0)
            for T, dp in zip(self._kin.poses[:k], self._last_shifts, strict=True)
        ]
        if self._T_frame0_object is not None:
            self.set_object_target(poses[0] @ self._T_frame0_object)
        else:
            self._targets = poses

    def object_pose_estimate(self) -> np.ndarray:
        """The held object's pose implied by task frame 0 at the integrated set point."""
        if self._T_frame0_object is None or self._targets is None:
            raise SkillError("DLS: no object is held")
        k = len(self._frames)
        if len(self._kin.poses) < k:
            return self._targets[0] @ self._T_frame0_object
        T0 = _shifted(self._kin.poses[0], self._last_shifts[0], -1.0)
        return T0 @ self._T_frame0_object

    @property
    def holding_object(self) -> bool:
        """Whether the held-object task is active."""
        return self._T_object_frames is not None

    @property
    def frames(self) -> tuple[str, ...]:
        """The task frames, in target order."""
        return self._frames

    @property
    def squeeze(self) -> GeneralizedDamperSqueeze | None:
        """The squeeze law, if any (retarget its force with ``set_force``)."""
        return self._squeeze

    def set_targets(self, T_world_frames: Sequence[np.ndarray]) -> None:
        """Retarget every task frame to a world pose (4x4, copied); leaves object mode."""
        if len(T_world_frames) != len(self._frames):
            raise SkillError(f"DLS: need {len(self._frames)} targets, got {len(T_world_frames)}")
        try:
            stack = np.array(T_world_frames, dtype=float)  # one copy of them all
        except ValueError:  # ragged
            stack = np.zeros(0)
        if stack.shape != (len(self._frames), 4, 4):
            shapes = [np.shape(T) for T in T_world_frames]
            raise SkillError(f"DLS: targets must be 4x4 poses, got shapes {shapes}")
        self._targets = list(stack)
        self._targets_stack = (self._targets, stack)
        self.release_object()

    def hold_object(
        self, T_world_object: np.ndarray, T_world_frames: Sequence[np.ndarray] | None = None
    ) -> None:
        """Switch to the held-object task (eq. 7), fixing the grasp at the given poses.

        From here on each frame's target is ``T_world_object_desired @ T_object_frame`` with the
        grasp ``T_object_frame`` fixed now, so the frames' errors are, to first order, the object
        error mapped through the grasp matrix, ``G^T e_object`` (see :mod:`skills.control.grasp`).
        A running squeeze keeps acting along the line, relative to its offset now.

        Args:
            T_world_object: the object's pose now (from perception) [m].
            T_world_frames: the task frames' poses now, same order as ``frames`` [m]; by default
                the current targets shifted by the running squeeze (the set points).
        """
        if T_world_frames is None:
            if self._targets is None:
                raise SkillError("DLS: hold_object needs frame poses or targets set before")
            T_world_frames = self.setpoint_poses()
        if len(T_world_frames) != len(self._frames):
            raise SkillError(
                f"DLS: need {len(self._frames)} frame poses, got {len(T_world_frames)}"
            )
        T_o = np.array(T_world_object, dtype=float)
        T_o_inv = np.linalg.inv(T_o)
        self._T_object_frames = [T_o_inv @ np.asarray(T, dtype=float) for T in T_world_frames]
        self._object_frames_stack = np.array(self._T_object_frames)
        self._T_frame0_object = np.linalg.inv(self._T_object_frames[0])
        self._held_offset_m = 0.0 if self._squeeze is None else self._squeeze.offset_m
        self.set_object_target(T_o)

    def set_object_target(self, T_world_object: np.ndarray) -> None:
        """Retarget the held object's pose (4x4, copied); needs :meth:`hold_object` first."""
        if self._T_object_frames is None:
            raise SkillError("DLS: set_object_target needs hold_object() first")
        T_od = np.array(T_world_object, dtype=float)
        if T_od.shape != (4, 4):
            raise SkillError(f"DLS: object target must be a 4x4 pose, got shape {T_od.shape}")
        self._object_target = T_od
        # one matmul over the stacked grasp (the same products as one per frame, to the bit):
        # the compiled step takes the stack as it is
        stack = np.matmul(T_od, self._object_frames_stack)
        self._targets = list(stack)
        self._targets_stack = (self._targets, stack)

    def release_object(self) -> None:
        """Leave the held-object task; the current targets stay."""
        self._T_object_frames = None
        self._T_frame0_object = None
        self._object_target = None

    @property
    def object_target(self) -> np.ndarray | None:
        """The held object's desired pose, or None outside the held-object task."""
        return None if self._object_target is None else self._object_target.copy()

    def targets(self) -> list[np.ndarray]:
        """Copies of the current frame targets (without the squeeze shift)."""
        return [] if self._targets is None else [T.copy() for T in self._targets]

    def reset(self) -> None:
        """Forget the integrated set point; the next step starts from the measured joints."""
        self._q_cmd = None

    def compute_rates(self, q: np.ndarray, inp: ServoInput | None = None) -> np.ndarray:
        """Joint rates (n,) at group configuration ``q``; updates :attr:`status`."""
        if self._targets is None:
            raise SkillError("DLS: no targets set")
        if self._compiled is not None:
            return self._compiled.run(np.array(q, dtype=float), inp, 0.0)
        qf = self._q_full
        qf[self._cols] = q
        kin = self._kin
        kin.update(qf)
        k = len(self._frames)
        poses = kin.poses[:k]
        J = kin.J[:, self._cols]
        offsets = self._squeeze_offsets(qf, inp)
        if offsets is not None:
            self._last_shifts = offsets
        b, J_reps = self._task_error(poses, self._targets, offsets)
        rep_flat = self._rep_flat
        rep_flat[self._rep_index] = J_reps
        # J_a = blockdiag(I, J_rep, ...) J: analytic_jacobian in one product
        dq = _solve_rates(self._rep_map.dot(J), b, self._damping_eye)  # eq. 3
        for pot in self._potentials:
            term = pot.compute(qf, kin)
            if term.value > 0.0:
                dq -= pot.gain * term.gradient[self._cols]
        # the poses are fresh arrays of this step's kinematics record: their columns need no copy
        self.status.frame_poses = tuple(poses)
        v_max = self.params.max_joint_speed_rad_s
        np.maximum(dq, -v_max, out=dq)
        return np.minimum(dq, v_max, out=dq)

    def _task_error(
        self,
        poses: Sequence[np.ndarray],
        targets: list[np.ndarray],
        offsets: list[tuple[float, float, float]] | None,
    ) -> tuple[np.ndarray, list[float]]:
        """``-K e`` (6 k,) and the ``J_rep`` blocks' entries (9 k, row-major per frame); fills
        the status errors.

        :func:`pose_error` per frame against the (squeeze-shifted) target, on plain floats
        (a small numpy operation costs more than its arithmetic at servo rate): ``R R_d^T``
        entry by entry, its quaternion, ``J_rep`` by
        :func:`~skills.control.orientation.representation_jacobian`'s formula.
        """
        if self._targets_rows_of is not targets:
            self._targets_rows = [T.tolist() for T in targets]
            self._targets_rows_of = targets
        max_e = self.params.max_position_error_m
        kp, ko = self._gains
        b: list[float] = []
        J_reps: list[float] = []
        pos_err, ang_err = [], []
        for i, (T, T_d) in enumerate(zip(poses, self._targets_rows, strict=True)):
            (r00, r01, r02, px), (r10, r11, r12, py), (r20, r21, r22, pz), _ = T.tolist()
            (d00, d01, d02, dx), (d10, d11, d12, dy), (d20, d21, d22, dz), _ = T_d
            if offsets is not None:
                ox, oy, oz = offsets[i]
                dx, dy, dz = dx + ox, dy + oy, dz + oz
            dx, dy, dz = px - dx, py - dy, pz - dz
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            if dist > max_e:
                scale = max_e / dist
                dx, dy, dz = dx * scale, dy * scale, dz * scale
            Re = (
                (
                    r00 * d00 + r01 * d01 + r02 * d02,
                    r00 * d10 + r01 * d11 + r02 * d12,
                    r00 * d20 + r01 * d21 + r02 * d22,
                ),
                (
                    r10 * d00 + r11 * d01 + r12 * d02,
                    r10 * d10 + r11 * d11 + r12 * d12,
                    r10 * d20 + r11 * d21 + r12 * d22,
                ),
                (
                    r20 * d00 + r21 * d01 + r22 * d02,
                    r20 * d10 + r21 * d11 + r22 * d12,
                    r20 * d20 + r21 * d21 + r22 * d22,
                ),
            )
            eta, ex, ey, ez = quaternion_wxyz(Re)
            b += (-kp * dx, -kp * dy, -kp * dz, -ko * ex, -ko * ey, -ko * ez)
            hx, hy, hz, h = 0.5 * ex, 0.5 * ey, 0.5 * ez, 0.5 * eta
            J_reps += (h, hz, -hy, -hz, h, hx, hy, -hx, h)
            pos_err.append(dist)
            ang_err.append(2.0 * math.asin(min(1.0, math.sqrt(ex * ex + ey * ey + ez * ez))))
        self.status.position_error_m = tuple(pos_err)
        self.status.orientation_error_rad = tuple(ang_err)
        return np.array(b), J_reps

    def step(self, inp: ServoInput) -> np.ndarray:
        """One servo period: integrate the rates into the joint set point [rad]."""
        if self._q_cmd is None:
            self._q_cmd = np.array(inp.q, dtype=float)
        self.status.stamp_s = inp.stamp_s
        if self._compiled is not None:
            if self._targets is None:
                raise SkillError("DLS: no targets set")
            self._q_cmd = q = self._compiled.run(self._q_cmd, inp, inp.dt_s)
            return q.copy()
        q = self.compute_rates(self._q_cmd, inp)
        q *= inp.dt_s
        q += self._q_cmd
        np.maximum(q, self._q_min, out=q)
        self._q_cmd = np.minimum(q, self._q_max, out=q)
        return q.copy()

    def batch_form(self, dt_s: float, sensors: Sequence[str]) -> DlsBatchForm | None:
        """What a batch of servo periods needs to run :meth:`step` in another compiled call
        (``drivers.mujoco.servo_batch``), or None where it cannot (not compiled, no targets or
        set point yet, targets that are not finite: the kernel's linear algebra raises on them,
        which inside a batch would leave the world's advance instead of failing the session).

        Args:
            dt_s: servo period [s].
            sensors: the F/T sensors every period's input will carry (a batch's inputs are
                noise- and dropout-free: the same sensors every period).
        """
        cs = self._compiled
        targets = self._targets
        if cs is None or targets is None or self._q_cmd is None:
            return None
        if targets is not self._finite_targets:  # a targets list is never written in place
            if not np.isfinite(self.targets_stack()).all():
                return None  # the kernel raises on them: the Python step fails the session
            self._finite_targets = targets
        names = cs.sensor_names
        have = names is not None and names[0] in sensors and names[1] in sensors
        k = len(self._frames)
        return DlsBatchForm(
            self._q_cmd, cs.batch_args(dt_s, have), names, have, np.zeros((0, k, 4, 4))
        )

    def targets_stack(self) -> np.ndarray:
        """The current targets (k, 4, 4) as the compiled step reads them (not to be written).

        Raises:
            SkillError: no targets set.
        """
        if self._targets is None:
            raise SkillError("DLS: no targets set")
        stack = self._targets_stack
        if stack is not None and stack[0] is self._targets:
            return stack[1]
        return np.array(self._targets, dtype=float)

    def object_targets(self, T_world_object: np.ndarray) -> np.ndarray:
        """The targets (k, 4, 4) :meth:`set_object_target` would set for this object pose
        (the same products), without setting them.

        Raises:
            SkillError: no object held.
        """
        if self._T_object_frames is None:
            raise SkillError("DLS: object targets need hold_object() first")
        return np.matmul(np.array(T_world_object, dtype=float), self._object_frames_stack)

    def commit_batch(
        self, q_cmd: np.ndarray, poses: np.ndarray, status: list[float], stamp_s: float
    ) -> None:
        """Take the last period of a batch (:meth:`batch_form`): the set point it integrated
        to [rad], its task frames' poses (k, 4, 4) and status array (as floats), its stamp [s];
        leaves what the same periods of :meth:`step` would have left."""
        if self._compiled is None:
            raise SkillError("DLS: a batch commit needs the compiled step")
        self._q_cmd = q_cmd
        self.status.stamp_s = stamp_s
        self._compiled.finish(poses, status, self._compiled.have)

    def _squeeze_offsets(
        self, qf: np.ndarray, inp: ServoInput | None
    ) -> list[tuple[float, float, float]] | None:
        """Each gripper's set-point shift along the squeeze line [m] (plain floats)."""
        if self._squeeze is None or self._squeeze_setup is None:
            return None
        setup = self._squeeze_setup
        lx, ly, lz = self._kin.frame_pose(qf, setup.sensor_frames[0])[:3, 3].tolist()
        rx, ry, rz = self._kin.frame_pose(qf, setup.sensor_frames[1])[:3, 3].tolist()
        ax, ay, az = rx - lx, ry - ly, rz - lz  # squeeze_axis: from the left to the right sensor
        n = math.sqrt(ax * ax + ay * ay + az * az)
        if n < 1e-9:
            raise SkillError("squeeze: the two F/T sensors coincide; the squeeze line is undefined")
        ax, ay, az = ax / n, ay / n, az / n
        name_l, name_r = setup.sensor_names
        w_l = None if inp is None else inp.wrenches.get(name_l)
        w_r = None if inp is None else inp.wrenches.get(name_r)
        if inp is not None and w_l is not None and w_r is not None:
            self.status.missing_sensors = ()
            fx, fy, fz = w_l[:3].tolist()
            f_l = abs(fx * ax + fy * ay + fz * az)  # palm_squeeze_forces
            fx, fy, fz = w_r[:3].tolist()
            f_r = abs(fx * ax + fy * ay + fz * az)
            f = 0.5 * (f_l + f_r)  # = projected_squeeze_force(w_l, w_r, axis)
            self._squeeze.update(f, inp.dt_s)
            self.status.squeeze_force_n = f
            self.status.palm_forces_n = (f_l, f_r)
        else:
            self.status.missing_sensors = tuple(
                n for n, w in ((name_l, w_l), (name_r, w_r)) if w is None
            )
            self.status.squeeze_force_n = float("nan")
            self.status.palm_forces_n = (float("nan"), float("nan"))
        self.status.squeeze_offset_m = self._squeeze.offset_m
        s = self._squeeze.offset_m - self._held_offset_m
        return [(s * ax, s * ay, s * az), (-s * ax, -s * ay, -s * az)]


def _shifted(T: np.ndarray, dp: tuple[float, float, float], sign: float = 1.0) -> np.ndarray:
    """``T`` with its position moved by ``sign * dp`` [m] (a copy)."""
    out = T.copy()
    out[:3, 3] += (sign * dp[0], sign * dp[1], sign * dp[2])
    return out


_TARGETS = 12
"""Where the targets (k, 4, 4) are in ``dls_kernel.dls_step``'s arguments."""


class _CompiledStep:
    """A :class:`TaskSpaceDls` step as one call of ``skills.control.dls_kernel.dls_step``.

    Holds the arrays the kernel reads (the chain, the potentials' rows, the gains) and
    writes back what the numpy path would have left: the status, the task frames' poses (on the
    controller's ``_StepKinematics``, for ``hold_setpoints``), the squeeze shifts and the
    squeeze integrator's state. Inputs are copied into the kernel's arrays only when they
    changed (new targets, gains, a view target), so a step is the kernel call and its status.
    """

    def __init__(
        self,
        dls: TaskSpaceDls,
        tree: KinematicTree,
        frames: list[str],
        rows: np.ndarray,
        band_lo: np.ndarray,
        band_hi: np.ndarray,
    ) -> None:
        from skills.control import dls_kernel  # numba: imported when a controller is built

        self._kernel: Callable[..., tuple[np.ndarray, np.ndarray]] = dls_kernel.dls_step
        self._dls = dls
        k = self._k = len(dls._frames)
        p = dls.params
        self._gains = np.array(
            [*dls._gains, p.max_position_error_m, p.damping, p.max_joint_speed_rad_s, 0.0]
        )
        self._gains_of = (*dls._gains, 0.0)
        self._views = [
            (i, pot) for i, pot in enumerate(dls._potentials) if isinstance(pot, KeepInView)
        ]
        self._view_targets: list[tuple[float, ...] | None] = [None] * len(self._views)
        self._targets_of: list[np.ndarray] | None = None
        self._status = np.zeros(2 * k + 7)
        self._squeeze = dls._squeeze
        self._sensor_names: tuple[str, str] | None = None
        squeeze_values = np.zeros(len(dls_kernel.SQUEEZE))
        sensor_rows = np.zeros(2, dtype=np.int64)
        setup = dls._squeeze_setup
        if self._squeeze is not None and setup is not None:
            sp = self._squeeze.params
            squeeze_values[[0, 3, 4, 5, 6, 7]] = (
                1.0, sp.gain_m_per_n_s, sp.beta_in, sp.beta_out, sp.dead_zone_n, sp.max_offset_m
            )  # fmt: skip
            sensor_rows[:] = [frames.index(f) for f in setup.sensor_frames]
            self._sensor_names = setup.sensor_names
        self._squeeze_values = squeeze_values
        self._wrenches = np.zeros((2, 6))  # the sensors' readings, copied in (any dtype)
        t = tree
        # the kernel's arguments in order: each step sets q (and new targets); the other arrays
        # are the same objects every step (written in place where they change)
        self._args: list[Any] = [
            None, dls._q_full, np.asarray(dls._idx, dtype=np.int64), t.parents, t.placements,
            t.axes, t.prismatic, t.q_index, t.frame_joints, t.frame_placements, t.moves, k,
            np.zeros((k, 4, 4)), self._gains, dls._q_min, dls._q_max, squeeze_values,
            sensor_rows, self._wrenches, rows, band_lo, band_hi, self._status,
        ]  # fmt: skip
        self._rows = rows

    @classmethod
    def build(
        cls, dls: TaskSpaceDls, model: DlsModel, frames: Sequence[str]
    ) -> _CompiledStep | None:
        """The compiled step of ``dls``, or None where the kernel does not cover the model (not
        a chain of 1-DoF joints) or a potential (another type)."""
        kinematic_tree = getattr(model, "kinematic_tree", None)  # a RobotModel's; not a fake's
        if kinematic_tree is None:
            return None
        tree = kinematic_tree(frames)
        if tree is None or len(dls._q_full) != tree.moves.shape[1]:
            return None
        frames = list(frames)
        rows = {f: i for i, f in enumerate(frames)}
        encoded = kernel_rows(dls._potentials, rows, len(dls._q_full))
        if encoded is None:
            return None
        return cls(dls, tree, frames, *encoded)

    def run(self, q: np.ndarray, inp: ServoInput | None, dt_s: float) -> np.ndarray:
        """One kernel call at the group configuration ``q``: the rates (``dt_s`` 0) or the new
        set point integrated over ``dt_s`` [s]; updates the controller's status."""
        have = self.prepare(inp, dt_s)
        args = self._args
        args[0] = q
        try:
            poses, out = self._kernel(*args)
        except ValueError as e:  # the kernel's one raise: the squeeze line
            raise SkillError(str(e)) from e
        self.finish(poses, self._status.tolist(), have)
        return out

    def prepare(self, inp: ServoInput | None, dt_s: float, have: bool | None = None) -> bool:
        """Bring the kernel's arrays up to date (new targets, gains, view targets, the squeeze's
        inputs, the sensors' wrenches of ``inp``); returns whether both squeeze sensors are read.

        ``have`` given (a batch of periods, ``batch_args``): the wrenches are not copied (the
        batch's kernel copies each period's) and ``have`` says whether they will be there.
        """
        dls = self._dls
        st = dls.status
        targets = dls._targets
        if targets is not self._targets_of:
            stack = dls._targets_stack
            self._args[_TARGETS] = (
                stack[1]
                if stack is not None and stack[0] is targets
                else np.array(targets, dtype=float)
            )
            self._targets_of = targets
        kp, ko = dls._gains
        if self._gains_of != (kp, ko, dt_s):
            self._gains[[0, 1, 5]] = self._gains_of = (kp, ko, dt_s)
        for i, (row, view) in enumerate(self._views):
            xyz = view.target_xyz
            if xyz is not self._view_targets[i]:
                self._rows[row, 3:6] = self._view_targets[i] = xyz
        squeeze = self._squeeze
        names = self._sensor_names
        if squeeze is None or names is None:
            return False
        if have is None:
            wrenches = {} if inp is None else inp.wrenches
            wl, wr = wrenches.get(names[0]), wrenches.get(names[1])
            have = wl is not None and wr is not None
            if have:
                self._wrenches[0] = wl
                self._wrenches[1] = wr
                st.missing_sensors = ()
            else:
                st.missing_sensors = tuple(
                    n for n, w in zip(names, (wl, wr), strict=True) if w is None
                )
        elif have:
            st.missing_sensors = ()
        sq = self._squeeze_values
        sq[1] = have
        sq[2] = squeeze.force_n
        sq[8] = squeeze.frozen
        sq[9] = squeeze.offset_m
        sq[10] = dls._held_offset_m
        return have

    def finish(self, poses: np.ndarray, values: list[float], have: bool) -> None:
        """Write back what a kernel call computed: the status (``values``: the kernel's status
        array as floats), the squeeze's commit and shifts, the task frames' ``poses``."""
        dls = self._dls
        st = dls.status
        k = self._k
        st.position_error_m = tuple(values[:k])
        st.orientation_error_rad = tuple(values[k : 2 * k])
        squeeze = self._squeeze
        if squeeze is not None and self._sensor_names is not None:
            f, f_l, f_r, offset, ax, ay, az = values[2 * k :]
            if have:
                squeeze.commit(f, offset)
                st.squeeze_force_n = f
                st.palm_forces_n = (f_l, f_r)
            else:
                st.squeeze_force_n = float("nan")
                st.palm_forces_n = (float("nan"), float("nan"))
            st.squeeze_offset_m = offset
            s = offset - dls._held_offset_m
            dls._last_shifts = [(s * ax, s * ay, s * az), (-s * ax, -s * ay, -s * az)]
        poses.flags.writeable = False  # fresh every step; its views go out in the status
        st.frame_poses = dls._kin.poses = tuple(poses)

    @property
    def have(self) -> bool:
        """Whether the latest kernel inputs had both squeeze sensors' wrenches."""
        return self._squeeze is not None and bool(self._squeeze_values[1])

    @property
    def sensor_names(self) -> tuple[str, str] | None:
        """The squeeze's left and right F/T sensors (keys of ``ServoInput.wrenches``), or None
        without a squeeze."""
        return self._sensor_names if self._squeeze is not None else None

    def batch_args(self, dt_s: float, have: bool) -> tuple[Any, ...]:
        """The kernel's arguments after ``q`` for a batch of periods (``prepare`` run first):
        the same array objects every call (the batch's kernel steps them in place)."""
        self.prepare(None, dt_s, have)
        args = self._args
        return (*args[1:11], int(args[11]), *args[12:])
