"""``hybrid_release`` leaf: let go of the box and back every tip off it (system B).

Takes the squeezing sessions over from ``session_in``. Each arm's f_d first ramps down to zero
over ``ramp_s`` (the squeeze released without a jerk), then its force loop turns off and its
target backs ``distance_m`` off along the tip's z axis (out of the box) on a minimum-jerk
profile retargeted every tick. Succeeds when every tip is within ``tolerance_m`` of its retreat
pose; halted or failed, each tip freezes where it is with the force loop off.

Safe to run at any point of the task (also as the fallback after an abort or a guard trip):
when nothing handed sessions over yet (``session_in`` not set) the arms are held where they are
and the leaf succeeds; an arm whose session another session replaced or closed is driven by
that one and left alone. A session that failed fails the leaf with the controller's name (its
joints hold already).
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.session import Freeze, ServoStatus, SessionState, SetForce, SetTargets
from behaviours.control.arms_leaf import ArmsLeaf
from behaviours.control.common import distance_m
from behaviours.registry import bb_read, register_leaf
from skills.planning.human_like import MinimumJerkPlan


class HybridReleaseParams(BaseModel):
    """Parameters of ``hybrid_release``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arms: tuple[str, ...] = Field(
        default=("left", "right"), min_length=1, description="squeezing arms"
    )
    session_in: str = bb_read("/ctl/grasp", "the squeezing sessions: {arm: hybrid session}")
    ramp_s: float = Field(default=0.3, ge=0, le=5, description="time f_d takes down to zero [s]")
    distance_m: float = Field(
        default=0.08, gt=0, le=0.5, description="each tip backs off this far along its z axis [m]"
    )
    duration_s: float = Field(default=1.0, gt=0, le=20, description="duration of the retreat [s]")
    tolerance_m: float = Field(default=0.005, gt=0, description="arrival radius of each tip [m]")
    timeout_s: float = Field(
        default=10.0, gt=0, description="fail when not done after this long [s]"
    )


_GONE = (SessionState.REPLACED, SessionState.CLOSED)


@register_leaf("hybrid_release", HybridReleaseParams, category="control")
class HybridRelease(ArmsLeaf):
    """Ramp the squeeze down, turn the force loops off and back every tip off the box."""

    params: HybridReleaseParams

    def __init__(self, name: str, params: HybridReleaseParams) -> None:
        super().__init__(name, params, session_in=params.session_in)
        self._force_n: dict[str, float] = {}
        self._plans: dict[str, MinimumJerkPlan] = {}
        self._goals_m: dict[str, np.ndarray] = {}
        """Each retreat plan's end point (3,) [m]."""
        self._retreat_start_s = 0.0
        self._held = False

    def initialise(self) -> None:
        """Take the sessions over (hold the arms when there are none)."""
        self._problem = None
        self._handles = {}
        self._force_n = {}
        self._plans = {}
        self._goals_m = {}
        self._retreat_start_s = 0.0
        self._held = False
        self.start_clock()
        if not self._session_in or not self._bb.exists(self._session_in):
            for a in self._arms:
                a.hold()
            self._held = True
            return
        handles = self.sessions_in()
        if handles is None:
            return
        for arm, handle in handles.items():
            s = handle.status()
            if s.state in _GONE:
                continue
            self._handles[arm] = handle
            enabled = s.detail.get("force_enabled", 0.0) > 0.5
            self._force_n[arm] = float(s.detail.get("force_n", 0.0)) if enabled else 0.0
        statuses = self.statuses()
        if self.problem(statuses) is not None:
            return
        for arm, s in statuses.items():
            # this leaf sets the targets now: any plan stops, the target stays (at rest)
            stop = SetTargets((s.setpoints[0],)) if s.setpoints else Freeze()
            if not self.command(arm, stop):
                return

    def _start_retreat(self, arm: str, status: ServoStatus) -> MinimumJerkPlan | None:
        """Force loop off; plan the retreat from where the tip is, back along its z axis."""
        T0 = np.array(status.frame_poses[0])
        goal = T0.copy()
        goal[:3, 3] -= self.params.distance_m * T0[:3, 2]
        if not self.command(arm, SetForce(0.0, enabled=False)):
            return None
        self._retreat_start_s = self.elapsed_s()
        return MinimumJerkPlan(T0, goal, self.params.duration_s)

    def update(self) -> Status:
        """Ramp, then retreat; succeed when every tip has backed off."""
        p = self.params
        if self._held:
            self.feedback_message = "no squeeze was handed over: arms held where they are"
            return Status.SUCCESS
        statuses = self.statuses()
        problem = self.problem(statuses)
        if problem is not None:
            self.feedback_message = problem
            return Status.FAILURE
        t = self.elapsed_s()
        if t < p.ramp_s:
            scale = 1.0 - t / p.ramp_s
            for arm, f in self._force_n.items():
                if f > 0.0 and not self.command(arm, SetForce(f * scale, enabled=True)):
                    self.feedback_message = self._problem or ""
                    return Status.FAILURE
            self.feedback_later("releasing the squeeze ({:.0f} %)", scale * 100)
            return Status.RUNNING
        errors = []
        for arm, s in statuses.items():
            plan = self._plans.get(arm)
            if plan is None:
                plan = self._start_retreat(arm, s)
                if plan is None:
                    self.feedback_message = self._problem or ""
                    return Status.FAILURE
                self._plans[arm] = plan
                self._goals_m[arm] = plan.pose_at(plan.duration_s)[:3, 3]
            tr = t - self._retreat_start_s
            if not self.command(arm, SetTargets((plan.pose_at(tr),), (plan.velocity_at(tr),))):
                self.feedback_message = self._problem or ""
                return Status.FAILURE
            errors.append(distance_m(s.frame_poses[0][:3, 3], self._goals_m[arm]))
        worst = max(errors, default=0.0)
        retreat_done = not self._plans or t - self._retreat_start_s >= p.duration_s
        if retreat_done and worst <= p.tolerance_m:
            self.feedback_message = f"released, tips {p.distance_m * 100:.0f} cm off the box"
            return Status.SUCCESS
        if t > p.timeout_s:
            self.feedback_message = f"timeout: a tip is {worst * 1000:.1f} mm from its retreat"
            return Status.FAILURE
        self.feedback_later("backing off ({:.0f} mm to go)", worst * 1000)
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """Leave the force loops off; halted or failed, freeze each tip where it is."""
        if new_status is Status.SUCCESS:
            self.command_safe_state(SetForce(0.0, enabled=False))
        else:
            self.command_safe_state(SetForce(0.0, enabled=False), Freeze())
        self._handles = {}
