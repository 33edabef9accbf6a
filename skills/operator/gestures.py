"""Gesture vocabulary of system A: left-leg kick, hands together, hands far apart (Kruse et al.).

Every feature is measured against the world's up direction in the tracker frame
(``GestureParams.up_operator``), never against the trunk, so a person leaning forward does not
make a hanging leg look as if it reached forward. Distances are fractions of the operator's own
body (``skills.operator.body_size``: shoulder width, leg length, arm span, measured from the
stream or given), so one setting holds for a small and a tall person.

- **kick** (``kick_side`` leg, left by default): the kicking ankle is lifted above the support
  ankle by ``kick_lift_enter`` leg lengths, reaches forward of its hip (along the facing
  direction, perpendicular to the hip line and to up) by ``kick_reach_enter`` leg lengths, with
  the knee straight; and the operator is standing on the other foot: the support ankle is on the
  floor (within ``kick_support_floor_tol`` of the lowest ankle height seen recently) and still,
  and the pelvis is not travelling (``kick_max_body_speed``). A walking stride lifts the swing
  ankle a few centimetres with the knee bent, or swings it forward with the heel on the floor,
  and moves the pelvis at over 1 m/s; a jump lifts the support foot too.
- **hands_together**: hands within ``hands_together_enter`` shoulder widths, in front of the
  body and at chest height.
- **hands_apart**: hands spread to ``hands_apart_enter`` of the arm span, each out to the side,
  level with each other, and held still.

Each gesture is a ``HysteresisTrigger`` on one scalar feature. The tree gives a gesture its
meaning by where it waits for it; ``GESTURE_MEANINGS`` lists the meanings a gesture can have (a
kick is ``start`` in one branch and ``exit`` in another). A gesture is published once, as an event
named by the gesture (``kick``) whose payload lists its meanings, so that it never triggers a
run-level ``exit`` when it was meant as ``start``; ``event_means`` tells whether an event (a
gesture, or a plain ``start`` from a keyboard or timeline) has a meaning.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ambidex.errors import SkillError
from skills.operator.body_size import BodySize, BodySizeEstimator
from skills.operator.skeleton import Skeleton
from skills.operator.trigger import HysteresisTrigger, TriggerParams
from skills.operator.vec3 import Vec3, cross, cross3, dot3, norm, norm3, scaled3, sub3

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

GESTURES: tuple[str, ...] = tuple(_FIRES_ABOVE)
"""Every gesture the recogniser knows."""


def gesture_joints(gesture: str, kick_side: str = "left") -> tuple[str, ...]:
    """The canonical joints a gesture needs in every frame."""
    if gesture == "kick":
        other = "right" if kick_side == "left" else "left"
        return (
            f"{kick_side}_hip",
            f"{kick_side}_knee",
            f"{kick_side}_ankle",
            f"{other}_hip",
            f"{other}_ankle",
            "pelvis",
        )
    if gesture in ("hands_together", "hands_apart"):
        return ("left_hand", "right_hand", "left_shoulder", "right_shoulder", "pelvis", "neck")
    raise SkillError(f"unknown gesture '{gesture}'; known: {', '.join(GESTURES)}")


@dataclass(frozen=True)
class GestureParams:
    """Thresholds of the gesture vocabulary, in fractions of the operator's body size.

    Attributes:
        enabled: the gestures to recognise; a file must hold the joints they need.
        up_operator: world up in the tracker frame (z-up operator frames: (0, 0, 1); Kinect's
            camera frame: (0, 1, 0); MediaPipe world landmarks: (0, -1, 0)).
        shoulder_width_m: the operator's shoulder width [m] if measured beforehand (scales the
            reference adult); None measures the body from the stream (``BodySizeEstimator``).
        kick_side: the kicking leg, ``left`` (system A) or ``right``.
        kick_lift_enter: height of the kicking ankle above the support ankle that starts a
            kick [leg lengths]. 0.20 (17 cm for a 0.84 m leg): a straight leg swung 37 deg
            forward; a walking swing foot stays under about 0.15 m with the knee bent.
        kick_lift_exit: lift below which the kick is over [leg lengths]. 0.12: clear of enter
            by more than tracker noise on two ankles (about 5 cm).
        kick_reach_enter: least forward reach of the kicking ankle ahead of its hip [leg
            lengths]. 0.35: the leg swung at least 20 deg forward (a raised heel behind the body,
            as in running, does not count).
        kick_min_straightness: hip-ankle distance over thigh + shank length, in [0, 1]. 0.9: a
            kick extends the knee; marching lifts the foot with the knee bent (about 0.87).
        kick_support_floor_tol: how far above the floor the support ankle may be [leg lengths].
            0.12 (10 cm): a heel rise, not a jump.
        kick_max_body_speed: largest horizontal pelvis speed while kicking [leg lengths/s].
            0.6 (0.5 m/s): standing on one leg; walking moves the pelvis at 1.0-1.5 m/s.
        kick_max_support_speed: largest speed of the support ankle [leg lengths/s]. 0.6: a
            planted foot; in a stride the foot that is about to leave the floor moves faster.
        kick_hold_s: how long the lifted leg must be seen [s]. 0.1 s: three frames at 30 Hz.
        speed_window_s: span over which speeds are measured [s]. 0.2 s: six frames at 30 Hz
            cut tracker noise of 5 mm to about 0.04 m/s.
        floor_window_s: span over which the floor is the lowest ankle height seen [s]. 10 s.
        hands_together_enter: hand-to-hand distance that starts "hands together" [shoulder
            widths]. 0.25 (9 cm for 0.36 m): palms pressed together leave the tracked hand
            centres 5-8 cm apart.
        hands_together_exit: distance that ends it [shoulder widths]. 0.45.
        hands_together_min_height: least height of both hands above the pelvis [trunk lengths
            (pelvis to neck)]. 0.25: above the navel (system A's pause is made at 0.34); hands
            clasped at rest hang at or below the pelvis.
        hands_together_min_forward: least distance of the hands in front of the pelvis along the
            facing direction [shoulder widths]. 0.4 (15 cm): held out in front, not folded
            against the body.
        hands_together_hold_s: how long the hands must stay together [s]. 0.5 s.
        hands_apart_enter: wrist-to-wrist distance that starts "hands far apart" [arm spans].
            0.78: both arms spread nearly straight; holding a box keeps under 0.55.
        hands_apart_exit: distance that ends it [arm spans]. 0.65.
        hands_apart_min_reach: least horizontal distance of each hand from the neck [arm spans].
            0.30: both arms must be spread; one arm out sideways with the other hanging does not.
        hands_apart_max_height_diff: largest height difference between the hands [arm spans].
            0.2 (29 cm): the arms spread level; a dancer's one arm up and one down (DeepMimic
            dance_b: 0.39 and more) is no gesture.
        hands_apart_max_speed: largest speed of either hand while spread [arm spans/s]. 0.5
            (0.7 m/s): the gesture is held still; arms flung out in a spin or a dance move at
            2-4 m/s.
        hands_apart_hold_s: how long the arms must stay spread and still [s]. 0.15 s: the
            stillness gate already needs the hands to have stopped for most of
            ``speed_window_s``; together about 0.3 s of a held spread.
        refractory_s: least time between two firings of the same gesture [s]. 1.0 s.
        max_frame_gap_s: a longer gap between frames counts as lost tracking and drops a hold
            in progress [s]. 0.1 s: three frame periods at 30 Hz, so two dropped frames pass.
        min_joint_confidence: frames whose joints for a gesture are below this are not used
            [0-1]. 0.5: the confidence at which Kinect reports a joint as inferred.
    """

    enabled: tuple[str, ...] = GESTURES
    up_operator: tuple[float, float, float] = (0.0, 0.0, 1.0)
    shoulder_width_m: float | None = None
    kick_side: str = "left"
    kick_lift_enter: float = 0.20
    kick_lift_exit: float = 0.12
    kick_reach_enter: float = 0.35
    kick_min_straightness: float = 0.9
    kick_support_floor_tol: float = 0.12
    kick_max_body_speed: float = 0.6
    kick_max_support_speed: float = 0.6
    kick_hold_s: float = 0.1
    speed_window_s: float = 0.2
    floor_window_s: float = 10.0
    hands_together_enter: float = 0.25
    hands_together_exit: float = 0.45
    hands_together_min_height: float = 0.25
    hands_together_min_forward: float = 0.4
    hands_together_hold_s: float = 0.5
    hands_apart_enter: float = 0.78
    hands_apart_exit: float = 0.65
    hands_apart_min_reach: float = 0.30
    hands_apart_max_height_diff: float = 0.2
    hands_apart_max_speed: float = 0.5
    hands_apart_hold_s: float = 0.15
    refractory_s: float = 1.0
    max_frame_gap_s: float = 0.1
    min_joint_confidence: float = 0.5

    def __post_init__(self) -> None:
        enabled = tuple(self.enabled) if not isinstance(self.enabled, str) else (self.enabled,)
        unknown = [g for g in enabled if g not in _FIRES_ABOVE]
        if unknown:
            raise SkillError(f"unknown gesture(s) {unknown} in enabled; known: {list(GESTURES)}")
        object.__setattr__(self, "enabled", enabled)
        try:
            up = np.array(self.up_operator, dtype=float).reshape(-1)
        except (TypeError, ValueError) as e:
            raise SkillError(f"up_operator must be 3 numbers, got {self.up_operator!r}") from e
        if up.shape != (3,) or not np.all(np.isfinite(up)) or np.linalg.norm(up) < 1e-9:
            raise SkillError(f"up_operator must be 3 finite numbers, not zero; got {up.tolist()}")
        object.__setattr__(self, "up_operator", tuple(float(v) for v in up))
        if self.kick_side not in ("left", "right"):
            raise SkillError(f"kick_side must be 'left' or 'right', got {self.kick_side!r}")
        for name, value in vars(self).items():
            if isinstance(value, float) and not math.isfinite(value):
                raise SkillError(f"{name} must be finite, got {value}")
        if self.shoulder_width_m is not None:
            BodySize.from_shoulder_width(self.shoulder_width_m)
        for gesture in _FIRES_ABOVE:
            try:
                self.trigger(gesture)
            except SkillError as e:
                raise SkillError(f"{gesture} thresholds: {e}") from e
        positive = ("max_frame_gap_s", "speed_window_s", "floor_window_s")
        for name in positive:
            if getattr(self, name) <= 0:
                raise SkillError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("kick_min_straightness", "min_joint_confidence"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise SkillError(f"{name} must be in [0, 1], got {getattr(self, name)}")

    @property
    def up(self) -> np.ndarray:
        """Unit world up in the tracker frame."""
        u = np.array(self.up_operator, dtype=float)
        return u / np.linalg.norm(u)

    def trigger(self, gesture: str) -> TriggerParams:
        """The hysteresis trigger of one gesture from its ``_enter``, ``_exit``, ``_hold_s``.

        The kick's feature is its lift; the others' are their distances.

        Raises:
            SkillError: an unknown gesture (the message lists the known ones).
        """
        if gesture not in _FIRES_ABOVE:
            raise SkillError(f"unknown gesture '{gesture}'; known: {', '.join(_FIRES_ABOVE)}")
        prefix = "kick_lift" if gesture == "kick" else gesture
        return TriggerParams(
            enter=getattr(self, f"{prefix}_enter"),
            exit=getattr(self, f"{prefix}_exit"),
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


def _unit_f(v: Vec3) -> tuple[float, float, float] | None:
    """``v`` over its norm; None for a (near) zero vector. The recogniser's per-frame features
    are computed on floats like this (``skills.operator.vec3``), the same operations numpy did on
    the 3-vectors, for a fraction of the per-call cost."""
    n = norm3(v)
    return scaled3(v, n) if n > 1e-9 else None


def _horizontal_f(v: Vec3, up: Vec3) -> tuple[float, float, float]:
    """``v`` without its component along the unit ``up``."""
    s = dot3(v, up)
    return (v[0] - s * up[0], v[1] - s * up[1], v[2] - s * up[2])


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = norm(v)
    return v / n if n > 1e-9 else None


def facing_direction(sk: Skeleton, up: np.ndarray) -> np.ndarray | None:
    """Horizontal unit vector the operator faces (perpendicular to the hip line and to up)."""
    across = sk.position("left_hip") - sk.position("right_hip")
    return _unit(cross(across, up))


@dataclass(frozen=True)
class KickGeometry:
    """The kick's measures in one frame, in leg lengths.

    Attributes:
        lift: height of the kicking ankle above the support ankle (along world up).
        reach: forward distance of the kicking ankle ahead of its hip (along facing).
        straightness: hip-ankle distance over thigh + shank, in [0, 1].
    """

    lift: float
    reach: float
    straightness: float


def _kick_geometry(
    joints: Mapping[str, Vec3], up: Vec3, leg_length_m: float, side: str
) -> KickGeometry | None:
    """:func:`compute_kick_geometry` on float joints (the same operations in the same order)."""
    facing = _unit_f(cross3(sub3(joints["left_hip"], joints["right_hip"]), up))
    if facing is None:
        return None
    other = "right" if side == "left" else "left"
    hip, knee = joints[f"{side}_hip"], joints[f"{side}_knee"]
    ankle, support = joints[f"{side}_ankle"], joints[f"{other}_ankle"]
    limb = norm3(sub3(knee, hip)) + norm3(sub3(ankle, knee))
    straightness = norm3(sub3(ankle, hip)) / limb if limb > 1e-9 else 0.0
    return KickGeometry(
        lift=dot3(sub3(ankle, support), up) / leg_length_m,
        reach=dot3(sub3(ankle, hip), facing) / leg_length_m,
        straightness=straightness,
    )


def compute_kick_geometry(
    sk: Skeleton, up: np.ndarray, leg_length_m: float, side: str = "left"
) -> KickGeometry | None:
    """Lift, reach and straightness of the kicking leg; None without a facing direction."""
    if facing_direction(sk, up) is None:
        return None  # before the leg's joints are looked up, as ever
    other = "right" if side == "left" else "left"
    names = ("left_hip", "right_hip", f"{side}_hip", f"{side}_knee", f"{side}_ankle")
    joints = {n: sk.position(n).tolist() for n in (*names, f"{other}_ankle")}
    return _kick_geometry(joints, np.asarray(up, dtype=float).tolist(), leg_length_m, side)


def compute_hand_distance(sk: Skeleton) -> float:
    """Distance between the hands [m]."""
    return norm(sk.position("left_hand") - sk.position("right_hand"))


class _Track:
    """Recent positions of one point, for its speed over a time span."""

    def __init__(self) -> None:
        self._samples: deque[tuple[float, Vec3]] = deque()

    def clear(self) -> None:
        self._samples.clear()

    def speed(self, stamp_s: float, p: Vec3, span_s: float, up: Vec3 | None) -> float:
        """Speed [m/s] from the sample about ``span_s`` ago; inf until half the span is seen.

        Args:
            p: the point now, 3 floats [m].
            up: if given, only the horizontal part of the motion counts.
        """
        self._samples.append((stamp_s, p))
        while len(self._samples) > 2 and stamp_s - self._samples[1][0] >= span_s:
            self._samples.popleft()
        t0, p0 = self._samples[0]
        if stamp_s - t0 < 0.5 * span_s:
            return float("inf")
        d = sub3(p, p0)
        if up is not None:
            d = _horizontal_f(d, up)
        return norm3(d) / (stamp_s - t0)


class _Floor:
    """Lowest ankle height (along up) seen over the last ``span_s``: the floor."""

    def __init__(self) -> None:
        self._samples: deque[tuple[float, float]] = deque()

    def clear(self) -> None:
        self._samples.clear()

    def update(self, stamp_s: float, height: float, span_s: float) -> float:
        # monotonic deque: the minimum over the window is at the front
        while self._samples and self._samples[-1][1] >= height:
            self._samples.pop()
        self._samples.append((stamp_s, height))
        while stamp_s - self._samples[0][0] > span_s:
            self._samples.popleft()
        return self._samples[0][1]


def _float_joints(sk: Skeleton, names: tuple[str, ...]) -> tuple[dict[str, list[float]], set[str]]:
    """The frame's joints among ``names`` as 3 floats, and the names of those that are
    finite."""
    joints_m = sk.joints_m
    joints = {name: joints_m[name].tolist() for name in names if name in joints_m}
    isfinite = math.isfinite
    finite = {
        name for name, (x, y, z) in joints.items() if isfinite(x) and isfinite(y) and isfinite(z)
    }
    return joints, finite


class GestureRecogniser:
    """Runs the gesture triggers on a skeleton stream; ``update`` once per frame.

    Attributes:
        body: the body size the thresholds are scaled by (given or estimated).
        lost_frames: per gesture, frames in which its joints were missing, non-finite or below
            ``min_joint_confidence`` (lost tracking; the frame is skipped, a hold restarts).
    """

    def __init__(self, params: GestureParams | None = None) -> None:
        self.params = p = params or GestureParams()
        self._up = p.up
        self._up_f: Vec3 = self._up.tolist()
        other = "right" if p.kick_side == "left" else "left"
        self._kicking_ankle, self._support_ankle = f"{p.kick_side}_ankle", f"{other}_ankle"
        self._triggers = {g: HysteresisTrigger(p.trigger(g)) for g in p.enabled}
        self._joints = {g: gesture_joints(g, p.kick_side) for g in p.enabled}
        self._used = tuple(dict.fromkeys(j for joints in self._joints.values() for j in joints))
        """Every joint an enabled gesture reads (the only ones a frame converts to floats)."""
        self._fixed_body = (
            BodySize.from_shoulder_width(p.shoulder_width_m)
            if p.shoulder_width_m is not None
            else None
        )
        self._estimator = BodySizeEstimator()
        self._pelvis, self._support, self._floor = _Track(), _Track(), _Floor()
        self._left_hand, self._right_hand = _Track(), _Track()
        self._last_stamp_s: float | None = None
        self.lost_frames = dict.fromkeys(p.enabled, 0)

    @property
    def body(self) -> BodySize:
        """The body size in use [m]."""
        return self._fixed_body or self._estimator.current

    def _observed(self, sk: Skeleton, gesture: str, finite: set[str]) -> float | None:
        joints = self._joints[gesture]
        if not finite.issuperset(joints):
            return None
        conf = sk.min_confidence(joints)
        return conf if conf >= self.params.min_joint_confidence else None

    def _kick_feature(self, j: Mapping[str, Vec3], t: float, body: BodySize) -> float:
        """The kick's lift [leg lengths] when every gate passes, else 0.

        Args:
            j: the frame's joints as floats (every joint of the kick is there and finite).
            t: the frame's time [s].
        """
        p, up, leg = self.params, self._up_f, body.leg_length_m
        support = j[self._support_ankle]
        kicking = j[self._kicking_ankle]
        support_height = dot3(support, up)
        floor = self._floor.update(t, min(support_height, dot3(kicking, up)), p.floor_window_s)
        body_speed = self._pelvis.speed(t, j["pelvis"], p.speed_window_s, up)
        support_speed = self._support.speed(t, support, p.speed_window_s, None)
        geometry = _kick_geometry(j, up, leg, p.kick_side)
        if geometry is None:
            return 0.0
        standing = (
            support_height - floor <= p.kick_support_floor_tol * leg
            and body_speed <= p.kick_max_body_speed * leg
            and support_speed <= p.kick_max_support_speed * leg
        )
        extended = (
            geometry.straightness >= p.kick_min_straightness
            and geometry.reach >= p.kick_reach_enter
        )
        return geometry.lift if standing and extended else 0.0

    def _hand_features(
        self, j: Mapping[str, Vec3], t: float, body: BodySize
    ) -> tuple[float, float]:
        """Hands-together distance [shoulder widths] and hands-apart span [arm spans].

        Args:
            j: the frame's joints as floats (every joint of the hand gestures is there and
                finite).
            t: the frame's time [s].
        """
        p, up = self.params, self._up_f
        pelvis, neck = j["pelvis"], j["neck"]
        left, right = j["left_hand"], j["right_hand"]
        distance = norm3(sub3(left, right))
        trunk = dot3(sub3(neck, pelvis), up)
        facing = _unit_f(cross3(sub3(j["left_shoulder"], j["right_shoulder"]), up))
        together = float("inf")
        if trunk > 1e-6 and facing is not None:
            height = min(dot3(sub3(left, pelvis), up), dot3(sub3(right, pelvis), up)) / trunk
            forward = (
                min(dot3(sub3(left, pelvis), facing), dot3(sub3(right, pelvis), facing))
                / body.shoulder_width_m
            )
            if height >= p.hands_together_min_height and forward >= p.hands_together_min_forward:
                together = distance / body.shoulder_width_m
        reach = min(
            norm3(_horizontal_f(sub3(left, neck), up)), norm3(_horizontal_f(sub3(right, neck), up))
        )
        span = body.arm_span_m
        level = abs(dot3(sub3(left, right), up)) <= p.hands_apart_max_height_diff * span
        speed = max(
            self._left_hand.speed(t, left, p.speed_window_s, None),
            self._right_hand.speed(t, right, p.speed_window_s, None),
        )
        still = speed <= p.hands_apart_max_speed * span
        spread = reach / span >= p.hands_apart_min_reach and level and still
        apart = distance / span if spread else 0.0
        return together, apart

    def _gap(self, t: float) -> None:
        for trigger in self._triggers.values():
            trigger.update(t, None)
        for track in (self._pelvis, self._support, self._left_hand, self._right_hand):
            track.clear()

    def update(self, sk: Skeleton) -> list[GestureDetection]:
        """Feed one frame; returns the gestures that fired on it (usually none)."""
        p = self.params
        t = sk.stamp_s
        if self._last_stamp_s is not None and t - self._last_stamp_s > p.max_frame_gap_s:
            self._gap(t)
        self._last_stamp_s = t
        if self._fixed_body is None:
            self._estimator.update(sk)
        body = self.body
        fired: list[GestureDetection] = []
        features: dict[str, float | None] = {}
        confidence: dict[str, float] = {}
        joints, finite = _float_joints(sk, self._used)
        for gesture in self._triggers:
            conf = self._observed(sk, gesture, finite)
            if conf is None:
                self.lost_frames[gesture] += 1
                if gesture == "kick":
                    self._pelvis.clear()
                    self._support.clear()
            confidence[gesture] = conf if conf is not None else 0.0
            features[gesture] = None if conf is None else 0.0
        if features.get("kick") is not None:
            features["kick"] = self._kick_feature(joints, t, body)
        hands = [g for g in ("hands_together", "hands_apart") if features.get(g) is not None]
        if hands:
            together, apart = self._hand_features(joints, t, body)
            features.update({"hands_together": together, "hands_apart": apart})
            for g in ("hands_together", "hands_apart"):
                if g not in hands:
                    features[g] = None
        for gesture, trigger in self._triggers.items():
            hit = trigger.update(t, features[gesture], confidence[gesture])
            if hit is not None:
                fired.append(GestureDetection(gesture, t, hit, GESTURE_MEANINGS[gesture]))
        return fired
