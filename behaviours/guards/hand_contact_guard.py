"""``hand_contact_guard`` leaf: fail when a held object slips out of the hand (system C).

Watches the hand's contact force (the ``Gripper`` driver's ``contact_force_n``: normal force on
the fingers and palm from anything that is not the robot) at the tick rate, beside the lift and
the hold. An object that slips out of the hand takes its contact with it, so the guard fails once
the force has stayed below ``min_force_n`` for ``grace_s`` (a short grace rides out the contact
flicker of fingers re-seating under load). Chosen over watching the object's height: the arm
has no sensor that tracks the object during the lift (the eye-to-hand camera is used once, before
the grasp), and a fall is a loss of contact before it is a height error.

Fail closed, as the arm guards (:mod:`behaviours.guards.common`): a reading that is no evidence
of contact (a non-finite or negative force, or a state whose stamp did not advance while the
run's clock did: the hand stopped reporting) fails on that tick, naming the hand, unless
``on_unobservable: ignore``.
"""

from __future__ import annotations

import math
from typing import Literal

from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.control.gripper_leaf import GripperLeaf
from behaviours.registry import register_leaf
from drivers.interfaces import GripperState


class HandContactGuardParams(BaseModel):
    """Parameters of ``hand_contact_guard``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    gripper: str = Field("hand", min_length=1, description="the hand holding the object")
    min_force_n: float = Field(1.0, gt=0, description="contact below this is lost [N]")
    grace_s: float = Field(
        0.1, ge=0, le=2, description="how long the contact may stay below min_force_n [s]"
    )
    on_unobservable: Literal["fail", "ignore"] = Field(
        "fail",
        description="when the hand gives no usable contact reading: fail (the default) or "
        "ignore the reading and keep running",
    )


@register_leaf("hand_contact_guard", HandContactGuardParams, category="guards")
class HandContactGuard(GripperLeaf):
    """RUNNING while the hand holds the object; FAILURE once its contact is lost or unseen."""

    params: HandContactGuardParams

    def __init__(self, name: str, params: HandContactGuardParams) -> None:
        super().__init__(name, params)
        self._low_since_s: float | None = None
        self._min_seen_n = math.inf
        self._last_now_s = math.nan
        self._last_stamp_s = math.nan

    def initialise(self) -> None:
        """Start watching."""
        self._low_since_s = None
        self._min_seen_n = math.inf
        self._last_now_s = self.ctx.events.now_s()
        self._last_stamp_s = math.nan

    def unusable(self, state: GripperState, now: float) -> str | None:
        """Why ``state`` is no contact reading on this tick, or None when it is one."""
        force = state.contact_force_n
        if not math.isfinite(force) or force < 0:
            return f"hand '{self.params.gripper}' reports no usable contact force ({force})"
        stale = not math.isnan(self._last_stamp_s) and not state.stamp_s > self._last_stamp_s
        if stale and now > self._last_now_s:
            return (
                f"hand '{self.params.gripper}' reported no new contact reading since "
                f"t={state.stamp_s:.3f} s"
            )
        return None

    def update(self) -> Status:
        """FAILURE when the contact force stayed below the threshold for the grace time, or the
        hand gives no usable reading."""
        p = self.params
        now = self.ctx.events.now_s()
        state = self.gripper.state()
        unusable = self.unusable(state, now)
        self._last_now_s = now
        self._last_stamp_s = state.stamp_s
        if unusable is not None:
            if p.on_unobservable == "ignore":
                self.feedback_message = f"not observed (on_unobservable: ignore): {unusable}"
                return Status.RUNNING
            return self._fail(now, f"unobservable: {unusable}")
        force = state.contact_force_n
        self._min_seen_n = min(self._min_seen_n, force)
        if force >= p.min_force_n:
            self._low_since_s = None
            self.feedback_later("holding: {:.1f} N", force)
            return Status.RUNNING
        if self._low_since_s is None:
            self._low_since_s = now
        if now - self._low_since_s >= p.grace_s:
            return self._fail(
                now,
                f"contact lost on '{p.gripper}': {force:.2f} N < {p.min_force_n} N "
                f"for {now - self._low_since_s:.2f} s",
            )
        self.feedback_later("contact low: {:.2f} N", force)
        return Status.RUNNING

    def _fail(self, now: float, message: str) -> Status:
        self.feedback_message = message
        self.ctx.metrics.report(f"{self.name}.tripped_s", round(now, 3))
        return Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        """Report the weakest contact seen (the guard commands nothing: the fallback decides)."""
        if self._ctx is not None and self._min_seen_n != math.inf:
            self._ctx.metrics.report(f"{self.name}.min_force_n", round(self._min_seen_n, 3))
