"""Gesture recogniser: each gesture fires once per occurrence and not on natural movements."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ambidex.errors import SkillError
from drivers.operator.gesture_events import to_skeleton
from drivers.operator.skeleton_timeline import ScriptedSkeletonSource, keyframe
from skills.operator.gestures import GestureParams, GestureRecogniser, compute_kick_geometry
from skills.operator.skeleton import Skeleton


def _run(keyframes, end_s: float, noise_m: float = 0.0, seed: int = 0, params=None):
    src = ScriptedSkeletonSource(keyframes, 30.0, noise_m, seed)
    rec = GestureRecogniser(params)
    fired = []
    for frame in src.read(end_s):
        fired += rec.update(to_skeleton(frame))
    return fired


def _hold(pose: str, t0: float, t1: float, ramp_s: float = 0.2):
    """Standing, then ``pose`` from t0 to t1 (ramping in and out), then standing."""
    return [
        keyframe(0.0, "standing"),
        keyframe(t0, "standing"),
        keyframe(t0 + ramp_s, pose),
        keyframe(t1, pose),
        keyframe(t1 + ramp_s, "standing"),
    ]


@settings(max_examples=25, deadline=None)
@given(
    hold_s=st.floats(0.15, 1.5),
    noise_m=st.floats(0.0, 0.01),
    seed=st.integers(0, 1000),
)
def test_scripted_kick_fires_exactly_once(hold_s, noise_m, seed):
    fired = _run(_hold("kick", 1.0, 1.2 + hold_s), 4.0, noise_m, seed)
    assert [d.gesture for d in fired] == ["kick"]
    assert fired[0].meanings == ("start", "exit")
    assert 1.0 < fired[0].stamp_s < 1.2 + hold_s + 0.2


def test_two_kicks_a_second_apart_fire_twice():
    ks = _hold("kick", 1.0, 1.4)
    ks += [keyframe(3.0, "standing"), keyframe(3.2, "kick"), keyframe(3.5, "kick")]
    ks += [keyframe(3.7, "standing")]
    fired = _run(ks, 5.0)
    assert [d.gesture for d in fired] == ["kick", "kick"]


def test_right_leg_kick_fires_nothing():
    assert _run(_hold("kick_right", 1.0, 1.6), 3.0) == []


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 1000), noise_m=st.floats(0.0, 0.01))
def test_standing_still_fires_nothing(seed, noise_m):
    assert _run([keyframe(0.0, "standing")], 10.0, noise_m, seed) == []


@settings(max_examples=10, deadline=None)
@given(step_s=st.floats(0.3, 0.8), seed=st.integers(0, 1000))
def test_walking_in_place_fires_nothing(step_s, seed):
    ks = []
    t = 0.0
    for k in range(12):
        ks.append(keyframe(t, "march_left" if k % 2 == 0 else "march_right"))
        t += step_s
    assert _run(ks, t, 0.005, seed) == []


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 1000), hold_s=st.floats(0.5, 2.0))
def test_reaching_fires_nothing(seed, hold_s):
    ks = [
        keyframe(0.0, "standing"),
        keyframe(0.5, "reach_forward"),
        keyframe(0.5 + hold_s, "reach_forward"),
    ]
    ks += [keyframe(1.0 + hold_s, "standing"), keyframe(1.5 + hold_s, "reach_right")]
    ks += [keyframe(1.5 + 2 * hold_s, "reach_right"), keyframe(2.0 + 2 * hold_s, "standing")]
    ks += [keyframe(2.5 + 2 * hold_s, "hold_box"), keyframe(3.0 + 2 * hold_s, "standing")]
    assert _run(ks, 4.0 + 2 * hold_s, 0.005, seed) == []


@settings(max_examples=20, deadline=None)
@given(hold_s=st.floats(0.0, 0.35))
def test_hands_together_shorter_than_debounce_fires_nothing(hold_s):
    # the ramps add up to ~0.1 s inside the enter threshold on top of the hold
    assert _run(_hold("hands_together", 1.0, 1.2 + hold_s, ramp_s=0.2), 3.0) == []


@settings(max_examples=20, deadline=None)
@given(hold_s=st.floats(0.6, 2.0))
def test_hands_together_longer_than_debounce_fires_once(hold_s):
    fired = _run(_hold("hands_together", 1.0, 1.2 + hold_s), 4.0)
    assert [d.gesture for d in fired] == ["hands_together"]
    assert fired[0].meanings == ("pause",)
    assert fired[0].stamp_s >= 1.0 + GestureParams().hands_together_hold_s


def test_hands_far_apart_fires_once_meaning_home_and_release():
    fired = _run(_hold("hands_apart", 1.0, 2.0), 3.0)
    assert [d.gesture for d in fired] == ["hands_apart"]
    assert fired[0].meanings == ("home", "release")


def test_lost_tracking_during_the_hold_drops_the_gesture():
    ks = _hold("hands_together", 1.0, 2.5)
    ks.insert(3, keyframe(1.45, "hands_together", lost=True))
    ks.insert(4, keyframe(1.55, "hands_together"))
    fired = _run(ks, 3.5)
    # without the gap it would fire at 1.7 s; after it the hold restarts at 1.55 s
    assert [d.gesture for d in fired] == ["hands_together"]
    assert fired[0].stamp_s >= 1.55 + 0.5 - 1e-9


def test_low_confidence_joints_are_not_used():
    ks = [keyframe(0.0, "standing"), keyframe(0.5, "kick", confidence=0.3)]
    ks += [keyframe(2.0, "kick", confidence=0.3), keyframe(2.3, "standing", confidence=0.3)]
    assert _run(ks, 3.0) == []


def test_confidence_is_the_lowest_joint_confidence_during_the_hold():
    ks = [keyframe(0.0, "standing", confidence=0.9), keyframe(0.2, "kick", confidence=0.7)]
    ks += [keyframe(1.0, "kick", confidence=0.7), keyframe(1.2, "standing", confidence=0.7)]
    fired = _run(ks, 2.0)
    assert len(fired) == 1
    assert 0.69 < fired[0].confidence <= 0.8


def test_recogniser_does_not_depend_on_the_tracker_frame():
    """A rotated and shifted tracker frame (e.g. Kinect's y-up) sees the same gestures."""
    src = ScriptedSkeletonSource([*_hold("kick", 1.0, 1.5), keyframe(3.0, "hands_together")], 30.0)
    R = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    rec = GestureRecogniser(GestureParams(up_operator=tuple(R @ np.array([0.0, 0.0, 1.0]))))
    fired = []
    for f in src.read(5.0):
        joints = {k: R @ v + np.array([0.3, -1.0, 2.5]) for k, v in f.joints_m.items()}
        fired += rec.update(Skeleton(f.stamp_s, joints, f.confidence))
    assert [d.gesture for d in fired] == ["kick", "hands_together"]


def test_inconsistent_thresholds_are_refused_naming_the_gesture():
    with pytest.raises(SkillError, match=r"hands_apart thresholds: exit threshold 1\.3"):
        GestureParams(hands_apart_exit=1.3)
    with pytest.raises(SkillError, match=r"max_frame_gap_s must be > 0"):
        GestureParams(max_frame_gap_s=0.0)
    with pytest.raises(SkillError, match="unknown gesture 'wave'; known: kick"):
        GestureParams().trigger("wave")


def _leaned(pose: str, angle_deg: float) -> dict[str, np.ndarray]:
    """A pose with the upper body pitched forward about the hip axis (a trunk lean)."""
    from drivers.operator.body_poses import pose as body_pose

    joints = body_pose(pose)
    hip_z = joints["pelvis"][2]
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    upper = ("head", "neck", "shoulder", "elbow", "wrist", "hand")
    for name, p in joints.items():
        if any(u in name for u in upper):
            joints[name] = R @ (p - np.array([0, 0, hip_z])) + np.array([0, 0, hip_z])
    return joints


@settings(max_examples=10, deadline=None)
@given(angle=st.floats(15.0, 60.0), seed=st.integers(0, 1000))
def test_leaning_the_trunk_forward_is_not_a_kick(angle, seed):
    """The issue's leaning firings: legs vertical, trunk 20-50 deg forward."""
    ks = [keyframe(0.0, "standing"), keyframe(1.0, "standing")]
    ks += [
        keyframe(1.5, "standing", _leaned("standing", angle)),
        keyframe(4.0, "standing", _leaned("standing", angle)),
    ]
    ks += [keyframe(4.5, "standing")]
    assert _run(ks, 6.0, 0.005, seed) == []


def test_a_kick_while_the_body_travels_is_not_a_kick():
    """A straight leg ahead while walking past at 1.2 m/s: the stance check refuses it."""
    src = ScriptedSkeletonSource(_hold("kick", 1.0, 1.6), 30.0)
    rec = GestureRecogniser()
    fired = []
    for f in src.read(3.0):
        shift = np.array([1.2 * f.stamp_s, 0.0, 0.0])
        fired += rec.update(
            Skeleton(f.stamp_s, {k: v + shift for k, v in f.joints_m.items()}, f.confidence)
        )
    assert fired == []


def test_jumping_with_one_leg_forward_is_not_a_kick():
    ks = _hold("kick", 1.0, 1.6)
    src = ScriptedSkeletonSource(ks, 30.0)
    rec = GestureRecogniser()
    fired = []
    for f in src.read(3.0):
        lift = np.array(
            [0.0, 0.0, 0.3 if 1.1 < f.stamp_s < 1.8 else 0.0]
        )  # both feet leave the floor
        fired += rec.update(
            Skeleton(f.stamp_s, {k: v + lift for k, v in f.joints_m.items()}, f.confidence)
        )
    assert fired == []


@pytest.mark.parametrize("scale", [0.7, 1.0, 1.25])
def test_gestures_scale_with_the_operators_body(scale):
    """A small and a tall operator make the same gestures; thresholds follow their size."""
    src = ScriptedSkeletonSource(
        [
            *_hold("hands_apart", 1.0, 2.0),
            keyframe(3.5, "standing"),
            *[keyframe(t + 3.5, p) for t, p in ((0.2, "kick"), (0.8, "kick"), (1.0, "standing"))],
            keyframe(5.5, "standing"),
            keyframe(5.7, "hands_together"),
            keyframe(6.7, "hands_together"),
            keyframe(6.9, "standing"),
        ],
        30.0,
    )
    rec = GestureRecogniser()
    fired = []
    for f in src.read(8.0):
        fired += rec.update(
            Skeleton(f.stamp_s, {k: scale * v for k, v in f.joints_m.items()}, f.confidence)
        )
    assert [d.gesture for d in fired] == ["hands_apart", "kick", "hands_together"]
    assert rec.body.shoulder_width_m == pytest.approx(0.36 * scale, rel=1e-6)
    # the old fixed 1.2 m threshold was out of reach for the small operator's 1.12 m spread
    if scale == 0.7:
        assert 0.7 * 1.60 < 1.2


def test_a_given_shoulder_width_fixes_the_body_size_and_a_t_pose_measures_it():
    from drivers.operator.body_poses import pose as body_pose
    from skills.operator.body_size import BodySize

    rec = GestureRecogniser(GestureParams(shoulder_width_m=0.30))
    assert rec.body.leg_length_m == pytest.approx(0.84 * 0.30 / 0.36)
    t_pose = BodySize.from_skeleton(Skeleton(0.0, body_pose("hands_apart"), {}))
    assert t_pose.shoulder_width_m == pytest.approx(0.36)
    assert t_pose.arm_span_m == pytest.approx(0.36 + 2 * (0.30 + 0.25), abs=0.01)


def test_non_finite_joints_are_counted_as_lost_and_never_crash():
    rec = GestureRecogniser()
    joints = {
        k: v.copy()
        for k, v in ScriptedSkeletonSource([keyframe(0.0, "standing")], 30.0)
        .read(0.0)[0]
        .joints_m.items()
    }
    joints["left_ankle"] = np.array([np.nan, 0.0, 0.1])
    joints["left_hand"] = np.array([np.inf, 0.0, 1.0])
    assert rec.update(Skeleton(0.0, joints, {})) == []
    assert rec.lost_frames == {"kick": 1, "hands_together": 1, "hands_apart": 1}


def test_a_recogniser_for_some_gestures_only_needs_their_joints():
    rec = GestureRecogniser(GestureParams(enabled=("hands_apart",)))
    src = ScriptedSkeletonSource(_hold("hands_apart", 1.0, 2.0), 30.0)
    fired = []
    for f in src.read(3.0):
        joints = {k: v for k, v in f.joints_m.items() if "ankle" not in k and "knee" not in k}
        fired += rec.update(Skeleton(f.stamp_s, joints, f.confidence))
    assert [d.gesture for d in fired] == ["hands_apart"]
    with pytest.raises(SkillError, match=r"unknown gesture\(s\) \['wave'\]"):
        GestureParams(enabled=("wave",))


def test_kick_geometry_on_floats_is_the_array_arithmetic_bit_for_bit():
    """The recogniser measures on floats; the measures are those of the numpy formulas."""
    rng = np.random.default_rng(4)
    names = ("left_hip", "right_hip", "left_knee", "left_ankle", "right_ankle")
    for i in range(2000):
        joints = {n: rng.normal(0.0, 0.5, 3) for n in names}
        up = rng.normal(0.0, 1.0, 3)
        up /= np.linalg.norm(up)
        sk = Skeleton(0.0, joints, dict.fromkeys(joints, 1.0))
        got = compute_kick_geometry(sk, up, 0.84)
        across = joints["left_hip"] - joints["right_hip"]
        facing = np.cross(across, up)
        facing = facing / np.linalg.norm(facing)
        hip, knee, ankle = joints["left_hip"], joints["left_knee"], joints["left_ankle"]
        limb = np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee)
        assert got is not None
        assert got.lift == float((ankle - joints["right_ankle"]) @ up) / 0.84, i
        assert got.reach == float((ankle - hip) @ facing) / 0.84, i
        assert got.straightness == np.linalg.norm(ankle - hip) / limb, i
