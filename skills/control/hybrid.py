"""Modular hybrid force/impedance control of one torque-controlled arm (hybrid paper, eq. 1-9).

Around a point of interest ``cr`` rigidly attached to the tip (offset ``r`` in tip axes), with
``J_cr = [[I, -[R r]x], [0, I]] J_tip`` (eq. 1) and ``z`` the tip's z axis (into the object)::

    F_imp = -K_C(rho_imp) e - D_C (v - v_d)                impedance, eq. 2-6
                                     (e: position error; sin(angle) times axis of R R_d^T)
    F_frc = rho_frc (f_d + kp e_f + ki int e_f + kd de_f/dt) z            force PID, eq. 7-9
    tau   = J_cr^T (F_imp + F_frc) + N tau_null (+ g(q))

- ``v_d`` is the target's velocity when a moving target gives it (:meth:`set_target`), else 0.
- ``K_C = diag(R diag(k_t, k_t, rho_imp k_t) R^T, k_r I)``; ``D_C`` critically damped from the
  Cartesian inertia ``Lambda = (J M^-1 J^T)^-1`` by the factorisation design
  ``D = zeta (Lambda^1/2 K^1/2 + K^1/2 Lambda^1/2)``.
- ``rho_imp`` (adaptive stiffness) fades the stiffness along ``z`` from 1 when the point is more
  than ``delta_imp`` (1 cm) from its target along ``z`` (either side) to 0 at the target, so the
  force loop alone sets the squeeze while a target moved away still pulls the tip back. With
  the force loop off the controller is a plain impedance (``rho_imp = 1``), so a tip tracks
  its target along z too.
- ``rho_frc`` (disabling factor) fades the force command from 1 at the contact point to 0 when
  the point of interest is ``delta_frc`` (5 cm) or more away from it, so an arm pulled off the
  object stops pushing. The contact point is the target's position unless
  :meth:`HybridForceImpedance.set_contact` pins it (e.g. to the box face from perception).
- The Cartesian inertia, its square root, the null-space projector and ``(J^T)^+`` are
  refreshed every ``inertia_update_steps`` servo steps (5 ms by default; they change slowly).
- ``e_f = f_d - f`` with ``f = -F_ext . z`` the compressive contact force from the momentum
  observer (:mod:`skills.control.observer`); the integral runs only while ``rho_frc > 0``.

Both fades are the smooth cosine step ``1/2 (1 - cos(pi s))`` on ``s`` clipped to [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import SkillError
from ambidex.servo import CommandMode, ServoInput
from skills.control.observer import MomentumObserver, ObserverParams
from skills.control.orientation import skew

if TYPE_CHECKING:
    from skills.control.dynamics_kernel import PackedDynamics


class DynamicsModel(Protocol):
    """The part of ``skills.kinematics.model.RobotModel`` the controller uses."""

    def joint_index(self, names: Sequence[str]) -> np.ndarray: ...
    def neutral(self) -> np.ndarray: ...
    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray: ...
    def with_frame(self, name: str, frame: str, T_frame_new: np.ndarray) -> DynamicsModel: ...
    def frame_id(self, frame: str) -> int: ...
    def gravity(self, q: np.ndarray) -> np.ndarray: ...
    def servo_terms(
        self, q: np.ndarray, dq: np.ndarray, frame_id: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...


class HybridParams(BaseModel):
    """Hybrid force/impedance parameters (SI units; gains and fades from the hybrid paper).

    Chosen for system B's robot (one source: leaves nest this model, never copy its fields):
    ``tip_offset_m`` is the soft hemispherical tip's apex, 3 cm along the tip frame's z from
    its centre (``drivers/descriptions/panda.py``), where the tip touches a face; and
    ``gravity_compensation`` is False because a Franka drive (and the simulated one) adds
    g(q) to the commanded torque itself. Both were 0 / True in the skill and 0.03 / False in
    the leaves before; the leaves' values are the robot's.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    translational_stiffness_n_m: float = Field(default=600.0, gt=0, description="k_t [N/m]")
    rotational_stiffness_nm_rad: float = Field(default=20.0, gt=0, description="k_r [N m/rad]")
    damping_ratio: float = Field(
        default=1.0, ge=0, description="zeta of the impedance (1 = critical) [1]"
    )
    force_n: float = Field(
        default=10.0,
        ge=0,
        le=100,
        description="f_d, desired contact force along the tip z axis [N]",
    )
    kp: float = Field(default=1.5, ge=0, description="proportional force gain [1]")
    ki: float = Field(default=0.3, ge=0, description="integral force gain [1/s]")
    kd: float = Field(default=0.0, ge=0, description="derivative force gain [s]")
    delta_imp_m: float = Field(
        default=0.01,
        gt=0,
        description="distance along z over which the stiffness fades (rho_imp) [m]",
    )
    delta_frc_m: float = Field(
        default=0.05,
        gt=0,
        description="distance over which the force control fades out (rho_frc) [m]",
    )
    integral_limit_n: float = Field(default=10.0, ge=0, description="bound on ki * int e_f [N]")
    nullspace_stiffness_nm_rad: float = Field(
        default=2.0,
        ge=0,
        description="joint stiffness towards the start posture, null space [N m/rad]",
    )
    nullspace_damping_nms_rad: float = Field(
        default=1.0, ge=0, description="joint damping in the null space [N m s/rad]"
    )
    gravity_compensation: bool = Field(
        default=False,
        description="add g(q) to the command (False where the drive compensates gravity)",
    )
    observer: ObserverParams = Field(
        default=ObserverParams(), description="the momentum observer (the force sensor)"
    )
    tip_offset_m: tuple[float, float, float] = Field(
        default=(0.0, 0.0, 0.03),
        description="point of interest in tip axes, the r of J_cr (the soft tip's apex) [m]",
    )
    inertia_update_steps: int = Field(
        default=5,
        ge=1,
        le=100,
        description="servo steps between refreshes of Lambda, Lambda^1/2 and N (1 = every) [1]",
    )


