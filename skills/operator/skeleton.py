"""Skeleton joints: canonical names, tracker name tables (Kinect, MediaPipe) and the frame record.

Every decoder works on canonical joint names (``left_hand``, ``right_ankle``...). A tracker's own
names are mapped through a table; joints a tracker does not report directly are derived
(``pelvis`` from the hips, ``neck`` from the shoulders, ``<side>_hand`` from the wrist) so that
decoders need not care which tracker produced a frame.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ambidex.errors import SkillError

CANONICAL_JOINTS: tuple[str, ...] = (
    "head",
    "neck",
    "pelvis",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "left_hand",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "right_hand",
    "left_hip",
    "left_knee",
    "left_ankle",
    "left_foot",
    "right_hip",
    "right_knee",
    "right_ankle",
    "right_foot",
)
"""The joint names every decoder uses; positions in metres, sides are the person's own."""

KINECT_V2_NAMES: Mapping[str, str] = {
    "Head": "head",
    "Neck": "neck",
    "SpineBase": "pelvis",
    "ShoulderLeft": "left_shoulder",
    "ElbowLeft": "left_elbow",
    "WristLeft": "left_wrist",
    "HandLeft": "left_hand",
    "ShoulderRight": "right_shoulder",
    "ElbowRight": "right_elbow",
    "WristRight": "right_wrist",
    "HandRight": "right_hand",
    "HipLeft": "left_hip",
    "KneeLeft": "left_knee",
    "AnkleLeft": "left_ankle",
    "FootLeft": "left_foot",
    "HipRight": "right_hip",
    "KneeRight": "right_knee",
    "AnkleRight": "right_ankle",
    "FootRight": "right_foot",
}
"""Kinect v2 (``JointType_*``) names to canonical names."""

MEDIAPIPE_POSE_NAMES: Mapping[str, str] = {
    "nose": "head",
    "left_shoulder": "left_shoulder",
    "left_elbow": "left_elbow",
    "left_wrist": "left_wrist",
    "right_shoulder": "right_shoulder",
    "right_elbow": "right_elbow",
    "right_wrist": "right_wrist",
    "left_hip": "left_hip",
    "left_knee": "left_knee",
    "left_ankle": "left_ankle",
    "left_foot_index": "left_foot",
    "right_hip": "right_hip",
    "right_knee": "right_knee",
    "right_ankle": "right_ankle",
    "right_foot_index": "right_foot",
}
"""MediaPipe Pose landmark names (``PoseLandmark`` members, lower case) to canonical names."""

MEDIAPIPE_POSE_LANDMARKS: tuple[str, ...] = (
    "nose",
    "left_eye_inner",
    "left_eye",
    "left_eye_outer",
    "right_eye_inner",
    "right_eye",
    "right_eye_outer",
    "left_ear",
    "right_ear",
    "mouth_left",
    "mouth_right",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_pinky",
    "right_pinky",
    "left_index",
    "right_index",
    "left_thumb",
    "right_thumb",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_heel",
    "right_heel",
    "left_foot_index",
    "right_foot_index",
)
"""The 33 MediaPipe Pose landmarks in index order."""

JOINT_TABLES: Mapping[str, Mapping[str, str]] = {
    "canonical": {name: name for name in CANONICAL_JOINTS},
    "kinect": KINECT_V2_NAMES,
    "mediapipe": MEDIAPIPE_POSE_NAMES,
}
"""Name tables by tracker kind."""

KINECT_V2_JOINTS: tuple[str, ...] = (
    *KINECT_V2_NAMES,
    "SpineMid",
    "SpineShoulder",
    "HandTipLeft",
    "ThumbLeft",
    "HandTipRight",
    "ThumbRight",
)
"""All 25 Kinect v2 joints; those without a canonical name are read and ignored."""

KNOWN_NAMES: Mapping[str, frozenset[str]] = {
    "canonical": frozenset(CANONICAL_JOINTS),
    "kinect": frozenset(KINECT_V2_JOINTS),
    "mediapipe": frozenset(MEDIAPIPE_POSE_LANDMARKS),
}
"""Every joint name a tracker reports, mapped or not: any other name in a file is an error."""

