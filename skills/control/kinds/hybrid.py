"""The ``hybrid`` controller kind: hybrid force/impedance control of one torque arm as a session.

One session drives the point of interest of one arm's ``frame_role`` frame (default ``tip``;
the point is ``HybridParams.tip_offset_m`` in that frame's axes) with
:class:`~skills.control.hybrid.HybridForceImpedance` and its momentum observer (the force
sensor), built on ``model.reduced(joint_names)``. A session opens with the force loop **off**
(pure impedance: opening a session never pushes) and its target at the point's pose on the
first servo step (it holds in place). Commands (``ambidex.session``):

- ``SetTargets``: the point's target pose (one), with its linear velocity for a moving target
  (the damping then acts on the velocity error); a plan or smoother stops.
- ``SetGoals``: a goal through the jerk-limited Cartesian smoother (``smoothing``, or the limits
  the command carries), starting from the current target (or the measured pose); ``finished``
  when it arrives.
- ``FollowPlan``: sampled poses (and velocities) of one frame, played back at servo rate
  (:class:`~skills.planning.sampled_plan.PlanInterpolator`); at its end the target stays on the
  last sample at rest and ``finished`` turns true.
- ``SetForce``: f_d along the tip z axis and whether the force loop is on.
- ``SetContact``: pin the contact point rho_frc measures from (None: the target's position).
- ``Freeze``: plan and smoother stop and the target comes to rest: at the point where it is
  with the force loop off; where it is with the force loop on (a squeezed box is neither
  dropped nor lowered onto the tips' sag). The force loop stays as it is. ``Resume`` changes
  nothing (no integrator is frozen).

The snapshot: ``position_error_m`` / ``orientation_error_rad`` of the point from its target,
``forces_n`` {arm: the observer's compressive force along the tip z} (also
``squeeze_force_n``), ``frame_poses`` (the point of interest), ``setpoints`` (the target),
``finished``, and ``detail``: ``rho_imp``, ``rho_frc``, ``force_command_n``, ``force_enabled``
(1 or 0), ``force_n`` (f_d), ``contact_distance_m``.
"""

from __future__ import annotations

import itertools
import math
import weakref
from collections import deque
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import SkillError
from ambidex.servo import CommandMode, ServoInput, SessionContext
from ambidex.session import (
    FollowPlan,
    Freeze,
    Lifecycle,
    Resume,
    ServoStatus,
    SessionCommand,
    SessionState,
    SetContact,
    SetForce,
    SetGoals,
    SetTargets,
)
from skills.control.hybrid import HybridForceImpedance, HybridParams
from skills.control.kinds.registry import register_kind
from skills.control.tracking import SmoothingLimits
from skills.planning.jerk_limited import CartesianJerkLimited
from skills.planning.sampled_plan import PlanInterpolator

KIND = "hybrid"


