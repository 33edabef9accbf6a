"""Will the arm's own controller get there? A kinematic roll-out of the task-space DLS along a
planned reach (system C).

A reach can be free of obstacles and still not arrive: on the Panda with the Allegro mount a
wrap grasp turned -35..-40 deg about the can leaves the final advance, the lift or the retract
7-24 mm short, with the arm at a singularity (smallest singular value of the hand's Jacobian
5e-4) and joint 5 drifting towards its limit while the task error stays. Whether a path ends so
depends on where the arm comes from: the ``dls`` session resolves the redundancy by its
minimum-norm steps (``skills.control.dls.TaskSpaceDls``: Kruse et al.'s eq. 3 with the
joint-limit potential, the error clamp and the rate clamp, the joints clamped at their limits).

:func:`roll_out_reach` runs that very controller, on a private copy of the arm's kinematic
model, along the planned waypoints: the target moves in samples of ``sample_m`` / ``sample_rad``
(as the session's smoother moves it, at about ``sample_m / (steps_per_sample * dt_s)``), the
controller integrates ``steps_per_sample`` steps of ``dt_s`` per sample, and at every *stop* (a
waypoint the tree's ``move_to_pose`` must arrive at) it may settle for ``settle_s``. The reach
is feasible when every stop is reached within its tolerance and the smallest singular value of
the hand's Jacobian stays above ``min_singular_value`` there. No dynamics, contacts or timing:
the servo tracks the set point within a few 0.1 mm in free space (stiffness 4000 N m/rad,
gravity compensated), so the set point's kinematics are what decide.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import SkillError
from skills.control.dls import DlsModel, DlsParams, TaskSpaceDls
from skills.control.orientation import pose_distance
from skills.control.potentials import PotentialParams, build_potentials
from skills.planning.clear_approach import ClearApproach, sample_path


class ReachRolloutParams(BaseModel):
    """Settings of the roll-out (the controller's own settings are ``dls`` and
    ``potentials``, the ``move_to_pose`` leaf's defaults)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    dls: DlsParams = Field(default_factory=DlsParams, description="the session's DLS law")
    potentials: PotentialParams = Field(
        default_factory=PotentialParams, description="the session's joint-limit potential"
    )
    dt_s: float = Field(
        default=0.05,
        gt=0.0,
        le=0.2,
        description="integration step [s] (K dt = 0.1 with the default 2/s gains: stable, and "
        "the rate clamp of 0.5 rad/s still binds as in the servo's 1 ms steps)",
    )
    sample_m: float = Field(default=0.02, gt=0.0, le=0.1, description="target step [m]")
    sample_rad: float = Field(default=0.1, gt=0.0, le=0.5, description="target turn step [rad]")
    steps_per_sample: int = Field(
        default=4, ge=1, le=50, description="controller steps per target step"
    )
    settle_s: float = Field(
        default=3.0, gt=0.0, le=30.0, description="longest settling at a stop [s]"
    )
    position_tolerance_m: float = Field(
        default=0.003, gt=0.0, le=0.1, description="a stop is reached within this [m]"
    )
    orientation_tolerance_rad: float = Field(
        default=0.03, gt=0.0, le=0.5, description="and within this angle [rad]"
    )
    min_singular_value: float = Field(
        default=0.03,
        ge=0.0,
        le=1.0,
        description="smallest singular value of the hand's 6 x 7 Jacobian allowed at a stop "
        "(m or rad per rad; the plans of the stuck seeds read 6e-4-0.019, those that arrived "
        "0.054-0.19)",
    )


@dataclass(frozen=True)
class ReachRollout:
    """What the roll-out found.

    Attributes:
        feasible: every stop reached, the Jacobian well-conditioned at each.
        failed_stop: index (into the waypoints) of the first stop not reached or singular (-1
            when feasible).
        position_error_m: the largest position error left at a stop [m].
        orientation_error_rad: the largest angle error left at a stop [rad].
        min_singular_value: the smallest singular value of the Jacobian at the stops.
        q_end: the joint set point at the end [rad] (the arm's group order).
        steps: controller steps integrated.
    """

    feasible: bool
    failed_stop: int
    position_error_m: float
    orientation_error_rad: float
    min_singular_value: float
    q_end: np.ndarray
    steps: int


class ReachChecker:
    """Rolls the ``dls`` session's controller out along waypoints (see the module docstring).

    Args:
        model: the arm's kinematic model (a private copy: the roll-out runs in a job, beside
            the servo).
        joint_names: the arm's joints, in the order of ``q``.
        frame: the task frame the waypoints are poses of (the hand's grasp frame).
        params: the roll-out's settings.
    """

    def __init__(
        self,
        model: DlsModel,
        joint_names: Sequence[str],
        frame: str,
        params: ReachRolloutParams | None = None,
    ) -> None:
        self.params = p = params or ReachRolloutParams()
        self._model = model
        self._frame = frame
        self._joint_names = tuple(joint_names)
        self._idx = model.joint_index(self._joint_names)
        potentials = build_potentials(
            PotentialParams(
                joint_margin_rad=p.potentials.joint_margin_rad, gamma_q=p.potentials.gamma_q
            ),
            model.q_min,
            model.q_max,
            (frame,),
        )
        self._dls = TaskSpaceDls(model, self._joint_names, (frame,), p.dls, potentials)
        self._q_min = np.asarray(model.q_min, dtype=float)[self._idx]
        self._q_max = np.asarray(model.q_max, dtype=float)[self._idx]

    def frame_pose(self, q: np.ndarray) -> np.ndarray:
        """The task frame's pose (4x4) at group configuration ``q`` [m]."""
        return self._model.frame_pose(self._full(q), self._frame)

    def _full(self, q: np.ndarray) -> np.ndarray:
        qf = self._model.neutral()
        qf[self._idx] = q
        return qf

    def _integrate(self, q: np.ndarray, steps: int) -> np.ndarray:
        dt = self.params.dt_s
        for _ in range(steps):
            q = np.clip(q + dt * self._dls.compute_rates(q), self._q_min, self._q_max)
        return q

    def _errors(self, q: np.ndarray, T_target: np.ndarray) -> tuple[float, float]:
        return pose_distance(self.frame_pose(q), T_target)

    def _singular_value(self, q: np.ndarray) -> float:
        J = self._model.frame_jacobian(self._full(q), self._frame)[:, self._idx]
        return float(np.linalg.svd(J, compute_uv=False)[-1])

    def roll_out(
        self, q_start: np.ndarray, waypoints: Sequence[np.ndarray], stops: Sequence[int]
    ) -> ReachRollout:
        """Follow ``waypoints`` (4x4 poses of the frame) from ``q_start``, straight segments
        between them, settling at the waypoints whose index is in ``stops``.

        Raises:
            SkillError: ``q_start`` of the wrong length or not finite, fewer than one
                waypoint, or a stop index outside the waypoints.
        """
        p = self.params
        q = np.array(q_start, dtype=float)
        if q.shape != (len(self._joint_names),) or not np.all(np.isfinite(q)):
            raise SkillError(
                f"reach roll-out: q_start must be {len(self._joint_names)} finite joint "
                f"positions [rad], got {np.round(q, 4).tolist()}"
            )
        if not waypoints:
            raise SkillError("reach roll-out: no waypoints")
        stop_set = set(stops)
        if any(s < 0 or s >= len(waypoints) for s in stop_set):
            raise SkillError(
                f"reach roll-out: stops {sorted(stop_set)} outside the {len(waypoints)} waypoints"
            )
        settle = max(1, math.ceil(p.settle_s / p.dt_s))
        chunk = max(1, math.ceil(0.25 / p.dt_s))
        steps, worst_p, worst_a, min_sv = 0, 0.0, 0.0, math.inf
        here = self.frame_pose(q)
        for i, T in enumerate(waypoints):
            for S in sample_path([here, np.asarray(T, float)], p.sample_m, p.sample_rad)[1:]:
                self._dls.set_targets([S])
                q = self._integrate(q, p.steps_per_sample)
                steps += p.steps_per_sample
            here = np.asarray(T, float)
            if i not in stop_set:
                continue
            dp, da = self._errors(q, here)
            left = settle
            while (dp > p.position_tolerance_m or da > p.orientation_tolerance_rad) and left > 0:
                q = self._integrate(q, min(chunk, left))
                steps, left = steps + min(chunk, left), left - min(chunk, left)
                dp, da = self._errors(q, here)
            sv = self._singular_value(q)
            worst_p, worst_a, min_sv = max(worst_p, dp), max(worst_a, da), min(min_sv, sv)
            reached = dp <= p.position_tolerance_m and da <= p.orientation_tolerance_rad
            if not reached or sv < p.min_singular_value:
                return ReachRollout(False, i, worst_p, worst_a, min_sv, q, steps)
        return ReachRollout(True, -1, worst_p, worst_a, min_sv, q, steps)


def grasp_waypoints(plan: ClearApproach, final_m: float, lift_m: float) -> list[np.ndarray]:
    """The hand's stops of system C's tree for a planned reach (4x4 each) [m]: rise, above
    the pre-grasp, pre-grasp, approach, grasp, the final advance ``final_m`` further along the
    approach (the tree's 1 cm plus what an operator's correction may add), and the lift
    ``lift_m`` straight up from there (the retract after a failed grasp goes there too)."""
    final = np.array(plan.T_world_grasp, dtype=float)
    final[:3, 3] += final_m * final[:3, 2]
    lift = final.copy()
    lift[2, 3] += lift_m
    return [
        plan.T_world_rise,
        plan.T_world_above,
        plan.T_world_pregrasp,
        plan.T_world_approach,
        plan.T_world_grasp,
        final,
        lift,
    ]