_DERIVED: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("pelvis", ("left_hip", "right_hip")),
    ("neck", ("left_shoulder", "right_shoulder")),
    ("left_hand", ("left_wrist",)),
    ("right_hand", ("right_wrist",)),
    ("left_wrist", ("left_hand",)),
    ("right_wrist", ("right_hand",)),
)


@dataclass(frozen=True)
class Skeleton:
    """One tracked skeleton with canonical joint names, in the tracker (operator) frame.

    Attributes:
        stamp_s: capture time [s].
        joints_m: canonical name -> position, shape (3,) [m].
        confidence: canonical name -> tracking confidence in [0, 1].
        lost: joints the tracker reported with a non-finite position (NaN, inf), left out of
            ``joints_m``: lost tracking of that joint, counted by the readers.
    """

    stamp_s: float
    joints_m: Mapping[str, np.ndarray]
    confidence: Mapping[str, float]
    lost: tuple[str, ...] = ()

    def position(self, joint: str) -> np.ndarray:
        """Position of ``joint`` [m]; raises SkillError naming the joints present if absent."""
        if joint not in self.joints_m:
            raise SkillError(f"skeleton has no joint '{joint}'; joints: {sorted(self.joints_m)}")
        return self.joints_m[joint]

    def min_confidence(self, joints: tuple[str, ...]) -> float:
        """Lowest confidence among ``joints``; 0 for a joint that is missing."""
        joints_m, confidence = self.joints_m, self.confidence
        return min([confidence.get(j, 0.0) if j in joints_m else 0.0 for j in joints])


def tracker_table(tracker: str) -> Mapping[str, str]:
    """The name table of a tracker kind (``canonical``, ``kinect``, ``mediapipe``)."""
    if tracker not in JOINT_TABLES:
        raise SkillError(f"unknown tracker '{tracker}'; known: {', '.join(sorted(JOINT_TABLES))}")
    return JOINT_TABLES[tracker]


def canonical_skeleton(
    stamp_s: float,
    joints_m: Mapping[str, np.ndarray],
    confidence: Mapping[str, float] | None = None,
    tracker: str = "canonical",
) -> Skeleton:
    """Map a tracker's joints to canonical names and derive the joints it lacks.

    Joints the table does not name are dropped (readers check names at load time, see
    ``unknown_joint_names``). A joint whose position is not finite (NaN, inf: the tracker lost
    it) is left out and listed in ``Skeleton.lost``. Derived joints (pelvis, neck, hands from
    wrists) get the mean position and the lowest confidence of the joints they come from.

    Args:
        stamp_s: capture time [s].
        joints_m: tracker joint name -> position (3,) [m].
        confidence: tracker joint name -> confidence in [0, 1]; missing entries count as 1.
        tracker: which name table to use.
    """
    table = tracker_table(tracker)
    conf_in = confidence or {}
    if not np.isfinite(stamp_s):
        raise SkillError(f"frame time must be finite, got {stamp_s}")
    joints: dict[str, np.ndarray] = {}
    conf: dict[str, float] = {}
    lost: list[str] = []
    for raw, position in joints_m.items():
        name = table.get(raw)
        if name is None:
            continue
        p = np.asarray(position, dtype=float).reshape(-1)
        if p.shape != (3,):
            raise SkillError(f"joint '{raw}' position must have 3 values, got {p.shape[0]}")
        if not np.isfinite(p).all():
            lost.append(name)
            continue
        c = float(conf_in.get(raw, 1.0))
        joints[name] = p
        conf[name] = min(max(c, 0.0), 1.0) if math.isfinite(c) else 0.0
    for name, parts in _DERIVED:
        if name in joints or not all(p in joints for p in parts):
            continue
        joints[name] = np.mean([joints[p] for p in parts], axis=0)
        conf[name] = min(conf[p] for p in parts)
    return Skeleton(stamp_s, joints, conf, tuple(lost))


def unknown_joint_names(names: Iterable[str], tracker: str) -> list[str]:
    """The names a tracker does not report, sorted (empty when all are known)."""
    tracker_table(tracker)
    return sorted({n for n in names if n not in KNOWN_NAMES[tracker]})


def guess_tracker(names: Iterable[str]) -> str | None:
    """The tracker that reports the most of ``names`` (None if none reports any)."""
    wanted = set(names)
    best = max(KNOWN_NAMES, key=lambda k: len(wanted & KNOWN_NAMES[k]))
    return best if wanted & KNOWN_NAMES[best] else None
