"""``reach_contacts`` leaf: human-like reach of each torque arm to its pre-contact pose (system B).

For every arm the contact (point, inward normal) comes from the blackboard (default
``/box/contacts``, written by the point-cloud leaf); the pre-contact pose is ``standoff_m`` back
along the normal with the tip's z along it. The path is the fPCA human-like reach (eq. 11),
tracked by the hybrid force/impedance controller with the force loop off, the plan's pose and
velocity fed to it at the servo rate (:func:`track_plan`).

Task metrics: per arm the planned path's median jerk and peak speed (sampled at 1 ms), and on
termination the RMS distance of the tip from its moving target and the executed path's median
jerk (sampled at 10 ms), via ``skills.metrics``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from py_trees.common import Status
from pydantic import Field

from behaviours.control.common import (
    ArmsLeaf,
    HybridLeafParams,
    contact_pose,
    hybrid_for,
)
from behaviours.registry import register_leaf
from skills.control.hybrid import HybridForceImpedance, StatusLog
from skills.control.tracking import PlannedTargets
from skills.metrics import median_cartesian_jerk, rms
from skills.planning.human_like import HumanLikePlan, HumanLikePlanner

METRIC_DT_S = 1e-3
"""Sample period of the planned path for its jerk metric [s]."""
METRIC_DECIMATION = 10
"""Servo steps per sample of the executed tip path for its jerk metric (10 ms at 1 kHz)."""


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
        self._logs: list[StatusLog] = []
        for arm in self._arms:
            ctl = hybrid_for(world, arm, p, self.name)
            ctl.set_force(p.force_n, enabled=False)
            T0 = ctl.point_pose(arm.state().q)
            T_pre = contact_pose(contacts[arm.name], T0, self.name)
            T_pre[:3, 3] -= p.standoff_m * T_pre[:3, 2]
            plan = planner.plan(T0, T_pre, p.duration_s)
            self._report_plan(arm.name, plan)
            tracker = track_plan(ctl, plan)
            log = StatusLog()
            ctl.monitors.attach(log)
            arm.install(tracker)
            self._ctls.append((ctl, tracker, T_pre))
            self._logs.append(log)
        self.start_clock()

    def _report_plan(self, arm: str, plan: HumanLikePlan) -> None:
        """Median jerk and peak speed of the planned path (sampled at 1 ms)."""
        t = np.arange(0.0, plan.duration_s + 0.5 * METRIC_DT_S, METRIC_DT_S)
        path = plan.axis_values(t, 0).T
        speed = np.linalg.norm(plan.axis_values(t, 1), axis=0)
        report = self.ctx.metrics.report
        jerk = median_cartesian_jerk(path, METRIC_DT_S)
        report(f"{self.name}.{arm}.planned_median_jerk_m_s3", round(jerk, 4))
        report(f"{self.name}.{arm}.planned_peak_speed_m_s", round(float(speed.max()), 4))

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

    def halt(self, new_status: Status) -> None:
        """Leave each arm on its impedance controller at its current target (no plan); report
        how the tips tracked the plans. A reset after the leaf finished commands nothing."""
        ctls = getattr(self, "_ctls", [])
        for arm, (ctl, _, _) in zip(self._arms, ctls, strict=False):
            ctl.set_target(
                ctl.point_pose(arm.state().q) if new_status is not Status.SUCCESS else ctl.target
            )
            arm.install(ctl)
        for arm, (ctl, _, _), log in zip(
            self._arms, ctls, getattr(self, "_logs", []), strict=False
        ):
            ctl.monitors.detach(log)
            self._report_tracking(arm.name, log)
        self._logs = []

    def _report_tracking(self, arm: str, log: StatusLog) -> None:
        """RMS distance from the moving target and median jerk of the executed tip path."""
        if len(log.position_m) < 4 * METRIC_DECIMATION:
            return
        report = self.ctx.metrics.report
        err = np.array(log.position_error_m)
        report(f"{self.name}.{arm}.tracking_rmse_m", round(rms(err), 5))
        path = np.array(log.position_m[::METRIC_DECIMATION])
        dt = METRIC_DECIMATION * (log.stamp_s[1] - log.stamp_s[0])
        report(
            f"{self.name}.{arm}.executed_median_jerk_m_s3",
            round(median_cartesian_jerk(path, dt), 4),
        )
