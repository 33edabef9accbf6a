"""``hold_squeeze`` leaf: keep regulating the squeeze force while other branches run.

It continues the squeezing session handed over on ``session_in`` (``squeeze_to_force`` writes
it), retargets its force to ``hold_force_n`` and runs until halted; halted, it freezes the set
points. It fails, naming why, when nothing handed a session over, the session has no squeeze, or the
session stopped (failed, replaced, closed).
"""

from __future__ import annotations

import math

from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.session import SetForce
from behaviours.control.common import DlsLeaf
from behaviours.registry import bb_read, register_leaf


class HoldSqueezeParams(BaseModel):
    """Parameters of ``hold_squeeze``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group that squeezes")
    hold_force_n: float = Field(
        10.0, gt=0, le=200, description="force the running squeeze is retargeted to [N]"
    )
    session_in: str = bb_read("/ctl/grasp", "the squeezing session to continue [-]")


@register_leaf("hold_squeeze", HoldSqueezeParams, category="control")
class HoldSqueeze(DlsLeaf):
    """Hold the grasp: the handed-over squeeze regulates ``hold_force_n``; runs until halted."""

    params: HoldSqueezeParams

    def initialise(self) -> None:
        """Continue the handed-over squeeze at ``hold_force_n`` (update fails if there is none)."""
        self._session = None
        self._why = ""
        self.start_clock()
        handle, self._why = self.handed_squeeze()
        if handle is None:
            return
        if self.send(handle, SetForce(self.params.hold_force_n)):
            self._session = handle
        else:
            self._why = self.feedback_message

    def update(self) -> Status:
        """RUNNING while the squeeze runs; FAILURE (with the reason) when there is none."""
        if self._session is None:
            self.feedback_message = f"no squeeze is running on arm '{self.arm.name}': {self._why}"
            return Status.FAILURE
        st, _ = self.stepped_status()
        if st is None:
            return Status.FAILURE  # the session stopped: the feedback names why
        f = math.nan if st.squeeze_force_n is None else st.squeeze_force_n
        self.ctx.metrics.signal(f"{self.name}.force_n", None if math.isnan(f) else f)
        self.feedback_later("holding at {:.2f} N (desired {:.1f} N)", f, self.params.hold_force_n)
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """Freeze the set points where they are (zero squeeze increment)."""
        self.freeze()
