"""``hybrid_squeeze`` leaf: press every tip on its contact with the hybrid controller (system B).

Each tip's target is its contact (point, z along the inward normal), the contact point pinned
for rho_frc; the adaptive stiffness fades along z near the contact and the force PID (f_d, kp,
ki, kd) with the momentum observer as the force sensor sets the squeeze. Succeeds once every
arm's estimated force stayed within ``tolerance_n`` of ``force_n`` for ``settle_s``; on success
the squeeze keeps running, otherwise each arm holds its pose with the force loop off.

With ``approach_s`` > 0 each tip first makes a guarded move (force loop off): minimum jerk to
``touch_distance_m`` short of its contact, then a creep at ``touch_speed_m_s`` along the normal
until the observer's force reaches ``touch_force_n``; there the tip's target and contact point
become where it touched and its force loop starts. Without it (``approach_s`` = 0, a step of
the target onto the contact) the force PID pushes with about f_d + kp f_d before the touch and
hits the box at up to five times f_d; the guarded move touches at the creep speed wherever the
face really is (the estimate is a few millimetres off).
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import Field

from behaviours.control.common import (
    ArmsLeaf,
    HybridLeafParams,
    contact_pose,
    hybrid_for,
)
from behaviours.control.reach_contacts import track_plan
from behaviours.registry import register_leaf
from skills.control.hybrid import HybridForceImpedance
from skills.control.tracking import PlannedTargets
from skills.planning.human_like import GuardedApproachPlan


class HybridSqueezeParams(HybridLeafParams):
    """Parameters of ``hybrid_squeeze``."""

    tolerance_n: float = Field(1.0, gt=0, description="success band around force_n [N]")
    settle_s: float = Field(0.5, ge=0, description="time every force must stay in the band [s]")
    approach_s: float = Field(
        0.0, ge=0, le=10, description="guarded move: time to the creep's start (0: a step) [s]"
    )
    touch_distance_m: float = Field(
        0.015, ge=0, le=0.1, description="guarded move: creep starts this far short [m]"
    )
    touch_speed_m_s: float = Field(
        0.02, gt=0, le=0.2, description="guarded move: creep speed along the normal [m/s]"
    )
    touch_overshoot_m: float = Field(
        0.03, ge=0, le=0.1, description="guarded move: creep ends this far past the contact [m]"
    )
    touch_force_n: float = Field(
        1.5, gt=0, le=20, description="guarded move: a touch is this much force [N]"
    )


@register_leaf("hybrid_squeeze", HybridSqueezeParams, category="control")
class HybridSqueeze(ArmsLeaf):
    """Squeeze the box between the tips at ``force_n`` with hybrid force/impedance control."""

    params: HybridSqueezeParams

    def __init__(self, name: str, params: HybridSqueezeParams) -> None:
        super().__init__(name, params, params.contacts_key)
        self._ctls: list[HybridForceImpedance] = []

    def initialise(self) -> None:
        """Target every contact with the force loop on, or start the guarded moves."""
        p = self.params
        contacts = self.contacts()
        world = self.ctx.require_world(self.name)
        self._ctls = []
        self._approaches: dict[str, tuple[PlannedTargets, np.ndarray]] = {}
        for arm in self._arms:
            ctl = hybrid_for(world, arm, p, self.name)
            T_now = ctl.point_pose(arm.state().q)
            T = contact_pose(contacts[arm.name], T_now, self.name)
            ctl.set_contact(T[:3, 3])
            if p.approach_s > 0:
                ctl.set_force(p.force_n, enabled=False)
                plan = GuardedApproachPlan(
                    T_now,
                    T,
                    p.approach_s,
                    p.touch_distance_m,
                    p.touch_speed_m_s,
                    p.touch_overshoot_m,
                )
                ctl.set_target(T_now)
                tracker = track_plan(ctl, plan)
                arm.install(tracker)
                self._approaches[arm.name] = (tracker, T)
            else:
                ctl.set_force(p.force_n, enabled=True)
                ctl.set_target(T)
                arm.install(ctl)
            self._ctls.append(ctl)
        self.start_clock()
        self._in_band_since: float | None = None

    def _watch_touches(self) -> str | None:
        """Start the force loop of every arm that touched; a message if one never will."""
        p = self.params
        for arm, ctl in zip(self._arms, self._ctls, strict=True):
            if arm.name not in self._approaches:
                continue
            tracker, T_contact = self._approaches[arm.name]
            if ctl.status.contact_force_n >= p.touch_force_n:
                T = T_contact.copy()
                T[:3, 3] = ctl.point_pose(arm.state().q)[:3, 3]
                ctl.set_target(T)
                ctl.set_contact(T[:3, 3])
                ctl.set_force(p.force_n, enabled=True)
                arm.install(ctl)
                del self._approaches[arm.name]
                depth = float((T[:3, 3] - T_contact[:3, 3]) @ T_contact[:3, 2])
                self.ctx.metrics.report(f"{self.name}.{arm.name}.touch_depth_m", round(depth, 5))
            elif tracker.finished:
                return (
                    f"arm '{arm.name}' found no contact {p.touch_overshoot_m * 1000:.0f} mm "
                    f"past the estimated face"
                )
        return None

    def update(self) -> Status:
        """Succeed once every force stayed in the band for ``settle_s``."""
        p = self.params
        missed = self._watch_touches()
        if missed is not None:
            self.feedback_message = missed
            return Status.FAILURE
        now = self.ctx.events.now_s()
        forces = [c.status.contact_force_n for c in self._ctls]
        for arm, f in zip(self._arms, forces, strict=True):
            self.ctx.metrics.signal(f"{self.name}.{arm.name}.force_n", f)
        fresh = not self._approaches and all(c.status.stamp_s > self._start_s for c in self._ctls)
        if fresh and all(abs(f - p.force_n) <= p.tolerance_n for f in forces):
            self._in_band_since = now if self._in_band_since is None else self._in_band_since
            if now - self._in_band_since >= p.settle_s:
                self.feedback_message = f"squeezing at {np.round(forces, 2).tolist()} N"
                return Status.SUCCESS
        else:
            self._in_band_since = None
        if now - self._start_s > p.timeout_s:
            self.feedback_message = f"timeout: forces {np.round(forces, 2).tolist()} N"
            return Status.FAILURE
        self.feedback_message = f"squeezing: {np.round(forces, 1).tolist()} N"
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """On failure or halt: hold each tip where it is with the force loop off (on success,
        and on a reset after the leaf finished, the squeeze keeps running)."""
        if new_status is Status.SUCCESS:
            return
        for arm, ctl in zip(self._arms, self._ctls, strict=False):
            ctl.set_force(self.params.force_n, enabled=False)
            ctl.set_target(ctl.point_pose(arm.state().q))
            arm.install(ctl)
        self._approaches = {}
