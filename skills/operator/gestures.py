"""Gesture vocabulary of system A: left-leg kick, hands together, hands far apart (Kruse et al.).

Features are measured in a body frame taken from the skeleton itself (up = pelvis -> neck), so the
recogniser does not depend on how the tracker is mounted. Each gesture is a ``HysteresisTrigger``
on one scalar feature; the thresholds below are named parameters with their reasons.

The tree gives a gesture its meaning by where it waits for it; ``GESTURE_MEANINGS`` lists the
meanings a gesture can have (a kick is ``start`` in one branch and ``exit`` in another). A gesture
is published once, as an event named by the gesture (``kick``) whose payload lists its meanings,
so that it never triggers a run-level ``exit`` when it was meant as ``start``; ``event_means``
tells whether an event (a gesture, or a plain ``start`` from a keyboard or timeline) has a meaning.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ambidex.errors import SkillError
from skills.operator.skeleton import Skeleton
from skills.operator.trigger import HysteresisTrigger, TriggerParams

GESTURE_MEANINGS: Mapping[str, tuple[str, ...]] = {
    "kick": ("start", "exit"),
    "hands_together": ("pause",),
    "hands_apart": ("home", "release"),
}
"""Gesture name -> the meanings it can stand for."""


def names_meaning(meaning: str) -> tuple[str, ...]:
    """Event names that can carry ``meaning``: the meaning itself and every gesture having it."""
    return (meaning, *(g for g, ms in GESTURE_MEANINGS.items() if meaning in ms))


def event_means(name: str, payload: Mapping[str, Any], meaning: str) -> bool:
    """Whether an event named ``name`` with ``payload`` stands for ``meaning``.

    An event named ``meaning`` does (a keyboard or timeline ``start``); a gesture event does when
    its payload's ``means`` (or, without one, the vocabulary) lists the meaning.
    """
    if name == meaning:
        return True
    means = payload.get("means", GESTURE_MEANINGS.get(name, ()))
    return isinstance(means, list | tuple) and meaning in means


_FIRES_ABOVE: Mapping[str, bool] = {"kick": True, "hands_together": False, "hands_apart": True}
"""Whether a gesture's feature must rise above its enter threshold (True) or fall below it."""

_KICK_JOINTS = ("left_hip", "left_knee", "left_ankle", "pelvis", "neck")
_HAND_JOINTS = ("left_hand", "right_hand", "pelvis", "neck")


@dataclass(frozen=True)
class GestureParams:
    """Thresholds of the gesture vocabulary.

    Attributes:
        kick_enter_m: horizontal reach of the left ankle from the left hip that starts a kick
            [m]. 0.40 m: a leg of 0.85 m swung 30 deg forward; walking in place keeps the ankle
            within about 0.2 m of the hip, a normal stance within 0.1 m.
        kick_exit_m: reach below which the kick is over [m]. 0.25 m: clear of the enter value
            by more than tracker noise (about 5 cm on the ankle), so one kick fires once.
        kick_min_straightness: hip-ankle distance over thigh + shank length for a kick, in
            [0, 1]. 0.9: a kick extends the knee; marching lifts the foot with the knee bent
            (straightness about 0.7) and does not count.
        kick_hold_s: how long the extended leg must be seen [s]. 0.1 s: three frames at 30 Hz,
            enough to reject a single-frame tracker glitch without delaying a quick kick.
        hands_together_enter_m: hand-to-hand distance that starts "hands together" [m]. 0.10 m:
            palms touching leaves the tracked hand centres 5-10 cm apart.
        hands_together_exit_m: distance that ends it [m]. 0.18 m: above enter by the hand noise.
        hands_together_hold_s: how long the hands must stay together [s]. 0.5 s: a clap or a
            hand passing the other is shorter, the deliberate pause gesture is longer.
        hands_together_min_height_m: least height of the hands above the pelvis [m]. 0.15 m:
            the pause gesture is made in front of the chest, hands clasped at rest hang lower.
        hands_apart_enter_m: hand-to-hand distance that starts "hands far apart" [m]. 1.2 m:
            about 70 % of an adult's arm span; holding a box between the hands stays under 0.8 m.
        hands_apart_exit_m: distance that ends it [m]. 1.0 m.
        hands_apart_min_reach_m: least horizontal distance of each hand from the body axis [m].
            0.45 m: both arms must be spread; one arm reaching out sideways with the other
            hanging also passes 1.2 m hand to hand and must not fire.
        hands_apart_hold_s: how long the arms must stay spread [s]. 0.3 s.
        refractory_s: least time between two firings of the same gesture [s]. 1.0 s.
        max_frame_gap_s: a longer gap between frames counts as lost tracking and drops a hold
            in progress [s]. 0.1 s: three frame periods at 30 Hz, so two dropped frames pass.
        min_joint_confidence: frames whose joints for a gesture are below this are not used
            [0-1]. 0.5: the confidence at which Kinect reports a joint as inferred.
    """

    kick_enter_m: float = 0.40
    kick_exit_m: float = 0.25
    kick_min_straightness: float = 0.9
    kick_hold_s: float = 0.1
    hands_together_enter_m: float = 0.10
    hands_together_exit_m: float = 0.18
    hands_together_hold_s: float = 0.5
    hands_together_min_height_m: float = 0.15
    hands_apart_enter_m: float = 1.2
    hands_apart_exit_m: float = 1.0
    hands_apart_min_reach_m: float = 0.45
    hands_apart_hold_s: float = 0.3
    refractory_s: float = 1.0
    max_frame_gap_s: float = 0.1
    min_joint_confidence: float = 0.5

    def __post_init__(self) -> None:
        for gesture in _FIRES_ABOVE:
            try:
                self.trigger(gesture)
            except SkillError as e:
                raise SkillError(f"{gesture} thresholds: {e}") from e
        if self.max_frame_gap_s <= 0:
            raise SkillError(f"max_frame_gap_s must be > 0, got {self.max_frame_gap_s}")
        if not 0.0 <= self.kick_min_straightness <= 1.0:
            raise SkillError(
                f"kick_min_straightness must be in [0, 1], got {self.kick_min_straightness}"
            )
        if not 0.0 <= self.min_joint_confidence <= 1.0:
            raise SkillError(
                f"min_joint_confidence must be in [0, 1], got {self.min_joint_confidence}"
            )

    def trigger(self, gesture: str) -> TriggerParams:
        """The hysteresis trigger of one gesture from its ``_enter_m``, ``_exit_m``, ``_hold_s``.

        Raises:
            SkillError: an unknown gesture (the message lists the known ones).
        """
        if gesture not in _FIRES_ABOVE:
            raise SkillError(f"unknown gesture '{gesture}'; known: {', '.join(_FIRES_ABOVE)}")
        return TriggerParams(
            enter=getattr(self, f"{gesture}_enter_m"),
            exit=getattr(self, f"{gesture}_exit_m"),
            hold_s=getattr(self, f"{gesture}_hold_s"),
            refractory_s=self.refractory_s,
            above=_FIRES_ABOVE[gesture],
        )


