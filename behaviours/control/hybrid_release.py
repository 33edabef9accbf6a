"""``hybrid_release`` leaf: let go of the box and back every tip off it (system B).

Each arm's hybrid force/impedance controller first ramps f_d down to zero over ``ramp_s``
(the squeeze released without a jerk), then turns the force loop off, and its target backs
``distance_m`` off along the tip's z axis (out of the box) on a minimum-jerk profile. Succeeds
when every tip is within ``tolerance_m`` of its retreat pose; halted or failed, each tip stays
where its target is with the force loop off. An arm without a hybrid controller is held.
Safe to run at any point of the task (also as the fallback after an abort or a guard trip).
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.control.common import ArmsLeaf, installed_hybrid
from behaviours.registry import register_leaf
from drivers.interfaces import Arm
from skills.control.hybrid import HybridForceImpedance
from skills.planning.human_like import MinimumJerkPlan


class HybridReleaseParams(BaseModel):
    """Parameters of ``hybrid_release``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arms: tuple[str, ...] = Field(("left", "right"), min_length=1, description="squeezing arms")
    ramp_s: float = Field(0.3, ge=0, le=5, description="time f_d takes down to zero [s]")
    distance_m: float = Field(
        0.08, gt=0, le=0.5, description="each tip backs off this far along its z axis [m]"
    )
    duration_s: float = Field(1.0, gt=0, le=20, description="duration of the retreat [s]")
    tolerance_m: float = Field(0.005, gt=0, description="arrival radius of each tip [m]")
    timeout_s: float = Field(10.0, gt=0, description="fail when not done after this long [s]")


class _Retreat:
    """One arm's release: its controller, the force it started from and the retreat plan."""

    def __init__(self, arm: Arm, ctl: HybridForceImpedance) -> None:
        self.arm = arm
        self.ctl = ctl
        self.force_n = ctl.force_n if ctl.force_enabled else 0.0
        self.plan: MinimumJerkPlan | None = None
        self.goal: np.ndarray | None = None


@register_leaf("hybrid_release", HybridReleaseParams, category="control")
class HybridRelease(ArmsLeaf):
    """Ramp the squeeze down, turn the force loops off and back every tip off the box."""

    params: HybridReleaseParams

    def __init__(self, name: str, params: HybridReleaseParams) -> None:
        super().__init__(name, params)
        self._retreats: list[_Retreat] = []

    def initialise(self) -> None:
        """Take over every arm's hybrid controller (arms without one are held)."""
        self._retreats = []
        for arm in self._arms:
            ctl = installed_hybrid(arm)
            if ctl is None:
                arm.hold()
                continue
            ctl.set_target(ctl.point_pose(arm.state().q) if ctl.target is None else ctl.target)
            arm.install(ctl)  # drop any plan wrapper: this leaf sets the targets now
            self._retreats.append(_Retreat(arm, ctl))
        self._retreat_start_s = 0.0
        self.start_clock()

    def _start_retreat(self, r: _Retreat) -> tuple[MinimumJerkPlan, np.ndarray]:
        """Force loop off; plan the retreat from where the tip is, back along its z axis."""
        r.ctl.set_force(0.0, enabled=False)
        T0 = r.ctl.point_pose(r.arm.state().q)
        goal = T0.copy()
        goal[:3, 3] -= self.params.distance_m * T0[:3, 2]
        r.plan = MinimumJerkPlan(T0, goal, self.params.duration_s)
        r.goal = goal
        self._retreat_start_s = self.elapsed_s()
        return r.plan, goal

    def update(self) -> Status:
        """Ramp, then retreat; succeed when every tip has backed off."""
        p = self.params
        t = self.elapsed_s()
        if t < p.ramp_s:
            scale = 1.0 - t / p.ramp_s
            for r in self._retreats:
                if r.force_n > 0.0:
                    r.ctl.set_force(r.force_n * scale, enabled=True)
            self.feedback_message = f"releasing the squeeze ({scale * 100:.0f} %)"
            return Status.RUNNING
        errors = []
        for r in self._retreats:
            plan, goal = (
                self._start_retreat(r) if r.plan is None or r.goal is None else (r.plan, r.goal)
            )
            tr = t - self._retreat_start_s
            r.ctl.set_target(plan.pose_at(tr), plan.velocity_at(tr))
            x = r.ctl.point_pose(r.arm.state().q)[:3, 3]
            errors.append(float(np.linalg.norm(x - goal[:3, 3])))
        worst = max(errors, default=0.0)
        retreat_done = not self._retreats or t - self._retreat_start_s >= p.duration_s
        if retreat_done and worst <= p.tolerance_m:
            self.feedback_message = f"released, tips {p.distance_m * 100:.0f} cm off the box"
            return Status.SUCCESS
        if t > p.timeout_s:
            self.feedback_message = f"timeout: a tip is {worst * 1000:.1f} mm from its retreat"
            return Status.FAILURE
        self.feedback_message = f"backing off ({worst * 1000:.0f} mm to go)"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        """Leave the force loops off; halted or failed, hold each tip where it is."""
        for r in self._retreats:
            r.ctl.set_force(0.0, enabled=False)
            if new_status is not Status.SUCCESS:
                r.ctl.set_target(r.ctl.point_pose(r.arm.state().q))
        self._retreats = []
