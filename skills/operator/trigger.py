"""Hysteresis trigger with debounce and refractory time: fires once per occurrence of a condition.

A scalar feature (a distance, an extent) enters the condition when it passes ``enter`` and leaves
it when it passes ``exit`` on the other side (hysteresis). The trigger fires after the feature has
stayed inside, without leaving, for ``hold_s`` (debounce), then stays quiet until the feature has
left the condition again (once per occurrence) and ``refractory_s`` has passed since it fired.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from ambidex.errors import SkillError


@dataclass(frozen=True)
class TriggerParams:
    """Thresholds of one trigger.

    Attributes:
        enter: the feature value that starts an occurrence [unit of the feature].
        exit: the value that ends it; on the far side of ``enter`` from the condition.
        hold_s: how long the feature must stay in before the trigger fires [s].
        refractory_s: least time between two firings [s].
        above: True if the condition is "feature above enter" (a large value), False for below.
    """

    enter: float
    exit: float
    hold_s: float
    refractory_s: float
    above: bool

    def __post_init__(self) -> None:
        if self.hold_s < 0 or self.refractory_s < 0:
            raise SkillError(
                f"hold_s and refractory_s must be >= 0, got {self.hold_s}, {self.refractory_s}"
            )
        if (self.above and self.exit > self.enter) or (not self.above and self.exit < self.enter):
            side = "below" if self.above else "above"
            raise SkillError(
                f"exit threshold {self.exit} must lie {side} enter threshold {self.enter}"
            )


class TriggerState(StrEnum):
    """Where a trigger is in an occurrence."""

    IDLE = "idle"
    PENDING = "pending"
    ACTIVE = "active"


class HysteresisTrigger:
    """Turns a sampled scalar feature into once-per-occurrence firings."""

    def __init__(self, params: TriggerParams) -> None:
        self.params = params
        self.state = TriggerState.IDLE
        self._t_enter = 0.0
        self._conf_min = 1.0
        self._t_fired = float("-inf")

    def reset(self) -> None:
        """Forget any occurrence in progress (keeps the refractory clock)."""
        self.state = TriggerState.IDLE

    def _inside(self, value: float) -> bool:
        p = self.params
        return value >= p.enter if p.above else value <= p.enter

    def _outside(self, value: float) -> bool:
        p = self.params
        return value < p.exit if p.above else value > p.exit

    def update(self, stamp_s: float, value: float | None, confidence: float = 1.0) -> float | None:
        """Feed one sample; returns the occurrence's confidence when the trigger fires, else None.

        Args:
            stamp_s: sample time [s], non-decreasing.
            value: the feature, or None when it was not observed (lost tracking): an occurrence
                in progress is dropped, one that already fired stays active.
            confidence: how much the sample is trusted, in [0, 1]; the firing reports the lowest
                confidence seen during the hold.
        """
        p = self.params
        if value is None:
            if self.state == TriggerState.PENDING:
                self.state = TriggerState.IDLE
            return None
        if self.state == TriggerState.ACTIVE:
            if self._outside(value):
                self.state = TriggerState.IDLE
            return None
        if self.state == TriggerState.PENDING:
            if self._outside(value):
                self.state = TriggerState.IDLE
                return None
            self._conf_min = min(self._conf_min, confidence)
        elif self._inside(value) and stamp_s - self._t_fired >= p.refractory_s:
            self.state = TriggerState.PENDING
            self._t_enter = stamp_s
            self._conf_min = confidence
        else:
            return None
        if stamp_s - self._t_enter >= p.hold_s:
            self.state = TriggerState.ACTIVE
            self._t_fired = stamp_s
            return self._conf_min
        return None