class HybridSessionParams(BaseModel):
    """Parameters of a ``hybrid`` session: the skill's model, the frame, the smoother."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    hybrid: HybridParams = Field(
        default=HybridParams(), description="the hybrid force/impedance law (eq. 1-10)"
    )
    frame_role: str = Field(
        default="tip",
        min_length=1,
        description="role of the arm frame carrying the point of interest",
    )
    smoothing: SmoothingLimits = Field(
        default=SmoothingLimits.model_validate({}),
        description="limits of the smoother behind SetGoals",
    )


def _pose(value: np.ndarray, what: str) -> np.ndarray:
    T = np.array(value, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise SkillError(f"controller kind '{KIND}': {what} must be a finite 4x4 pose, got {T!r}")
    return T


def _one(poses: tuple[np.ndarray, ...], command: str) -> np.ndarray:
    if len(poses) != 1:
        raise SkillError(
            f"controller kind '{KIND}': {command} takes one pose (the point of interest), "
            f"got {len(poses)}"
        )
    return _pose(poses[0], f"the {command} pose")


_REDUCED: weakref.WeakKeyDictionary[Any, dict[tuple[str, ...], Any]] = weakref.WeakKeyDictionary()
"""Per arm model (``SessionContext.model``, held weakly): its reduced model per joint tuple."""


def reduced_model(model: Any, joint_names: Sequence[str]) -> Any:
    """``model.reduced(joint_names)``, built once per model and joints.

    A reduction costs 0.4-1.0 ms of CPU on a Panda (pinocchio builds a new model). A session
    open pays it under a served world's lock, where a real-time world's servo loop waits
    (``drivers/zenoh/servo_watch.py``), so it is cached. The world's kind warm-up
    (``drivers/zenoh/kind_warmup.py``) fills the cache before the world serves. The controller
    adds its point-of-interest frame to a copy of the model (``with_frame``). Sessions that
    share a reduced model without that copy (a zero ``tip_offset_m``) share its pinocchio data.
    That is safe because one servo thread steps the sessions of an arm one after the other, and
    each call computes from the configuration it is given.

    Raises:
        SkillError: unknown joint name (``RobotModel.reduced``).
    """
    joints = tuple(joint_names)
    per_model = _REDUCED.get(model)
    if per_model is None:
        per_model = _REDUCED[model] = {}
    reduced = per_model.get(joints)
    if reduced is None:
        reduced = per_model[joints] = model.reduced(joints)
    return reduced


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class HybridSession:
    """The driver side of a ``hybrid`` session (see the module docstring).

    Args:
        ctx: the arm's context (joints, frames, model, servo period, supported modes).
        params: the session's parameters.

    Raises:
        SkillError: the hardware takes no torque commands, or the arm has no ``frame_role``
            frame.
    """

    kind = KIND
    mode = CommandMode.TORQUE

    def __init__(self, ctx: SessionContext, params: HybridSessionParams) -> None:
        if CommandMode.TORQUE not in ctx.supported_modes:
            modes = sorted(m.value for m in ctx.supported_modes)
            raise SkillError(
                f"arm '{ctx.arm}': controller kind '{KIND}' commands torques; the hardware "
                f"takes {modes} (use a 'dls' session on position-controlled arms)"
            )
        frame = ctx.frames.get(params.frame_role)
        if frame is None:
            raise SkillError(
                f"arm '{ctx.arm}': controller kind '{KIND}' needs a '{params.frame_role}' frame; "
                f"the arm's frames are {dict(ctx.frames)}"
            )
        self._ctl = HybridForceImpedance(
            reduced_model(ctx.model, ctx.joint_names), ctx.joint_names, frame, params.hybrid
        )
        self._ctl.set_force(params.hybrid.force_n, enabled=False)
        self._arm = ctx.arm
        self._smoothing = params.smoothing
        self._plan: PlanInterpolator | None = None
        self._plan_t0_s: float | None = None
        self._smoother: CartesianJerkLimited | None = None
        self._goal: np.ndarray | None = None
        self._goal_limits = (params.smoothing.linear, params.smoothing.angular)
        self._finished = True
        self._ahead: deque[tuple[np.ndarray, bool]] = deque()
        """The smoother's next poses done ahead (:meth:`batch_targets`) and whether it had
        finished after each; each later step takes one, in order."""

    @property
    def controller(self) -> HybridForceImpedance:
        """The skill's controller (for tests and benchmarks on the driver side only)."""
        return self._ctl

    def step(self, inp: ServoInput) -> np.ndarray:
        """One servo period: feed the plan or smoother, then the controller's torques [N m]."""
        if self._plan is not None:
            if self._plan_t0_s is None:
                self._plan_t0_s = inp.stamp_s
            elapsed = inp.stamp_s - self._plan_t0_s
            poses, velocities = self._plan.at(elapsed)
            if self._plan.finished(elapsed):
                self._ctl.set_target(poses[0])
                self._plan = None
                self._finished = True
            else:
                self._ctl.set_target(poses[0], velocities[0])
        elif self._goal is not None:
            if self._smoother is None:
                start = self._ctl.target
                if start is None:
                    start = self._ctl.point_pose(np.asarray(inp.q, dtype=float))
                linear, angular = self._goal_limits
                self._smoother = CartesianJerkLimited(start, inp.dt_s, linear, angular)
                self._smoother.set_target(self._goal)
            if self._ahead:
                pose, finished = self._ahead.popleft()
            else:
                pose = self._smoother.update()
                finished = self._smoother.finished
            self._ctl.set_target(pose)
            if finished:
                self._finished = True
        return self._ctl.step(inp)

    def batch_args(self) -> tuple[object, ...] | None:
        """The controller's compiled-batch arguments (``HybridForceImpedance.batch_args``)
        while the target stays as it is or follows a started plan or smoother
        (:meth:`batch_targets`), else None (a plan's or smoother's first step: Python steps
        it)."""
        if (self._goal is not None and self._smoother is None) or (
            self._plan is not None and self._plan_t0_s is None
        ):
            return None
        return self._ctl.batch_args()

    def batch_targets(self, stamps_s: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The targets :meth:`step` would set in periods at ``stamps_s`` [s]: poses (n, 4, 4)
        and linear velocities (n, 3) [m/s] of the plan's samples, for as many leading periods
        as end before the plan does (its last period runs in Python, which ends the plan),
        sampled in one compiled call (``PlanInterpolator.sample_ahead``: what ``at`` gives);
        0 rows without a plan (the target stays); None where none of them can batch.

        A started ``SetGoals`` smoother (it does not read the measurement) is stepped ahead
        for every period instead (velocity 0: the targets it sets are at rest): those done
        before come first, each later :meth:`step` takes one, :meth:`commit_batch` a batch's.
        """
        if self._goal is not None:
            return self._smoother_ahead(len(stamps_s))
        plan, t0 = self._plan, self._plan_t0_s
        if plan is None:
            return np.zeros((0, 4, 4)), np.zeros((0, 3))
        if t0 is None:
            return None
        # a non-finite velocity ends the rows too: set_target refuses it (Python fails it)
        poses, velocities = plan.sample_ahead(stamps_s, t0)
        if not poses.shape[0]:
            return None
        return poses, velocities

    def _smoother_ahead(self, periods: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The smoother's poses of the next ``periods`` steps (see :meth:`batch_targets`)."""
        smoother, ahead = self._smoother, self._ahead
        if smoother is None:
            return None
        while len(ahead) < periods:
            pose = smoother.update()
            ahead.append((pose, smoother.finished))
        poses = np.array([pose for pose, _ in itertools.islice(ahead, periods)])
        if not np.isfinite(poses).all():
            return None  # the Python steps (queued ones first) fail the session
        return poses, np.zeros((periods, 3))

    def commit_batch(
        self, steps: int, stamp_s: float, wrench: np.ndarray, T_point: np.ndarray
    ) -> None:
        """Take ``steps`` steps a compiled batch ran (``HybridForceImpedance.commit_batch``;
        a smoother's steps done ahead among them)."""
        if self._goal is not None:
            for _ in range(steps):
                if self._ahead.popleft()[1]:
                    self._finished = True
        self._ctl.commit_batch(steps, stamp_s, wrench, T_point)

    def _stop_motion(self) -> None:
        self._plan = None
        self._plan_t0_s = None
        self._smoother = None
        self._goal = None
        self._finished = True
        self._ahead.clear()  # the smoother's steps done ahead go with it

    def apply(self, command: SessionCommand) -> None:
        """Take one command (see the module docstring).

        Raises:
            SkillError: a command this kind does not take, or a malformed one (the message
                names the kind and what was wrong).
        """
        if self._ahead and isinstance(command, SetGoals):
            raise SkillError(
                f"controller kind '{KIND}': {len(self._ahead)} smoother steps done ahead are "
                "not taken yet; retarget between servo batches (a driver bug)"
            )
        if isinstance(command, SetTargets):
            T = _one(command.poses, "SetTargets")
            v = None
            if command.velocities_m_s is not None:
                if len(command.velocities_m_s) != 1:
                    raise SkillError(
                        f"controller kind '{KIND}': SetTargets takes one velocity, "
                        f"got {len(command.velocities_m_s)}"
                    )
                v = np.asarray(command.velocities_m_s[0], dtype=float)
            self._stop_motion()
            self._ctl.set_target(T, v)
        elif isinstance(command, SetGoals):
            goal = _one(command.poses, "SetGoals")
            if command.velocities_m_s is not None:
                raise SkillError(
                    f"controller kind '{KIND}': SetGoals takes no velocities (its smoother "
                    "reaches goals at rest); send a moving target as SetTargets with velocities"
                )
            limits = (
                command.linear or self._smoothing.linear,
                command.angular or self._smoothing.angular,
            )
            if self._smoother is not None and limits == self._goal_limits:
                self._smoother.set_target(goal)
            else:
                self._smoother = None
            self._plan = None
            self._goal = goal
            self._goal_limits = limits
            self._finished = False
        elif isinstance(command, FollowPlan):
            poses = np.asarray(command.poses, dtype=float)
            if poses.ndim != 4 or poses.shape[1] != 1:
                raise SkillError(
                    f"controller kind '{KIND}': FollowPlan poses must have shape (m, 1, 4, 4) "
                    f"(one frame), got {poses.shape}"
                )
            plan = PlanInterpolator(command.stamps_s, poses, command.velocities_m_s)
            self._stop_motion()
            self._plan = plan
            self._finished = False
        elif isinstance(command, SetForce):
            if not math.isfinite(command.force_n):
                raise SkillError(f"controller kind '{KIND}': force must be finite, got NaN/inf")
            self._ctl.set_force(command.force_n, enabled=command.enabled)
        elif isinstance(command, SetContact):
            point = None
            if command.point_m is not None:
                point = np.asarray(command.point_m, dtype=float)
                if point.shape != (3,) or not np.all(np.isfinite(point)):
                    raise SkillError(
                        f"controller kind '{KIND}': contact point must be 3 finite values [m], "
                        f"got {command.point_m!r}"
                    )
            self._ctl.set_contact(point)
        elif isinstance(command, Freeze):
            self.freeze()
        elif not isinstance(command, Resume):
            raise SkillError(
                f"controller kind '{KIND}' takes SetTargets, SetGoals, FollowPlan, SetForce, "
                f"SetContact, Freeze and Resume, not {type(command).__name__}"
            )

    def freeze(self) -> None:
        """Stop in place: plan and smoother stop, the target comes to rest; the force loop
        stays as it is, so a squeezed object stays squeezed.

        With the force loop off the target moves to the point where it is (the arm stops
        there). With it on the target stays where it is: the tips hold the object against
        their impedance, sagging under its weight below their targets, and a target moved onto
        the sagging point would lower the object by as much again (system B: 8 mm in 2 s).
        """
        moving = self._plan is not None or self._goal is not None
        self._stop_motion()
        target = self._ctl.target
        if self._ctl.force_enabled and target is not None:
            self._ctl.set_target(target)  # at rest where it is
            return
        point = self._point_pose()
        if point is not None:
            self._ctl.set_target(point)
        elif moving and target is not None:
            self._ctl.set_target(target)

    def _point_pose(self) -> np.ndarray | None:
        """The point of interest at the latest step, read-only (None before the first step)."""
        return self._ctl.status.point_pose

    def snapshot(
        self, session: str, arm: str, state: SessionState, lifecycle: Lifecycle
    ) -> ServoStatus:
        """A consistent record of the latest step (fresh, read-only arrays)."""
        st = self._ctl.status
        point = self._point_pose()
        if point is None:
            return ServoStatus(
                session=session,
                kind=KIND,
                arm=arm,
                state=state,
                lifecycle=lifecycle,
                forces_n={arm: None},
                finished=self._finished,
            )
        target = self._ctl.target
        frame_target = () if target is None else (_read_only(target),)
        force = float(st.contact_force_n)
        return ServoStatus(
            session=session,
            kind=KIND,
            arm=arm,
            stamp_s=st.stamp_s,
            state=state,
            lifecycle=lifecycle,
            position_error_m=(float(st.position_error_m),),
            orientation_error_rad=(float(st.orientation_error_rad),),
            forces_n={arm: force},
            squeeze_force_n=force,
            frame_poses=(point,),
            setpoints=frame_target,
            finished=self._finished,
            detail={
                "rho_imp": float(st.rho_imp),
                "rho_frc": float(st.rho_frc),
                "force_command_n": float(st.force_command_n),
                "force_enabled": 1.0 if self._ctl.force_enabled else 0.0,
                "force_n": float(self._ctl.force_n),
                "contact_distance_m": float(st.contact_distance_m),
            },
        )

    def monitor_snapshot(self, session: str, arm: str) -> ServoStatus:
        """What the servo monitors read of the latest step (``ambidex.servo.MonitoredSession``):
        the contact force and the point of interest of :meth:`snapshot`, nothing else."""
        point = self._point_pose()
        if point is None:
            return ServoStatus(session=session, kind=KIND, arm=arm, forces_n={arm: None})
        st = self._ctl.status
        force = float(st.contact_force_n)
        return ServoStatus(
            session=session,
            kind=KIND,
            arm=arm,
            stamp_s=st.stamp_s,
            forces_n={arm: force},
            squeeze_force_n=force,
            frame_poses=(point,),
        )


def load_compiled() -> None:
    """Load the hybrid law's compiled servo step (``skills.control.hybrid_kernel``) now.

    A session's controller imports it when it is built (importing numba and loading the
    machine code costs about a CPU-second per process); a driver that will run hybrid sessions
    calls this at its start-up so that the first session opened inside a task does not pay it.
    The plans' compiled playback (``PlanInterpolator.sample_ahead``, a batch's plan targets)
    is loaded with it, by one call on a two-sample plan.
    """
    import skills.control.hybrid_kernel  # noqa: F401

    still = np.tile(np.eye(4), (2, 1, 1, 1))
    PlanInterpolator(np.array([0.0, 1e-3]), still).sample_ahead(np.array([5e-4]), 0.0)


def kernel_modules() -> tuple[ModuleType, ModuleType]:
    """The hybrid law's compiled modules (``skills.control.hybrid_kernel``: ``hybrid_period``,
    its argument layouts; ``skills.control.dynamics_kernel``: ``chain_for_warm_up``), for a
    driver that calls ``hybrid_period`` from its own compiled code (a batch of servo periods,
    ``drivers.mujoco.servo_batch``)."""
    import skills.control.dynamics_kernel as dynamics
    import skills.control.hybrid_kernel as kernel

    return kernel, dynamics


@register_kind(KIND, HybridSessionParams)
def build_hybrid(ctx: SessionContext, params: HybridSessionParams) -> HybridSession:
    """A hybrid force/impedance session on one torque arm (see the module docstring)."""
    return HybridSession(ctx, params)