def cosine_step(s: float) -> float:
    """0 for s <= 0, 1 for s >= 1, ``1/2 (1 - cos(pi s))`` between (the servo step runs the
    compiled copy, ``skills.control.hybrid_kernel.cosine_step``)."""
    s = min(1.0, max(0.0, s))
    return 0.5 * (1.0 - math.cos(math.pi * s))


def rho_imp(distance_to_target_along_z_m: float, delta_imp_m: float) -> float:
    """Adaptive-stiffness factor along z: 1 beyond ``delta_imp`` from the target, 0 at it."""
    return cosine_step(distance_to_target_along_z_m / delta_imp_m)


def rho_frc(distance_to_target_m: float, delta_frc_m: float) -> float:
    """Force-control factor: 1 at the target, 0 at ``delta_frc`` away or more."""
    return 1.0 - cosine_step(distance_to_target_m / delta_frc_m)


def shift_jacobian(J_tip: np.ndarray, r_world: np.ndarray) -> np.ndarray:
    """``J_cr`` (eq. 1): the Jacobian of the point ``p_tip + r_world`` rigidly on the tip."""
    J = J_tip.copy()
    J[:3] -= skew(r_world) @ J_tip[3:]
    return J


class TaskInertia(NamedTuple):
    """Task-space quantities of one configuration (slowly varying; refreshed every few steps).

    Attributes:
        inertia: Cartesian inertia ``Lambda = (J M^-1 J^T + mu I)^-1`` (6, 6) [kg, kg m^2].
        inertia_sqrt: ``Lambda^1/2`` (6, 6), for the damping design.
        nullspace: dynamically consistent projector ``N = I - J^T Lambda J M^-1`` (n, n).
        jacobian_pinv_t: ``(J^T)^+ = (J J^T)^-1 J`` (6, n), joint torques to a tip wrench.
    """

    inertia: np.ndarray
    inertia_sqrt: np.ndarray
    nullspace: np.ndarray
    jacobian_pinv_t: np.ndarray


