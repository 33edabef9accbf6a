"""``squeeze_to_force`` leaf: close both palms on the box until the squeeze force settles.

The generalized damper (Kruse et al., eq. 6) integrates the force error of both wrist F/T sensors,
projected on the line between them, into the grippers' set points: beta_in = 1 pushing in,
beta_out = 0.3 backing away, a dead zone around the desired force. The leaf opens a ``dls``
session with the squeeze, starting where the session on ``session_in`` (the approach) put the
palms, or where they are; a session on ``session_in`` that squeezes already is continued (its
force retargeted). It succeeds once the force has stayed within ``tolerance_n`` of the desired
force for ``settle_s``; on success the squeeze keeps regulating and the session is handed on
under ``session_out`` (the grasp), otherwise the set points freeze where they are.
"""

from __future__ import annotations

import math

from py_trees.common import Status
from pydantic import Field

from ambidex.session import SetForce, SetTargets
from behaviours.control.common import DlsLeaf, DlsLeafParams, frames_by_role, has_squeeze
from behaviours.registry import bb_read, bb_write, register_leaf
from skills.control.squeeze import SqueezeParams


class SqueezeToForceParams(DlsLeafParams):
    """Parameters of ``squeeze_to_force``."""

    squeeze: SqueezeParams = Field(
        default_factory=SqueezeParams, description="the generalized-damper squeeze (eq. 6)"
    )
    tolerance_n: float = Field(1.0, gt=0, description="success band around the force [N]")
    settle_s: float = Field(0.5, ge=0, description="time the force must stay in the band [s]")
    session_in: str = bb_read(
        "", "a running session to start from (its set points; continued if it squeezes) [-]"
    )
    session_out: str = bb_write("/ctl/grasp", "hand the squeezing session on under this key [-]")


@register_leaf("squeeze_to_force", SqueezeToForceParams, category="control")
class SqueezeToForce(DlsLeaf):
    """Squeeze the box between both palms until the force settles at the desired force."""

    params: SqueezeToForceParams

    def initialise(self) -> None:
        """Open the squeezing session at the current set points (or continue one)."""
        p = self.params
        self._in_band_since: float | None = None
        self._session = None
        self.start_clock()
        previous, _ = self.live_handed_session()
        if previous is not None and has_squeeze(previous.status()):
            self.adopt(previous)
            self.send(previous, SetForce(p.squeeze.force_n))
            return
        starts = () if previous is None else previous.status().frame_poses
        if not starts:  # no session to start from: where the palms are
            grippers = frames_by_role(self.arm, "gripper", self.name)
            starts = tuple(self.arm.frame_pose(f) for f in grippers)
        handle = self.open_dls(p.session_params(squeeze=p.squeeze))
        if handle is not None and not self.send(handle, SetTargets(tuple(starts))):
            self._session = None

    def update(self) -> Status:
        """Succeed once the force stayed in the band for ``settle_s``."""
        p = self.params
        if self._session is None:
            return Status.FAILURE  # refused: the feedback says why
        st, early = self.stepped_status()
        f = math.nan if st is None or st.squeeze_force_n is None else st.squeeze_force_n
        self.ctx.metrics.signal(f"{self.name}.force_n", None if math.isnan(f) else f)
        if st is None or early is not None:
            return early or Status.FAILURE
        if st.missing_sensors:
            self.feedback_message = f"no reading from F/T sensors {list(st.missing_sensors)}"
            return Status.FAILURE
        now = self.ctx.events.now_s()
        force_n = st.detail.get("squeeze_force_target_n", p.squeeze.force_n)
        if not math.isnan(f) and abs(f - force_n) <= p.tolerance_n:
            if self._in_band_since is None:
                self._in_band_since = now
            if now - self._in_band_since >= p.settle_s:
                self.feedback_message = f"squeezing at {f:.2f} N (desired {force_n:.1f} N)"
                self.ctx.metrics.report(f"{self.name}.force_n", f)
                return Status.SUCCESS
        else:
            self._in_band_since = None
        if self.elapsed_s() > p.timeout_s:
            self.feedback_message = (
                f"timeout after {p.timeout_s:.1f} s: force {f:.2f} N, desired {force_n:.1f} N, "
                f"set points moved {st.squeeze_offset_m * 1000:.1f} mm"
            )
            return Status.FAILURE
        self.feedback_later("squeezing: {:.2f} N of {:.1f} N", f, force_n)
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """On success keep regulating; otherwise freeze the set points (zero squeeze increment)."""
        if new_status is not Status.SUCCESS:
            self.freeze()
