"""``reach_contacts`` leaf: human-like reach of each torque arm to its pre-contact pose (system B).

For every arm the contact (point, inward normal) comes from the blackboard (default
``/box/contacts``, written by the point-cloud leaf); the pre-contact pose is ``standoff_m`` back
along the normal with the tip's z along it. The path is the fPCA human-like reach (eq. 11),
tracked by the hybrid force/impedance controller with the force loop off.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from py_trees.common import Status
from pydantic import Field

from behaviours.control.common import ArmsLeaf, HybridLeafParams, contact_pose, hybrid_for
from behaviours.registry import register_leaf
from skills.control.hybrid import HybridForceImpedance
from skills.control.tracking import PlannedTargets
from skills.planning.human_like import HumanLikePlanner


class Plan(Protocol):
    """A time-parameterised path: pose (4x4) and linear velocity (3,) [m/s] at a time [s]."""

    duration_s: float

    def pose_at(self, t_s: float) -> np.ndarray: ...
    def velocity_at(self, t_s: float) -> np.ndarray: ...


class _PlanFeed:
    """Target setter for :class:`PlannedTargets`: the plan's pose and velocity at the
    tracker's time, so the impedance damps the velocity error (no lag from damping)."""

    def __init__(self, ctl: HybridForceImpedance, plan: Plan) -> None:
        self._ctl = ctl
        self._plan = plan
        self.tracker: PlannedTargets | None = None

    def __call__(self, Ts: Sequence[np.ndarray]) -> None:
        t = self.tracker.elapsed_s if self.tracker is not None else 0.0
        self._ctl.set_target(Ts[0], self._plan.velocity_at(t))


def track_plan(ctl: HybridForceImpedance, plan: Plan) -> PlannedTargets:
    """A servo-rate wrapper feeding ``ctl`` the plan's pose and velocity (install it)."""
    feed = _PlanFeed(ctl, plan)
    tracker = PlannedTargets(ctl, feed, [plan.pose_at], plan.duration_s)
    feed.tracker = tracker
    return tracker


class ReachContactsParams(HybridLeafParams):
    """Parameters of ``reach_contacts``."""

    standoff_m: float = Field(0.08, ge=0, le=0.5, description="pre-contact distance [m]")
    duration_s: float = Field(2.5, gt=0, le=20, description="duration of the reach [s]")
    tolerance_m: float = Field(0.005, gt=0, description="arrival radius of each tip [m]")


@register_leaf("reach_contacts", ReachContactsParams, category="control")
class ReachContacts(ArmsLeaf):
    """Reach every arm's pre-contact pose along a human-like (fPCA) path."""

    params: ReachContactsParams

    def __init__(self, name: str, params: ReachContactsParams) -> None:
        super().__init__(name, params, params.contacts_key)

    def initialise(self) -> None:
        """Plan every arm's reach and install the tracking controllers."""
        p = self.params
        contacts = self.contacts()
        world = self.ctx.require_world(self.name)
        planner = HumanLikePlanner()
        self._ctls: list[tuple[HybridForceImpedance, PlannedTargets, np.ndarray]] = []
        for arm in self._arms:
            ctl = hybrid_for(world, arm, p, self.name)
            ctl.set_force(p.force_n, enabled=False)
            T0 = ctl.point_pose(arm.state().q)
            T_pre = contact_pose(contacts[arm.name], T0, self.name)
            T_pre[:3, 3] -= p.standoff_m * T_pre[:3, 2]
            plan = planner.plan(T0, T_pre, p.duration_s)
            tracker = track_plan(ctl, plan)
            arm.install(tracker)
            self._ctls.append((ctl, tracker, T_pre))
        self.start_clock()

    def update(self) -> Status:
        """Succeed when the plans have ended and every tip is within tolerance."""
        errors = [
            float(np.linalg.norm(ctl.point_pose(arm.state().q)[:3, 3] - T_pre[:3, 3]))
            for arm, (ctl, _, T_pre) in zip(self._arms, self._ctls, strict=True)
        ]
        done = all(tr.finished for _, tr, _ in self._ctls)
        if done and max(errors) <= self.params.tolerance_m:
            self.feedback_message = f"at pre-contact ({max(errors) * 1000:.1f} mm)"
            return Status.SUCCESS
        if self.elapsed_s() > self.params.timeout_s:
            self.feedback_message = f"timeout: tips {max(errors) * 1000:.1f} mm away"
            return Status.FAILURE
        self.feedback_message = f"reaching ({max(errors) * 1000:.0f} mm to go)"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        """Leave each arm on its impedance controller at its current target (no plan)."""
        for arm, (ctl, _, _) in zip(self._arms, getattr(self, "_ctls", []), strict=False):
            ctl.set_target(
                ctl.point_pose(arm.state().q) if new_status is not Status.SUCCESS else ctl.target
            )
            arm.install(ctl)
