"""Operator correction of the hand along its approach axis (system C).

Each weak flexion (+1, toward the object) or weak extension (-1, away) moves the hand by one step
along its approach axis; the step starts at 5 cm and is halved every time the direction reverses,
so the operator converges on the right depth as in a bisection. Strong flexion ends the
correction (final approach and grasp), handled by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ambidex.errors import SkillError


@dataclass(frozen=True)
class CorrectionParams:
    """Step sizes and limits.

    Attributes:
        initial_step_m: first step [m]. 0.05 m as in the paper.
        min_step_m: steps are never halved below this [m]. 0.005 m: about the hand's
            positioning repeatability; finer steps would not be seen by the operator.
        min_offset_m: furthest retreat from the start pose along the axis [m]. -0.10 m.
        max_offset_m: furthest advance [m]. 0.10 m: the pre-grasp stands 10 cm off the object.
    """

    initial_step_m: float = 0.05
    min_step_m: float = 0.005
    min_offset_m: float = -0.10
    max_offset_m: float = 0.10

    def __post_init__(self) -> None:
        if not 0 < self.min_step_m <= self.initial_step_m:
            raise SkillError(
                f"need 0 < min_step_m <= initial_step_m, got "
                f"{self.min_step_m}, {self.initial_step_m}"
            )
        if not self.min_offset_m <= 0.0 <= self.max_offset_m:
            raise SkillError(
                f"need min_offset_m <= 0 <= max_offset_m, got "
                f"{self.min_offset_m}, {self.max_offset_m}"
            )


@dataclass(frozen=True)
class CorrectionStep:
    """The result of one correction.

    Attributes:
        direction: +1 toward the object, -1 away.
        step_m: the step size used [m].
        offset_m: total offset from the start pose along the approach axis after it [m].
        reversed: this step reversed the previous direction (and so was halved).
        saturated: the offset hit a limit and was clipped.
    """

    direction: int
    step_m: float
    offset_m: float
    reversed: bool
    saturated: bool


class ApproachCorrection:
    """State of the step-halving correction."""

    def __init__(self, params: CorrectionParams | None = None) -> None:
        self.params = params or CorrectionParams()
        self.reset()

    def reset(self) -> None:
        """Back to the start pose with the initial step."""
        self.offset_m = 0.0
        self.step_m = self.params.initial_step_m
        self._direction = 0

    def apply(self, direction: int) -> CorrectionStep:
        """Move one step; ``direction`` is +1 (flexion, advance) or -1 (extension, retreat)."""
        if direction not in (-1, 1):
            raise SkillError(f"correction direction must be +1 or -1, got {direction}")
        p = self.params
        reversed_ = self._direction != 0 and direction != self._direction
        if reversed_:
            self.step_m = max(p.min_step_m, 0.5 * self.step_m)
        self._direction = direction
        target = self.offset_m + direction * self.step_m
        self.offset_m = min(p.max_offset_m, max(p.min_offset_m, target))
        return CorrectionStep(
            direction, self.step_m, self.offset_m, reversed_, self.offset_m != target
        )


def offset_along_axis(T_world_hand: np.ndarray, axis: int, offset_m: float) -> np.ndarray:
    """``T_world_hand`` moved ``offset_m`` [m] along its own axis ``axis`` (0 x, 1 y, 2 z).

    Returns a read-only copy; the orientation is unchanged.
    """
    if axis not in (0, 1, 2):
        raise SkillError(f"axis must be 0, 1 or 2 (x, y, z), got {axis}")
    T = np.array(T_world_hand, dtype=float)
    T[:3, 3] += offset_m * T[:3, axis]
    T.setflags(write=False)
    return T