@dataclass(frozen=True)
class GestureDetection:
    """One recognised gesture.

    Attributes:
        gesture: ``kick``, ``hands_together`` or ``hands_apart``.
        stamp_s: time of the frame on which it fired [s].
        confidence: lowest tracking confidence of its joints during the hold, in [0, 1].
        meanings: what it can stand for (``GESTURE_MEANINGS``).
    """

    gesture: str
    stamp_s: float
    confidence: float
    meanings: tuple[str, ...]


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else None


def _horizontal(v: np.ndarray, up: np.ndarray) -> np.ndarray:
    return v - float(v @ up) * up


def compute_kick_feature(sk: Skeleton, min_straightness: float) -> float:
    """Horizontal reach of the left ankle from the left hip [m], 0 if the knee is bent."""
    up = _unit(sk.position("neck") - sk.position("pelvis"))
    if up is None:
        return 0.0
    hip, knee, ankle = sk.position("left_hip"), sk.position("left_knee"), sk.position("left_ankle")
    limb = float(np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee))
    straightness = float(np.linalg.norm(ankle - hip)) / limb if limb > 1e-9 else 0.0
    if straightness < min_straightness:
        return 0.0
    return float(np.linalg.norm(_horizontal(ankle - hip, up)))


def compute_hand_distance(sk: Skeleton) -> float:
    """Distance between the hands [m]."""
    return float(np.linalg.norm(sk.position("left_hand") - sk.position("right_hand")))


class GestureRecogniser:
    """Runs the three gesture triggers on a skeleton stream; ``update`` once per frame."""

    def __init__(self, params: GestureParams | None = None) -> None:
        self.params = p = params or GestureParams()
        self._kick = HysteresisTrigger(p.trigger("kick"))
        self._together = HysteresisTrigger(p.trigger("hands_together"))
        self._apart = HysteresisTrigger(p.trigger("hands_apart"))
        self._last_stamp_s: float | None = None

    def _observed(self, sk: Skeleton, joints: tuple[str, ...]) -> float | None:
        conf = sk.min_confidence(joints)
        return conf if conf >= self.params.min_joint_confidence else None

    def update(self, sk: Skeleton) -> list[GestureDetection]:
        """Feed one frame; returns the gestures that fired on it (usually none)."""
        p = self.params
        fired: list[GestureDetection] = []
        t = sk.stamp_s
        if self._last_stamp_s is not None and t - self._last_stamp_s > p.max_frame_gap_s:
            for trigger in (self._kick, self._together, self._apart):
                trigger.update(t, None)
        self._last_stamp_s = t

        conf = self._observed(sk, _KICK_JOINTS)
        kick = None if conf is None else compute_kick_feature(sk, p.kick_min_straightness)
        hit = self._kick.update(t, kick, conf if conf is not None else 0.0)
        if hit is not None:
            fired.append(GestureDetection("kick", t, hit, GESTURE_MEANINGS["kick"]))

        conf = self._observed(sk, _HAND_JOINTS)
        together: float | None = None
        apart: float | None = None
        if conf is not None:
            distance = compute_hand_distance(sk)
            up = _unit(sk.position("neck") - sk.position("pelvis"))
            pelvis, neck = sk.position("pelvis"), sk.position("neck")
            hands = (sk.position("left_hand"), sk.position("right_hand"))
            if up is None:  # pelvis on the neck: no body axis, neither gesture can be judged
                together, apart = float("inf"), 0.0
            else:
                height = min(float((h - pelvis) @ up) for h in hands)
                together = distance if height >= p.hands_together_min_height_m else float("inf")
                reach = min(float(np.linalg.norm(_horizontal(h - neck, up))) for h in hands)
                apart = distance if reach >= p.hands_apart_min_reach_m else 0.0
        c = conf if conf is not None else 0.0
        hit = self._together.update(t, together, c)
        if hit is not None:
            fired.append(
                GestureDetection("hands_together", t, hit, GESTURE_MEANINGS["hands_together"])
            )
        hit = self._apart.update(t, apart, c)
        if hit is not None:
            fired.append(GestureDetection("hands_apart", t, hit, GESTURE_MEANINGS["hands_apart"]))
        return fired
