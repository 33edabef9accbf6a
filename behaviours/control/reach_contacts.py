"""``reach_contacts`` leaf: human-like reach of each torque arm to its pre-contact pose (system B).

For every arm the contact (point, inward normal) comes from the blackboard (default
``/box/contacts``, written by the point-cloud leaf); the pre-contact pose is ``standoff_m`` back
along the normal with the tip's z along it. The leaf opens one ``hybrid`` session per arm
(force loop off: pure impedance) with ``hybrid`` (the skill's parameters, also those of the
squeeze that takes the sessions over), plans the fPCA human-like reach (eq. 11) from the tip's
point of interest and sends it sampled (``FollowPlan``), which the session plays back at the
servo rate with the plan's velocity (so the damping acts on the velocity error). On success the
sessions stay at the pre-contact poses and go to ``session_out``.

Task metrics: per arm the planned path's peak speed and median jerk, and on termination the RMS
distance of the tip from its moving target (the sessions' snapshots at every tick) and the
executed path's median jerk over the plan's duration. Both jerks [m/s^3] are third differences
on one sampling, ``JERK_RATE_HZ`` (the plan evaluated at 1 ms and the tick-rate snapshots are
both resampled to it, ``skills.metrics.median_jerk_resampled``), so they compare.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.session import FollowPlan, Freeze, SetForce
from behaviours.control.arms_leaf import ArmsLeaf, contact_pose
from behaviours.control.common import distance_m
from behaviours.registry import bb_read, bb_write, register_leaf
from skills.control.hybrid import HybridParams
from skills.metrics import median_jerk_resampled, rms
from skills.planning.human_like import HumanLikePlan, HumanLikePlanner
from skills.planning.sampled_plan import sample_plans

METRIC_DT_S = 1e-3
"""Sample period the planned path is evaluated at for its metrics [s]."""

JERK_RATE_HZ = 100.0
"""The one sampling both the planned and the executed path's jerk are computed on [Hz] (the
default tick rate, the executed path's own)."""


