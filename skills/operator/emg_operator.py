"""A simulated operator of system C: watches the hand and the object, corrects the grasp depth.

The person of the paper's protocol looks at the robot hand in front of the object and, with wrist
EMG, steps the hand along its approach (weak flexion: in, weak extension: out) until it stands at
the right depth, then grasps (strong flexion). This model decides those contractions from what it
sees; it never touches the decoder: its contractions become activation levels that the EMG
synthesizer renders and the tree's own decoder classifies.

What it sees: the hand-object depth offset (``skills.operator.hand_object_offset``) and where the
hand is, each observation ``reaction_s`` old (a person acts on what they saw a reaction time ago),
the depth with Gaussian noise drawn once per look (visual depth acuity). How it acts:

1. **Wait** until the hand has been still for ``settle_s`` (it does not judge a hand still
   moving) and, before the first contraction, is near the object (``engage_depth_m``,
   ``engage_lateral_m``). Once engaged the operator keeps on even if the object was pushed
   aside: it corrects the depth it can and grasps.
2. **Look**: seen depth = true depth (``reaction_s`` ago) + N(0, ``depth_noise_std_m``).
   Correcting: a weak flexion if short, a weak extension if past, but only while the next step
   brings the hand closer: the operator knows the protocol (``skills.operator.emg_correction``:
   5 cm steps halved at each reversal) and follows its step size, so a seen depth within
   ``tolerance_m`` or within half the next step (a step would overshoot by more than it
   gains), or ``max_corrections`` made, or ``max_unanswered`` commands in a row that the hand
   did not answer (the correction is at its limit or the arm is stuck: a person stops asking
   for what does not come), is a grasp. Not correcting (the "without EMG correction"
   condition): first ``blind_flexions`` weak flexions that the hand answered (the tree's
   standoff, made without looking at the depth; a lost one is made again), then grasp.
3. **Contract** for ``weak_s`` / ``strong_s`` at the class's level times a strength drawn around
   1 (a person never contracts exactly as at calibration).
4. **Watch the response**: wait until the hand has moved ``moved_m`` from where it was when the
   contraction ended and is still again, or, if it has not moved ``response_timeout_s`` after
   the contraction, take the command as lost and look again (the same rule then repeats or
   changes it). After the grasp contraction the model is done.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from ambidex.errors import SkillError
from skills.operator.emg_classes import ADJUST_DIRECTION, EmgClass
from skills.operator.emg_correction import ApproachCorrection, CorrectionParams
from skills.operator.hand_object_offset import HandObjectOffset


@dataclass(frozen=True)
class OperatorParams:
    """How the simulated operator sees and acts.

    Attributes:
        depth_noise_std_m: std of the seen depth per look [m]. 3 mm: human stereo acuity is
            about 20-40 arcsec, which at 1 m viewing distance and a 63 mm interpupillary
            distance is a depth threshold of z^2 * eta / IPD = 1.5-3 mm; judging a robot hand
            against a can it partly hides is coarser than two lines, so the upper end.
        reaction_time_s: range of the reaction time, drawn once per trial (uniform) [s].
            0.2-0.3 s: visual choice reaction times of attentive adults.
        tolerance_m: the seen depth within which the operator grasps [m]. 5 mm: the
            correction's smallest step (``CorrectionParams.min_step_m``); finer placement
            cannot be asked of it.
        engage_depth_m: the operator starts only with the hand closer than this along its
            approach [m]. 0.08 m: the approach stops 5 cm short of the grasp, the pre-grasp
            10 cm (the operator waits for the robot's approach to end).
        engage_lateral_m: ... and closer than this across the object's axis [m]. 0.03 m.
        still_m: the hand is still when its positions over ``settle_s`` span less than this
            [m]. 2 mm (below 4 mm/s).
        moved_m: the hand answered a command once it is this far from where it was when the
            contraction ended [m]. 3 mm: under the smallest correction step (5 mm), over the
            creep at the end of the approach.
        settle_s: how long the hand must be still before a look [s]. 0.5 s.
        weak_s: length of a weak contraction [s]. 1.0 s (a deliberate wrist flexion).
        strong_s: length of the grasp contraction [s]. 1.0 s.
        strength_std: relative std of a contraction's level around the class's calibrated
            level; drawn per contraction, clipped to 0.5-1.5. 0.1.
        response_timeout_s: without hand motion this long after a contraction ends, the
            command is taken as lost [s]. 2.5 s: the decoder issues a weak command ~0.3 s after
            the release and the arm starts within a tick.
        max_corrections: weak contractions after which the operator grasps anyway. 8.
        max_unanswered: weak commands in a row the hand did not answer after which the
            operator grasps where the hand is. 2: one lost command is made again (a decoder
            miss), a second says the hand cannot go on (the correction's offset limit, or an
            arm blocked by the object).
        correct: whether the operator corrects the depth (False: the no-correction condition).
        blind_flexions: without correction, weak flexions made first without judging the depth
            (the tree's approach stops ``approach_m`` short of the vision's grasp pose; one 5 cm
            step makes it up). 1.
        steps: the tree's correction steps (``emg_adjust``'s), which the operator follows.
    """

    depth_noise_std_m: float = 0.003
    reaction_time_s: tuple[float, float] = (0.2, 0.3)
    tolerance_m: float = 0.005
    engage_depth_m: float = 0.08
    engage_lateral_m: float = 0.03
    still_m: float = 0.002
    moved_m: float = 0.003
    settle_s: float = 0.5
    weak_s: float = 1.0
    strong_s: float = 1.0
    strength_std: float = 0.1
    response_timeout_s: float = 2.5
    max_corrections: int = 8
    max_unanswered: int = 2
    correct: bool = True
    blind_flexions: int = 1
    steps: CorrectionParams = field(default_factory=CorrectionParams)

    def __post_init__(self) -> None:
        lo, hi = self.reaction_time_s
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi <= 2.0):
            raise SkillError(f"reaction_time_s must be 0 <= lo <= hi <= 2 s, got {(lo, hi)}")
        for name in ("tolerance_m", "engage_depth_m", "engage_lateral_m", "still_m", "moved_m",
                     "settle_s",
                     "weak_s", "strong_s", "response_timeout_s"):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SkillError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("depth_noise_std_m", "strength_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise SkillError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.max_corrections < 0 or self.blind_flexions < 0 or self.max_unanswered < 1:
            raise SkillError(
                f"max_corrections and blind_flexions must be >= 0 and max_unanswered >= 1, got "
                f"{self.max_corrections}, {self.blind_flexions}, {self.max_unanswered}"
            )


@dataclass(frozen=True)
class Contraction:
    """One contraction the operator decided.

    Attributes:
        start_s: its start on the run's clock [s].
        duration_s: how long it is held [s].
        emg_class: what the operator means (weak flexion, weak extension, strong flexion).
        strength: factor on the class's calibrated activation level.
        seen_depth_m: the depth the operator saw [m] (None: decided without looking).
        true_depth_m: the true depth at the moment seen [m] (for metrics only).
    """

    start_s: float
    duration_s: float
    emg_class: EmgClass
    strength: float
    seen_depth_m: float | None
    true_depth_m: float

    @property
    def end_s(self) -> float:
        """When the contraction is released [s]."""
        return self.start_s + self.duration_s


class Phase(StrEnum):
    """Where the operator is."""

    WATCHING = "watching"
    """Waiting for the hand to be near and still, then looking."""
    CONTRACTING = "contracting"
    """A contraction is held."""
    AWAITING = "awaiting"
    """Released; waiting for the hand's response."""
    DONE = "done"
    """The grasp contraction was made."""


