"""Skeleton name tables: Kinect and MediaPipe joints map to canonical names."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.operator.skeleton import (
    CANONICAL_JOINTS,
    KINECT_V2_NAMES,
    MEDIAPIPE_POSE_LANDMARKS,
    MEDIAPIPE_POSE_NAMES,
    canonical_skeleton,
)


def test_kinect_table_covers_every_canonical_joint():
    assert set(KINECT_V2_NAMES.values()) == set(CANONICAL_JOINTS)


def test_kinect_names_map_with_their_confidence():
    sk = canonical_skeleton(
        1.0, {"HandLeft": [0.1, 0.2, 0.3], "Foo": [0, 0, 0]}, {"HandLeft": 0.5}, "kinect"
    )
    np.testing.assert_array_equal(sk.position("left_hand"), [0.1, 0.2, 0.3])
    assert sk.confidence["left_hand"] == 0.5
    assert "Foo" not in sk.joints_m


def test_mediapipe_landmarks_give_every_canonical_joint_after_derivation():
    assert set(MEDIAPIPE_POSE_NAMES) <= set(MEDIAPIPE_POSE_LANDMARKS)
    rng = np.random.default_rng(0)
    raw = {name: rng.normal(size=3) for name in MEDIAPIPE_POSE_LANDMARKS}
    conf = {name: 0.9 for name in MEDIAPIPE_POSE_LANDMARKS} | {"left_hip": 0.6}
    sk = canonical_skeleton(0.0, raw, conf, "mediapipe")
    assert set(sk.joints_m) == set(CANONICAL_JOINTS)
    np.testing.assert_allclose(sk.position("pelvis"), (raw["left_hip"] + raw["right_hip"]) / 2)
    np.testing.assert_array_equal(sk.position("left_hand"), raw["left_wrist"])
    assert sk.confidence["pelvis"] == pytest.approx(0.6)


def test_missing_joint_and_unknown_tracker_are_named():
    sk = canonical_skeleton(0.0, {"left_hand": [0, 0, 0]})
    with pytest.raises(SkillError, match="no joint 'right_hand'"):
        sk.position("right_hand")
    with pytest.raises(SkillError, match="unknown tracker 'vicon'; known: canonical, kinect"):
        canonical_skeleton(0.0, {}, tracker="vicon")
    assert sk.min_confidence(("left_hand", "right_hand")) == 0.0
