"""``squeeze_to_force`` leaf: close both palms on the box until the squeeze force settles.

The generalized damper (Kruse et al., eq. 6) integrates the force error of both wrist F/T sensors,
projected on the line between them, into the grippers' set points: beta_in = 1 pushing in,
beta_out = 0.3 backing away, a dead zone around the desired force. The leaf succeeds once the
force has stayed within ``tolerance_n`` of ``force_n`` for ``settle_s``; on success the
squeeze keeps regulating (the grasp is held), otherwise the set points freeze where they are.
"""

from __future__ import annotations

import math

from py_trees.common import Status
from pydantic import Field

from ambidex.errors import BehaviourError
from behaviours.control.common import (
    ArmLeaf,
    DlsLeafParams,
    frames_by_role,
    installed_dls,
    make_dls,
)
from behaviours.registry import register_leaf
from skills.control.dls import TaskSpaceDls
from skills.control.squeeze import GeneralizedDamperSqueeze, SqueezeParams


class SqueezeLeafParams(DlsLeafParams):
    """Generalized-damper squeeze parameters (shared by the squeeze leaves)."""

    force_n: float = Field(10.0, gt=0, le=200, description="desired squeeze force f_d [N]")
    squeeze_gain_m_per_n_s: float = Field(
        3e-5, gt=0, le=1e-2, description="K_f: set-point rate per newton of error [m/(N s)]"
    )
    beta_in: float = Field(1.0, gt=0, le=10, description="gain factor pushing in [1]")
    beta_out: float = Field(0.3, gt=0, le=10, description="gain factor backing away [1]")
    dead_zone_n: float = Field(0.3, ge=0, le=20, description="force-error dead zone [N]")
    max_squeeze_travel_m: float = Field(
        0.08, gt=0, le=0.5, description="bound on the set points' travel along the line [m]"
    )

    def squeeze_params(self) -> SqueezeParams:
        return SqueezeParams(
            force_n=self.force_n,
            gain_m_per_n_s=self.squeeze_gain_m_per_n_s,
            beta_in=self.beta_in,
            beta_out=self.beta_out,
            dead_zone_n=self.dead_zone_n,
            max_offset_m=self.max_squeeze_travel_m,
        )


class SqueezeToForceParams(SqueezeLeafParams):
    """Parameters of ``squeeze_to_force``."""

    tolerance_n: float = Field(1.0, gt=0, description="success band around force_n [N]")
    settle_s: float = Field(0.5, ge=0, description="time the force must stay in the band [s]")


def squeezing_dls(leaf: ArmLeaf, params: SqueezeLeafParams) -> TaskSpaceDls:
    """The installed squeezing DLS, or a new one starting at the current set points."""
    current = installed_dls(leaf.arm)
    if current is not None and current.squeeze is not None:
        return current
    squeeze = GeneralizedDamperSqueeze(params.squeeze_params())
    ctl = make_dls(leaf.world, leaf.arm, params, leaf.name, squeeze=squeeze)
    if current is not None and current.targets():
        ctl.set_targets(current.setpoint_poses())
    else:
        grippers = frames_by_role(leaf.arm, "gripper", leaf.name)
        ctl.set_targets([leaf.arm.frame_pose(f) for f in grippers])
    return ctl


@register_leaf("squeeze_to_force", SqueezeToForceParams, category="control")
class SqueezeToForce(ArmLeaf):
    """Squeeze the box between both palms until the force settles at ``force_n``."""

    params: SqueezeToForceParams

    def initialise(self) -> None:
        """Install (or retarget) the squeezing DLS at the current set points."""
        self._ctl = squeezing_dls(self, self.params)
        squeeze = self._ctl.squeeze
        if squeeze is None:
            raise BehaviourError(f"{self.name}: the DLS on '{self.arm.name}' has no squeeze")
        squeeze.set_force(self.params.force_n)
        self.install(self._ctl)
        self._in_band_since: float | None = None
        self.start_clock()

    def update(self) -> Status:
        """Succeed once the force stayed in the band for ``settle_s``."""
        p = self.params
        st = self._ctl.status
        f = st.squeeze_force_n
        now = self.ctx.events.now_s()
        self.ctx.metrics.signal(f"{self.name}.force_n", None if math.isnan(f) else f)
        if not st.stamp_s > self._start_s:  # no servo step of this squeeze yet
            return Status.RUNNING
        if st.missing_sensors:
            self.feedback_message = f"no reading from F/T sensors {list(st.missing_sensors)}"
            return Status.FAILURE
        if not math.isnan(f) and abs(f - p.force_n) <= p.tolerance_n:
            if self._in_band_since is None:
                self._in_band_since = now
            if now - self._in_band_since >= p.settle_s:
                self.feedback_message = f"squeezing at {f:.2f} N (desired {p.force_n:.1f} N)"
                self.ctx.metrics.report(f"{self.name}.force_n", f)
                return Status.SUCCESS
        else:
            self._in_band_since = None
        if self.elapsed_s() > p.timeout_s:
            self.feedback_message = (
                f"timeout after {p.timeout_s:.1f} s: force {f:.2f} N, desired {p.force_n:.1f} N, "
                f"set points moved {st.squeeze_offset_m * 1000:.1f} mm"
            )
            return Status.FAILURE
        self.feedback_message = f"squeezing: {f:.2f} N of {p.force_n:.1f} N"
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """On success keep regulating; otherwise freeze the set points (zero squeeze increment)."""
        if hasattr(self, "_ctl") and new_status is not Status.SUCCESS:
            self._ctl.hold_setpoints()