@dataclass(frozen=True)
class _Seen:
    t_s: float
    depth_m: float
    lateral_m: float
    xyz_m: np.ndarray


class EmgOperatorModel:
    """The decision loop of the simulated operator (module docstring).

    Args:
        params: how it sees and acts.
        rng: draws the reaction time (now), the depth noise and the strengths (later).
    """

    def __init__(self, params: OperatorParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        self.reaction_s = float(rng.uniform(*params.reaction_time_s))
        """This trial's reaction time [s]."""
        self.phase = Phase.WATCHING
        self.contractions: list[Contraction] = []
        self._history: deque[_Seen] = deque()
        self._corrections = 0
        self._unanswered = 0
        self._blind_left = params.blind_flexions
        self._moved = False
        self._still_since_s = -math.inf
        self._end_xyz_m: np.ndarray | None = None
        self._engaged = False
        self._steps = ApproachCorrection(params.steps)
        self._step_direction = 0
        """The tree's correction as the operator follows it: stepped when the hand answers."""

    @property
    def corrections(self) -> int:
        """Weak contractions made so far."""
        return self._corrections

    def next_step_m(self, depth_m: float) -> float:
        """The step [m] the tree would make next for a command towards ``depth_m``'s sign."""
        direction = 1 if depth_m > 0 else -1
        reverses = self._step_direction != 0 and direction != self._step_direction
        step = self._steps.step_m
        return max(self._steps.params.min_step_m, 0.5 * step) if reverses else step

    def update(self, now_s: float, offset: HandObjectOffset) -> Contraction | None:
        """Take the current true offset; return a contraction starting ``now_s``, if one.

        Args:
            now_s: the run's time [s], increasing from call to call.
            offset: the true hand-object offset at ``now_s``.
        """
        if self._history and now_s < self._history[-1].t_s:
            raise SkillError(f"observations must not go back in time: {now_s} s after "
                             f"{self._history[-1].t_s} s")  # fmt: skip
        self._history.append(
            _Seen(now_s, offset.depth_m, offset.lateral_m, np.asarray(offset.hand_xyz_m))
        )
        seen_s = now_s - self.reaction_s
        horizon = seen_s - self.params.settle_s
        while len(self._history) > 2 and self._history[1].t_s <= horizon:
            self._history.popleft()
        if self.phase == Phase.DONE:
            return None
        last = self.contractions[-1] if self.contractions else None
        if self.phase == Phase.CONTRACTING and last is not None and now_s >= last.end_s:
            self.phase = Phase.AWAITING
            self._moved = False
            self._end_xyz_m = None
        if self.phase == Phase.AWAITING and last is not None:
            self._await(seen_s, last)
        if self.phase != Phase.WATCHING:
            return None
        return self._look(now_s, seen_s)

    def _await(self, seen_s: float, last: Contraction) -> None:
        """Back to watching once the hand answered (moved, then still) or did not in time."""
        p = self.params
        if seen_s < last.end_s:
            return
        now = self._seen_at(seen_s)
        if now is None:
            return
        if self._end_xyz_m is None:
            self._end_xyz_m = now.xyz_m
        if not self._moved:
            self._moved = float(np.linalg.norm(now.xyz_m - self._end_xyz_m)) > p.moved_m
            if self._moved:
                self._still_since_s = seen_s
                self._unanswered = 0
                if last.emg_class in ADJUST_DIRECTION:
                    self._step_direction = ADJUST_DIRECTION[last.emg_class]
                    self._steps.apply(self._step_direction)
                    if not p.correct:
                        self._blind_left -= 1
            elif seen_s - last.end_s >= p.response_timeout_s:
                self._unanswered += 1
                self.phase = Phase.WATCHING
            return
        if self._still(seen_s) and seen_s - p.settle_s >= self._still_since_s:
            self.phase = Phase.WATCHING

    def _look(self, now_s: float, seen_s: float) -> Contraction | None:
        p = self.params
        seen = self._seen_at(seen_s)
        if seen is None or not self._still(seen_s):
            return None
        near = abs(seen.depth_m) <= p.engage_depth_m and seen.lateral_m <= p.engage_lateral_m
        if not (self._engaged or near):
            return None
        self._engaged = True
        looked: float | None = None
        if self._unanswered >= p.max_unanswered:
            emg_class = EmgClass.STRONG_FLEXION
        elif p.correct:
            looked = seen.depth_m + float(self._rng.normal(0.0, p.depth_noise_std_m))
            if (
                abs(looked) <= max(p.tolerance_m, 0.5 * self.next_step_m(looked))
                or self._corrections >= p.max_corrections
            ):
                emg_class = EmgClass.STRONG_FLEXION
            elif looked > 0:
                emg_class = EmgClass.WEAK_FLEXION
            else:
                emg_class = EmgClass.WEAK_EXTENSION
        elif self._blind_left > 0 and self._corrections < p.max_corrections:
            emg_class = EmgClass.WEAK_FLEXION
        else:
            emg_class = EmgClass.STRONG_FLEXION
        return self._contract(now_s, emg_class, looked, seen.depth_m)

    def _contract(
        self, now_s: float, emg_class: EmgClass, looked: float | None, true_depth_m: float
    ) -> Contraction:
        p = self.params
        strength = float(np.clip(self._rng.normal(1.0, p.strength_std), 0.5, 1.5))
        strong = emg_class == EmgClass.STRONG_FLEXION
        c = Contraction(now_s, p.strong_s if strong else p.weak_s, emg_class, strength, looked,
                        true_depth_m)  # fmt: skip
        self.contractions.append(c)
        if strong:
            self.phase = Phase.DONE
        else:
            self._corrections += 1
            self.phase = Phase.CONTRACTING
        return c

    def _seen_at(self, t_s: float) -> _Seen | None:
        """The latest observation at or before ``t_s`` (None: nothing that old yet)."""
        found = None
        for s in self._history:
            if s.t_s > t_s:
                break
            found = s
        return found

    def _still(self, seen_s: float) -> bool:
        """The hand's positions over the ``settle_s`` up to ``seen_s`` span < ``still_m``."""
        start = seen_s - self.params.settle_s
        if not self._history or self._history[0].t_s > start:
            return False
        window = [s.xyz_m for s in self._history if start <= s.t_s <= seen_s]
        anchor = self._seen_at(start)
        if anchor is None:
            return False
        pts = np.array([anchor.xyz_m, *window])
        return float(np.max(np.ptp(pts, axis=0))) < self.params.still_m