def task_inertia(M: np.ndarray, J: np.ndarray, regularisation: float = 1e-6) -> TaskInertia:
    """Cartesian inertia, its square root, the null-space projector and ``(J^T)^+``.

    Args:
        M: joint-space mass matrix (n, n), symmetric positive definite (its upper triangle
            is read).
        J: task Jacobian (6, n) (``J_cr``, eq. 1).
        regularisation: ``mu`` added to ``J M^-1 J^T`` so a singular J keeps Lambda finite.

    The compiled :func:`skills.control.hybrid_kernel.task_inertia_into` (one eigendecomposition
    of ``Lambda^-1`` gives both ``Lambda`` and ``Lambda^1/2``; the SPD solves by Cholesky), as
    the controller's servo step runs it.

    Raises:
        SkillError: M is not positive definite.
    """
    from skills.control.hybrid_kernel import task_inertia_into  # numba: on first use

    n = M.shape[0]
    out = TaskInertia(np.empty((6, 6)), np.empty((6, 6)), np.empty((n, n)), np.empty((6, n)))
    M = np.ascontiguousarray(M, dtype=float)
    J = np.ascontiguousarray(J, dtype=float)
    if not task_inertia_into(M, J, regularisation, *out):
        raise SkillError("hybrid: the mass matrix is not positive definite")
    return out


def impedance_wrench(
    inertia_sqrt: np.ndarray,
    v: np.ndarray,
    e_p: Sequence[float],
    e_o: Sequence[float],
    z: Sequence[float],
    k_t_k_z: tuple[float, float],
    k_r: float,
    zeta: float,
) -> list[float]:
    """``F_imp = -K_C e - D_C v`` (eq. 2-6) as 6 floats: force [N] then torque [N m], world axes.

    The compiled :func:`skills.control.hybrid_kernel.impedance_into` the servo step runs:
    ``R diag(k_t, k_t, k_z) R^T = k_t I + (k_z - k_t) z z^T`` (``z`` the tip's z axis, the
    third column of R), so ``K_C`` and ``K_C^1/2`` act on a vector through dot products with
    ``z``; ``D_C v = zeta (A K^1/2 v + K^1/2 A v)`` with ``A = Lambda^1/2`` (symmetric).

    Args:
        inertia_sqrt: ``Lambda^1/2`` (6, 6). v: twist error (6,) [m/s, rad/s].
        e_p: position error (3) [m]. e_o: orientation error (3) [1]. z: tip z axis (3).
        k_t_k_z: stiffness across and along z [N/m]. k_r: rotational stiffness [N m/rad].
        zeta: damping ratio [1].
    """
    from skills.control.hybrid_kernel import impedance_into  # numba: on first use

    F = np.empty(6)
    impedance_into(
        np.ascontiguousarray(inertia_sqrt, dtype=float),
        np.ascontiguousarray(v, dtype=float),
        np.array(e_p, dtype=float),
        np.array(e_o, dtype=float),
        np.array(z, dtype=float),
        float(k_t_k_z[0]),
        float(k_t_k_z[1]),
        float(k_r),
        float(zeta),
        F,
    )
    return F.tolist()


@dataclass
class HybridStatus:
    """The latest step's quantities (read by the ``hybrid`` session's snapshot and by tests).

    Attributes:
        stamp_s: time [s]. rho_imp, rho_frc: the two factors [1].
        contact_force_n: estimated compressive force along the tip z axis [N].
        wrench_ext: estimated external wrench at the tip (force [N], torque [N m]), world axes.
        position_error_m: distance of the point of interest from its target [m].
        contact_distance_m: distance of the point of interest from the contact point [m].
        force_command_n: commanded force along z [N].
        frame_positions_m: the point of interest's position [m] (for workspace guards).
        tip_rotation: the tip frame's orientation (3, 3), world (the point's orientation).
        orientation_error_rad: angle of ``R R_d^T``, the point's turn from its target [rad].
        point_pose: the point of interest's pose (4x4), world [m], read-only; the array
            ``frame_positions_m`` and ``tip_rotation`` are views of (fresh every step).
    """

    stamp_s: float = float("nan")
    rho_imp: float = 1.0
    rho_frc: float = 0.0
    contact_force_n: float = 0.0
    wrench_ext: np.ndarray | None = None
    position_error_m: float = float("nan")
    contact_distance_m: float = float("nan")
    force_command_n: float = 0.0
    frame_positions_m: tuple[np.ndarray, ...] = ()
    tip_rotation: np.ndarray | None = None
    orientation_error_rad: float = float("nan")
    point_pose: np.ndarray | None = None