class ReachContactsParams(BaseModel):
    """Parameters of ``reach_contacts``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arms: tuple[str, ...] = Field(
        default=("left", "right"), min_length=1, description="torque arms"
    )
    contacts_key: str = bb_read(
        "/box/contacts", "contact per arm: {arm: record with point_world, normal_world} [m]"
    )
    hybrid: HybridParams = Field(
        default=HybridParams(),
        description="hybrid force/impedance of the sessions this leaf opens (f_d included)",
    )
    standoff_m: float = Field(default=0.08, ge=0, le=0.5, description="pre-contact distance [m]")
    duration_s: float = Field(default=2.5, gt=0, le=20, description="duration of the reach [s]")
    tolerance_m: float = Field(default=0.005, gt=0, description="arrival radius of each tip [m]")
    timeout_s: float = Field(
        default=20.0, gt=0, description="fail when not done after this long [s]"
    )
    session_out: str = bb_write(
        "", "where the sessions go on success: {arm: hybrid session} ('' = stay, not handed on)"
    )


@register_leaf("reach_contacts", ReachContactsParams, category="control")
class ReachContacts(ArmsLeaf):
    """Reach every arm's pre-contact pose along a human-like (fPCA) path."""

    params: ReachContactsParams

    def __init__(self, name: str, params: ReachContactsParams) -> None:
        super().__init__(name, params, params.contacts_key, session_out=params.session_out)
        self._goals: dict[str, np.ndarray] = {}
        self._track: dict[str, list[tuple[float, float, np.ndarray]]] = {}
        self._duration_s = 0.0

    def initialise(self) -> None:
        """Open every arm's session, plan its reach and send the plan."""
        p = self.params
        self._problem = None
        self._handles = {}
        self._goals = {}
        self._track = {a.name: [] for a in self._arms}
        self.start_clock()
        contacts = self.contacts()
        handles = self.open_hybrid(p.hybrid) if contacts is not None else None
        if contacts is None or handles is None:
            return
        self._handles = handles
        planner = HumanLikePlanner()
        for arm in self._arms:
            T0 = arm.frame_pose(arm.frames["tip"])
            T0[:3, 3] += T0[:3, :3] @ np.array(p.hybrid.tip_offset_m)
            T_pre = contact_pose(contacts[arm.name], T0)
            if T_pre is None:
                self._problem = f"contact of '{arm.name}' has no point_world / normal_world"
                return
            T_pre[:3, 3] -= p.standoff_m * T_pre[:3, 2]
            plan = planner.plan(T0, T_pre, p.duration_s)
            self._report_plan(arm.name, plan)
            samples = sample_plans([plan])
            if not self.command(
                arm.name,
                SetForce(p.hybrid.force_n, enabled=False),
                FollowPlan(samples.stamps_s, samples.poses, samples.velocities_m_s),
            ):
                return
            self._goals[arm.name] = T_pre

    def _report_plan(self, arm: str, plan: HumanLikePlan) -> None:
        """Median jerk (resampled at ``JERK_RATE_HZ``) and peak speed of the planned path."""
        t = np.arange(0.0, plan.duration_s + 0.5 * METRIC_DT_S, METRIC_DT_S)
        path = plan.axis_values(t, 0).T
        speed = np.linalg.norm(plan.axis_values(t, 1), axis=0)
        report = self.ctx.metrics.report
        self._duration_s = plan.duration_s
        jerk = median_jerk_resampled(t, path, JERK_RATE_HZ)
        report(f"{self.name}.{arm}.planned_median_jerk_m_s3", round(jerk, 4))
        report(f"{self.name}.{arm}.planned_peak_speed_m_s", round(float(speed.max()), 4))

    def update(self) -> Status:
        """Succeed when the plans have ended and every tip is within tolerance."""
        statuses = self.statuses()
        problem = self.problem(statuses)
        if problem is not None:
            self.feedback_message = problem
            return Status.FAILURE
        if not all(s.stepped for s in statuses.values()):
            self.feedback_message = "reaching (waiting for the first servo step)"
            return Status.RUNNING
        errors = []
        for arm, s in statuses.items():
            x = s.frame_poses[0][:3, 3]
            errors.append(distance_m(x, self._goals[arm][:3, 3]))
            self._track[arm].append((s.stamp_s, s.position_error_m[0], x))
        done = all(s.finished for s in statuses.values())
        if done and max(errors) <= self.params.tolerance_m:
            self.feedback_message = f"at pre-contact ({max(errors) * 1000:.1f} mm)"
            return Status.SUCCESS
        if self.elapsed_s() > self.params.timeout_s:
            self.feedback_message = f"timeout: tips {max(errors) * 1000:.1f} mm away"
            return Status.FAILURE
        self.feedback_later("reaching ({:.0f} mm to go)", max(errors) * 1000)
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """On success the sessions rest at the plans' ends and go to ``session_out``; failed or
        halted, each arm freezes where it is. Report how the tips tracked the plans."""
        if new_status is Status.SUCCESS:
            self.hand_over()
        else:
            self.command_safe_state(Freeze())
        for arm, track in self._track.items():
            self._report_tracking(arm, track)
        self._track = {}

    def _report_tracking(self, arm: str, track: list[tuple[float, float, np.ndarray]]) -> None:
        """RMS distance from the moving target and median jerk of the executed tip path."""
        if len(track) < 4:
            return
        report = self.ctx.metrics.report
        report(
            f"{self.name}.{arm}.tracking_rmse_m", round(rms(np.array([e for _, e, _ in track])), 5)
        )
        stamps, first = np.unique([t for t, _, _ in track], return_index=True)  # one per step
        during = stamps <= stamps[0] + self._duration_s + 1e-9  # the plan's span, as planned
        if during.sum() < 4:
            return
        path = np.array([x for _, _, x in track])[first][during]
        report(
            f"{self.name}.{arm}.executed_median_jerk_m_s3",
            round(median_jerk_resampled(stamps[during], path, JERK_RATE_HZ), 4),
        )
