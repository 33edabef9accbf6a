"""Base of the servo-rate guards: attach a monitor to the arm, fail on its trip, fail closed.

A guard leaf attaches a :data:`~ambidex.session.MonitorSpec` to its arm
(``arm.attach_monitor(spec)``) in ``initialise``; the servo manager evaluates it on every servo
step on whatever sessions drive the arm's joints and latches the first trip, so the condition is
caught within one servo period and the leaf fails on the next tick with the trip's message
(value, threshold, servo time). ``terminate`` detaches it. The guard commands nothing: the
tree's fallback decides what to do (see docs/architecture.md, "failure policy").

Fail closed, never "clear" without evidence:

- ``setup`` attaches and detaches the monitor once: an arm that can never observe the signal
  (the manager refuses the spec) is a wiring error and raises (exit 2).
- A refusal at ``initialise`` (the arm cannot take it now) fails on the first tick, naming why.
- An ``unobservable`` trip (the sessions driving the arm do not report the signal, or its sensor
  dropped out) fails like any trip, naming what cannot be seen.
- "clear" needs an evaluation newer than the one of the previous tick: a monitor that nothing
  evaluates (no servo step since the last tick while the clock moved on) fails. Its first
  evaluation is given ``FIRST_EVALUATION_WITHIN_S`` after the attach: a real-time remote world
  reports it a servo period and a message later, which can be after the next tick.

``on_unobservable: ignore`` opts out of the last two, explicitly: the guard then stays RUNNING
with the feedback "not observed".
"""

from __future__ import annotations

import math
from typing import Literal

from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError, SessionError
from ambidex.session import DEFAULT_DEADMAN_S, MonitorHandle, MonitorReport, MonitorSpec
from behaviours.context import LeafContext
from behaviours.control.context_leaf import ContextLeaf
from drivers.interfaces import Arm

FIRST_EVALUATION_WITHIN_S = DEFAULT_DEADMAN_S
"""How long after the attach [s, run clock] a monitor's first evaluation may take to be seen
before the guard is blind: the dead-man period, the time a world gives a silent executive
before it holds the arms. In lock-step the first tick after the attach always sees it (the
world ran the tick's servo periods); over zenoh in real time a stalled servo period (10-14 ms
seen) and the reply's round trip can put it after the next 10 ms tick."""


class GuardParams(BaseModel):
    """Parameters every arm guard has."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group to watch")
    on_unobservable: Literal["fail", "ignore"] = Field(
        "fail",
        description="when the signal cannot be seen (no session reports it, a sensor dropped "
        "out, nothing evaluates the monitor): fail (the default) or ignore and keep running",
    )


class GuardLeaf(ContextLeaf):
    """RUNNING while the monitor is observed and clear; FAILURE on a trip or when blind."""

    params: GuardParams

    def __init__(self, name: str, params: GuardParams) -> None:
        super().__init__(name, params)
        self._arm: Arm | None = None
        self._monitor: MonitorHandle | None = None
        self._refused: str | None = None
        self._attached_s = math.nan
        self._last_now_s = math.nan
        self._last_eval_s = math.nan
        self._spec: MonitorSpec | None = None
        self.last_report: MonitorReport | None = None

    def monitor_spec(self) -> MonitorSpec:
        """The monitor this guard attaches (override)."""
        raise NotImplementedError

    @property
    def arm(self) -> Arm:
        if self._arm is None:
            raise BehaviourError(f"{self.name}: ticked before setup()", node=self.name)
        return self._arm

    def take_drivers(self, ctx: LeafContext) -> None:
        """Take the arm and check that it can evaluate the monitor at all.

        Raises:
            BehaviourError: the arm can never observe the signal (a configuration error).
        """
        self._arm = ctx.arm(self.params.arm, self.name)
        try:
            probe = self._arm.attach_monitor(self.monitor_spec())
        except SessionError as e:
            raise BehaviourError(
                f"{self.name}: arm '{self._arm.name}' cannot evaluate this guard: {e.reason}",
                node=self.name,
                arm=self._arm.name,
            ) from e
        probe.detach()

    def initialise(self) -> None:
        """Attach the monitor (a refusal now fails the first tick)."""
        self._refused = None
        self._monitor = None
        self._attached_s = self._last_now_s = self.ctx.events.now_s()
        self._last_eval_s = math.nan
        self.last_report = None
        self._spec = self.monitor_spec()
        try:
            self._monitor = self.arm.attach_monitor(self._spec)
        except SessionError as e:
            self._refused = e.reason

    def check_at_tick(self) -> str | None:
        """A tick-rate check of the leaf's own (override): the failure message, or None."""
        return None

    def update(self) -> Status:
        """FAILURE on a trip, a refusal or an unevaluated monitor; RUNNING while clear."""
        now = self.ctx.events.now_s()
        if self._monitor is None:
            return self._fail(now, f"arm '{self.arm.name}' refused the monitor: {self._refused}")
        report = self.last_report = self._monitor.report()
        if report.trip is not None:
            trip = report.trip
            return self._fail(
                trip.stamp_s, f"{trip.monitor} at t={trip.stamp_s:.3f} s: {trip.message}"
            )
        own = self.check_at_tick()
        if own is not None:
            return self._fail(now, own)
        stamp_s = report.stamp_s
        # a newer evaluation than the last one seen is evidence (False while either is NaN)
        blind = None if stamp_s > self._last_eval_s else self._blind(report, now)
        self._last_now_s = now
        if not math.isnan(stamp_s):
            self._last_eval_s = stamp_s
        if blind is None:
            if math.isnan(stamp_s):
                self.feedback_message = "waiting for the first servo step"
            else:
                self.feedback_later("clear (evaluated at t={:.3f} s)", stamp_s)
            return Status.RUNNING
        if self.params.on_unobservable == "ignore":
            self.feedback_message = f"not observed (on_unobservable: ignore): {blind}"
            return Status.RUNNING
        return self._fail(now, f"unobservable: {blind}")

    def _blind(self, report: MonitorReport, now: float) -> str | None:
        """Why the report is no evidence of "clear" on this tick, or None when it is."""
        moved = now > self._last_now_s
        if math.isnan(report.stamp_s):
            if not moved or now - self._attached_s <= FIRST_EVALUATION_WITHIN_S:
                return None  # attached just now: its first evaluation may not have arrived
            kind = self._spec.kind if self._spec is not None else "guard"
            return (
                f"the {kind} monitor on arm '{self.arm.name}' was not evaluated on any servo "
                f"step since it was attached at t={self._attached_s:.3f} s"
            )
        fresh = math.isnan(self._last_eval_s) or report.stamp_s > self._last_eval_s
        if moved and not fresh:
            kind = self._spec.kind if self._spec is not None else "guard"
            return (
                f"the {kind} monitor on arm '{self.arm.name}' was not evaluated since "
                f"t={report.stamp_s:.3f} s"
            )
        return None

    def _fail(self, stamp_s: float, message: str) -> Status:
        self.feedback_message = message
        self.ctx.metrics.report(f"{self.name}.tripped_s", round(stamp_s, 4))
        return Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        """Detach the monitor (the guard commands nothing: the tree's fallback decides)."""
        if self._monitor is not None:
            self._monitor.detach()
            self._monitor = None
