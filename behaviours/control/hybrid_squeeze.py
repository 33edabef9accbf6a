"""``hybrid_squeeze`` leaf: press every tip on its contact with the hybrid controller (system B).

Each tip's target is its contact (point, z along the inward normal), the contact point pinned
for rho_frc; the adaptive stiffness fades along z near the contact and the force PID (f_d,
kp, ki, kd) with the momentum observer as the force sensor sets the squeeze. Succeeds once every
arm's estimated force stayed within ``tolerance_n`` of ``force_n`` for ``settle_s``; on success
the squeeze keeps running, otherwise each arm holds its pose with the force loop off.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import Field

from behaviours.control.common import ArmsLeaf, HybridLeafParams, contact_pose, hybrid_for
from behaviours.registry import register_leaf
from skills.control.hybrid import HybridForceImpedance


class HybridSqueezeParams(HybridLeafParams):
    """Parameters of ``hybrid_squeeze``."""

    tolerance_n: float = Field(1.0, gt=0, description="success band around force_n [N]")
    settle_s: float = Field(0.5, ge=0, description="time every force must stay in the band [s]")


@register_leaf("hybrid_squeeze", HybridSqueezeParams, category="control")
class HybridSqueeze(ArmsLeaf):
    """Squeeze the box between the tips at ``force_n`` with hybrid force/impedance control."""

    params: HybridSqueezeParams

    def __init__(self, name: str, params: HybridSqueezeParams) -> None:
        super().__init__(name, params, params.contacts_key)
        self._ctls: list[HybridForceImpedance] = []

    def initialise(self) -> None:
        """Target every contact with the force loop on."""
        p = self.params
        contacts = self.contacts()
        world = self.ctx.require_world(self.name)
        self._ctls = []
        for arm in self._arms:
            ctl = hybrid_for(world, arm, p, self.name)
            T = contact_pose(contacts[arm.name], ctl.point_pose(arm.state().q), self.name)
            ctl.set_target(T)
            ctl.set_contact(T[:3, 3])
            ctl.set_force(p.force_n, enabled=True)
            arm.install(ctl)
            self._ctls.append(ctl)
        self.start_clock()
        self._in_band_since: float | None = None

    def update(self) -> Status:
        """Succeed once every force stayed in the band for ``settle_s``."""
        p = self.params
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