class HybridForceImpedance:
    """Hybrid force/impedance controller of one arm with a momentum observer (TORQUE mode)."""

    mode = CommandMode.TORQUE

    def __init__(
        self,
        model: DynamicsModel,
        joint_names: Sequence[str],
        tip_frame: str,
        params: HybridParams | None = None,
    ) -> None:
        """Args:
        model: a model whose configuration is exactly this arm (``RobotModel.reduced``).
        joint_names: the arm's joints in ``ServoInput`` order.
        tip_frame: the tip frame (z axis pointing out of the tip, into the object).
        params: controller parameters.
        """
        # the compiled step, imported here: importing numba and loading the machine code costs
        # about a CPU-second, which processes that import this module without running a
        # hybrid controller (every tree load) do not pay
        from skills.control import hybrid_kernel

        self._kernel = hybrid_kernel
        self.params = params or HybridParams()
        self._model = model
        self._idx = model.joint_index(tuple(joint_names))
        self._n = len(self._idx)
        self._q_full = model.neutral()
        if self._q_full.shape != (self._n,):
            raise SkillError(
                f"hybrid: the model must have exactly the arm's {self._n} joints "
                f"(use RobotModel.reduced), it has {self._q_full.shape[0]}"
            )
        self._r_tip = np.array(self.params.tip_offset_m, dtype=float)
        self._tip = tip_frame
        if np.any(self._r_tip != 0.0):
            # the point of interest as a frame of (a copy of) the model: its pose and J_cr
            # (eq. 1) come from pinocchio with the dynamics, no shift per step
            T_tip_point = np.eye(4)
            T_tip_point[:3, 3] = self._r_tip
            self._tip = f"{tip_frame}_point_of_interest"
            self._model = model.with_frame(self._tip, tip_frame, T_tip_point)
        self._fid = self._model.frame_id(self._tip)
        self._in_order = bool(np.array_equal(self._idx, np.arange(self._n)))
        self._target: np.ndarray | None = None
        self._target_velocity = np.zeros(6)
        self._contact = np.full(3, np.nan)  # NaN: the target's position
        self._force_n = self.params.force_n
        self._force_enabled = True
        self._force_state = np.zeros(len(hybrid_kernel.FORCE_STATE))
        self._q_null: np.ndarray | None = None
        self._steps = 0
        n = self._n
        self._inertia = TaskInertia(np.eye(6), np.eye(6), np.eye(n), np.zeros((6, n)))
        p = self.params
        self._gains = np.array([getattr(p, name) for name in hybrid_kernel.GAINS], dtype=float)
        self._gravity = p.gravity_compensation
        self._no_gravity = np.zeros(n)
        self._status_values = np.zeros(len(hybrid_kernel.STATUS_FIELDS))
        self.observer = MomentumObserver(n, p.observer)
        self.status = HybridStatus()
        self._dynamics = self._packed_dynamics()
        self.compiled_dynamics = self._dynamics is not None
        """Whether :meth:`step` takes M, C, the point's pose and J_cr (and g) from the compiled
        dynamics (``skills.control.dynamics_kernel``, one call per step) instead of pinocchio
        (four calls). True when the model is a chain of 1-DoF joints; False (settable, e.g. to
        compare) takes pinocchio, the reference. The two agree to rounding (~1e-15)."""

    def _packed_dynamics(self) -> PackedDynamics | None:
        """The model's chain, bodies and point of interest for the compiled dynamics, or None
        when the model cannot give them (not a chain of 1-DoF joints, or not a RobotModel)."""
        from skills.control import dynamics_kernel

        tree_of = getattr(self._model, "kinematic_tree", None)
        inertias_of = getattr(self._model, "body_inertias", None)
        if tree_of is None or inertias_of is None:
            return None
        tree = tree_of([self._tip])
        if tree is None:
            return None
        return dynamics_kernel.pack(tree, inertias_of())

    def set_target(self, T_world_point: np.ndarray, velocity_m_s: np.ndarray | None = None) -> None:
        """Retarget the point of interest's pose (4x4, copied; z into the object).

        Args:
            T_world_point: the target pose.
            velocity_m_s: the target's linear velocity (3,), world axes [m/s], for a moving
                target (the damping then acts on the velocity error); None: at rest.
        """
        T = np.array(T_world_point, dtype=float)
        if T.shape != (4, 4):
            raise SkillError(f"hybrid: target must be a 4x4 pose, got shape {T.shape}")
        if velocity_m_s is None:
            self._target_velocity[:3] = 0.0
        else:
            v = np.asarray(velocity_m_s, dtype=float)
            if v.shape != (3,) or not all(map(math.isfinite, v.tolist())):
                raise SkillError(f"hybrid: target velocity must be 3 finite values, got {v!r}")
            self._target_velocity[:3] = v
        self._target = T

    def set_contact(self, point_world_m: np.ndarray | None) -> None:
        """Pin the contact point rho_frc measures from (world, [m]); None: the target's position."""
        self._contact = (
            np.full(3, np.nan) if point_world_m is None else np.array(point_world_m, dtype=float)
        )

    @property
    def target(self) -> np.ndarray | None:
        """The current target (a copy) or None."""
        return None if self._target is None else self._target.copy()

    @property
    def force_n(self) -> float:
        """The current f_d [N]."""
        return self._force_n

    @property
    def force_enabled(self) -> bool:
        """Whether the force loop is on."""
        return self._force_enabled

    def set_force(self, force_n: float, enabled: bool = True) -> None:
        """Retarget f_d [N]; ``enabled=False`` turns the force loop off (pure impedance)."""
        if force_n < 0:
            raise SkillError(f"hybrid: force must be >= 0, got {force_n}")
        self._force_n = float(force_n)
        self._force_enabled = bool(enabled)
        if not enabled:
            self._force_state[0] = 0.0  # the integral

    def point_pose(self, q: np.ndarray) -> np.ndarray:
        """Pose of the point of interest at arm configuration ``q``."""
        return self._model.frame_pose(self._order(q), self._tip)

    def _order(self, q: np.ndarray) -> np.ndarray:
        qf = self._q_full
        qf[self._idx] = q
        return qf

    def batch_args(self) -> tuple[object, ...] | None:
        """The arguments of :func:`skills.control.hybrid_kernel.hybrid_period` for the next
        steps of a compiled batch (``drivers.mujoco.servo_batch``), but for q, dq, tau_prev,
        dt and ``refresh_inertia`` (the kernel passes those per period); the state arrays are
        this controller's own (the batch advances them in place). None where a step must run
        :meth:`step`: pinocchio's terms, before the first step, or joints out of order.

        Returns:
            (dyn_floats, dyn_ints, dyn_work, with_gravity, observer gain [1/s], observer state,
            target (4, 4), target velocity (6,), contact (3,), q_null, gains, f_d [N], force
            loop on, inertia, inertia_sqrt, nullspace, jacobian_pinv_t, force state, status,
            steps so far, inertia_update_steps).
        """
        dynamics = self._dynamics
        if (
            dynamics is None
            or not self.compiled_dynamics
            or self._target is None
            or self._q_null is None
            or not self._in_order
        ):
            return None
        return (
            *dynamics, self._gravity, self.observer.params.gain_per_s, self.observer.state,
            self._target, self._target_velocity, self._contact, self._q_null, self._gains,
            self._force_n, self._force_enabled, *self._inertia, self._force_state,
            self._status_values, self._steps, self.params.inertia_update_steps,
        )  # fmt: skip

    def commit_batch(
        self, steps: int, stamp_s: float, wrench: np.ndarray, T_point: np.ndarray
    ) -> None:
        """Take ``steps`` steps a compiled batch ran from :meth:`batch_args` (its state
        arrays advanced in place): the step count, and the status of the last step at
        ``stamp_s`` [s] with its external wrench and the point's pose (fresh arrays)."""
        self._steps += steps
        self._report(self._status_values, stamp_s, wrench, T_point)

    def _report(
        self, values: np.ndarray, stamp_s: float, wrench: np.ndarray, T_point: np.ndarray
    ) -> None:
        """The status of a step at ``stamp_s`` [s]: the law's seven status values (``rho_imp``
        ... ``orientation_error_rad``, the kernel's order), the external wrench [N, N m] and the
        point's pose in the world (fresh arrays: made read-only, the status hands out views)."""
        st = self.status
        (
            st.rho_imp,
            st.rho_frc,
            st.contact_force_n,
            st.position_error_m,
            st.contact_distance_m,
            st.force_command_n,
            st.orientation_error_rad,
        ) = values.tolist()
        st.stamp_s = stamp_s
        st.wrench_ext = wrench
        T_point.flags.writeable = False
        st.point_pose = T_point
        st.frame_positions_m = (T_point[:3, 3],)
        st.tip_rotation = T_point[:3, :3]

    def step(self, inp: ServoInput) -> np.ndarray:
        """One servo period: joint torques [N m] in ``inp.joint_names`` order.

        With :attr:`compiled_dynamics`, one compiled call
        (:func:`skills.control.hybrid_kernel.hybrid_period`) computes M, C, the point's pose
        and ``J_cr`` (eq. 1) and does the rest of the step; else pinocchio gives the terms
        (four calls) and :func:`skills.control.hybrid_kernel.hybrid_step` does the rest.
        """
        n = self._n
        if self._in_order:
            q = np.asarray(inp.q, dtype=float)
            dq = np.asarray(inp.dq, dtype=float)
            tau_prev = np.asarray(inp.tau_commanded, dtype=float)
        else:
            q, dq, tau_prev = (np.empty(n) for _ in range(3))
            q[self._idx], dq[self._idx], tau_prev[self._idx] = inp.q, inp.dq, inp.tau_commanded
        if q.shape != (n,) or dq.shape != (n,) or tau_prev.shape != (n,):
            raise SkillError(
                f"hybrid: q, dq and tau_commanded must have shape ({n},), got "
                f"{q.shape}, {dq.shape}, {tau_prev.shape}"
            )
        dynamics = self._dynamics if self.compiled_dynamics else None
        if dynamics is None:
            U, C, T, J = self._model.servo_terms(q, dq, self._fid)
            # the drive adds g itself (gravity_compensation False): neither the command nor the
            # observer needs g (the observer's tau - g is then the commanded torque)
            g = self._model.gravity(q) if self._gravity else self._no_gravity
        elif self._target is None:  # the first step: the target is where the point is
            T = self._model.frame_pose(q, self._tip)
        if self._target is None:
            self._target = np.eye(4)
            self._target[:3] = T[:3]
        if self._q_null is None:
            self._q_null = np.array(q, dtype=float)
        refresh = self._steps % self.params.inertia_update_steps == 0
        self._steps += 1
        status = self._status_values
        # the law's arguments after the rigid-body terms, the same for both kernels
        law = (
            inp.dt_s, self.observer.params.gain_per_s, self.observer.state, self._target,
            self._target_velocity, self._contact, self._q_null, self._gains, self._force_n,
            self._force_enabled, refresh, *self._inertia, self._force_state, status,
        )  # fmt: skip
        try:
            if dynamics is not None:
                tau, wrench, T = self._kernel.hybrid_period(
                    *dynamics, self._gravity, q, dq, tau_prev, *law
                )
            else:
                tau, wrench = self._kernel.hybrid_step(U, C, T, J, q, dq, tau_prev, g, *law)
        except ValueError as e:
            raise SkillError(str(e)) from e
        self._report(status, inp.stamp_s, wrench, T)
        return tau if self._in_order else tau[self._idx]
