"""``hybrid_squeeze`` leaf: press every tip on its contact with the hybrid controller (system B).

Each tip's target is its contact (point, z along the inward normal), the contact point pinned
for rho_frc; with ``approach_s`` > 0 the target slides there from the tip's pose on a
minimum-jerk line at the servo rate (a slow touch, so friction does not pin the tip off its
contact as it does after a step of the target); the adaptive stiffness fades along z near the contact and the force PID (f_d,
kp, ki, kd) with the momentum observer as the force sensor sets the squeeze. Succeeds once every
arm's estimated force stayed within ``tolerance_n`` of ``force_n`` for ``settle_s``; on success
the squeeze keeps running, otherwise each arm holds its pose with the force loop off.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import Field

from behaviours.control.common import ArmsLeaf, HybridLeafParams, contact_pose, hybrid_for
from behaviours.control.reach_contacts import track_plan
from behaviours.registry import register_leaf
from skills.control.hybrid import HybridForceImpedance
from skills.control.tracking import PlannedTargets
from skills.planning.human_like import MinimumJerkPlan


class HybridSqueezeParams(HybridLeafParams):
    """Parameters of ``hybrid_squeeze``."""

    tolerance_n: float = Field(1.0, gt=0, description="success band around force_n [N]")
    settle_s: float = Field(0.5, ge=0, description="time every force must stay in the band [s]")
    approach_s: float = Field(
        0.0,
        ge=0,
        le=10,
        description="time the target slides from the tip's pose to the contact (0: a step) [s]",
    )


@register_leaf("hybrid_squeeze", HybridSqueezeParams, category="control")
class HybridSqueeze(ArmsLeaf):
    """Squeeze the box between the tips at ``force_n`` with hybrid force/impedance control."""

    params: HybridSqueezeParams

    def __init__(self, name: str, params: HybridSqueezeParams) -> None:
        super().__init__(name, params, params.contacts_key)
        self._ctls: list[HybridForceImpedance] = []

    def initialise(self) -> None:
        """Target every contact with the force loop on (sliding there over ``approach_s``)."""
        p = self.params
        contacts = self.contacts()
        world = self.ctx.require_world(self.name)
        self._ctls = []
        self._approaches: list[PlannedTargets] = []
        for arm in self._arms:
            ctl = hybrid_for(world, arm, p, self.name)
            T_now = ctl.point_pose(arm.state().q)
            T = contact_pose(contacts[arm.name], T_now, self.name)
            ctl.set_contact(T[:3, 3])
            ctl.set_force(p.force_n, enabled=True)
            if p.approach_s > 0:
                plan = MinimumJerkPlan(T_now, T, p.approach_s)
                ctl.set_target(T_now)
                tracker = track_plan(ctl, plan)
                arm.install(tracker)
                self._approaches.append(tracker)
            else:
                ctl.set_target(T)
                arm.install(ctl)
            self._ctls.append(ctl)
        self.start_clock()
        self._in_band_since: float | None = None

    def _end_approaches(self) -> None:
        """Once the approach plans have ended, run the plain controllers (targets at rest)."""
        if self._approaches and all(tr.finished for tr in self._approaches):
            for arm, ctl in zip(self._arms, self._ctls, strict=True):
                arm.install(ctl)
            self._approaches = []

    def update(self) -> Status:
        """Succeed once every force stayed in the band for ``settle_s``."""
        p = self.params
        self._end_approaches()
        now = self.ctx.events.now_s()
        forces = [c.status.contact_force_n for c in self._ctls]
        for arm, f in zip(self._arms, forces, strict=True):
            self.ctx.metrics.signal(f"{self.name}.{arm.name}.force_n", f)
        fresh = all(c.status.stamp_s > self._start_s for c in self._ctls)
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

    def terminate(self, new_status: Status) -> None:
        """On failure or halt: hold each tip where it is with the force loop off."""
        if new_status is Status.SUCCESS:
            return
        for arm, ctl in zip(self._arms, self._ctls, strict=False):
            ctl.set_force(self.params.force_n, enabled=False)
            ctl.set_target(ctl.point_pose(arm.state().q))
            arm.install(ctl)
        self._approaches = []
