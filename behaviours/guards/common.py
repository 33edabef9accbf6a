"""Base of the servo-rate guards: attach a latch to the arm's controller, report it on a tick.

A guard leaf attaches its latch (:mod:`skills.control.monitor`) to the controller installed on
its arm in ``initialise`` and again whenever another leaf installs a new controller; the
controller shows the latch every servo step, so the condition is caught within one servo period
and the leaf fails on the next tick with the latch's message (value, threshold, servo time).
While no controller with monitors is installed the guard checks what it can at the tick rate.
"""

from __future__ import annotations

from typing import Any

from py_trees.common import Status

from ambidex.errors import BehaviourError
from behaviours.context import LeafContext
from behaviours.control.context_leaf import ContextLeaf
from drivers.interfaces import Arm
from skills.control.monitor import Latch, MonitorList


class GuardLeaf(ContextLeaf):
    """RUNNING while the latch is clear; FAILURE once it tripped."""

    def __init__(self, name: str, params: Any) -> None:
        super().__init__(name, params)
        self._arm: Arm | None = None
        self._monitors: MonitorList | None = None
        self.latch: Latch = self.make_latch()

    def make_latch(self) -> Latch:
        raise NotImplementedError

    def take_drivers(self, ctx: LeafContext) -> None:
        """Take the arm named by ``params.arm``."""
        self._arm = ctx.arm(self.params.arm, self.name)

    @property
    def arm(self) -> Arm:
        if self._arm is None:
            raise BehaviourError(f"{self.name}: ticked before setup()")
        return self._arm

    def _attach(self) -> bool:
        """Attach the latch to the installed controller; False when none takes monitors."""
        monitors = getattr(self.arm.controller, "monitors", None)
        if not isinstance(monitors, MonitorList):
            return False
        if monitors is not self._monitors:
            if self._monitors is not None:
                self._monitors.detach(self.latch)
            monitors.attach(self.latch)
            self._monitors = monitors
        return True

    def initialise(self) -> None:
        """Clear the latch and attach it."""
        self.latch.reset()
        self._monitors = None
        self._attach()

    def check_at_tick(self) -> None:
        """Tick-rate checks where no controller reports (override)."""

    def update(self) -> Status:
        """FAILURE with the trip's message once the condition held on any servo step."""
        if not self._attach():
            self.check_at_tick()
        trip = self.latch.trip
        if trip is not None:
            self.feedback_message = f"{trip.guard} at t={trip.stamp_s:.3f} s: {trip.message}"
            if self._ctx is not None:
                self._ctx.metrics.report(f"{self.name}.tripped_s", trip.stamp_s)
            return Status.FAILURE
        self.feedback_message = "clear"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        """Detach the latch (the guard commands nothing: the tree's fallback decides)."""
        if self._monitors is not None:
            self._monitors.detach(self.latch)
            self._monitors = None
