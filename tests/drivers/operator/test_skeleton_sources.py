"""Skeleton sources: scripted keyframes at the tracker rate, recorded JSON-lines and CSV files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ambidex.errors import DriverError
from drivers.interfaces import SkeletonFrame
from drivers.operator.body_poses import POSES
from drivers.operator.skeleton_file import (
    RecordedSkeletonSource,
    read_skeleton_file,
    write_skeleton_csv,
    write_skeleton_jsonl,
)
from drivers.operator.skeleton_timeline import ScriptedSkeletonSource, keyframe


def test_scripted_source_interpolates_keyframes_at_the_tracker_rate():
    src = ScriptedSkeletonSource(
        [
            keyframe(0.0, joints={"left_hand": [0, 0, 1]}),
            keyframe(1.0, joints={"left_hand": [1, 0, 1]}),
        ],
        rate_hz=30.0,
    )
    first = src.read(0.5)
    assert [f.stamp_s for f in first] == pytest.approx([k / 30 for k in range(16)])
    np.testing.assert_allclose(first[-1].joints_m["left_hand"], [0.5, 0, 1], atol=1e-12)
    later = src.read(2.0)
    assert later[0].stamp_s == pytest.approx(16 / 30)
    np.testing.assert_allclose(later[-1].joints_m["left_hand"], [1, 0, 1])  # held after the end
    assert src.read(2.0) == []


def test_lost_keyframe_produces_no_frames_until_the_next():
    src = ScriptedSkeletonSource([keyframe(0.0), keyframe(1.0, lost=True), keyframe(2.0)], 10.0)
    stamps = [round(f.stamp_s, 6) for f in src.read(3.0)]
    assert 0.9 in stamps and 2.0 in stamps
    assert not any(1.0 <= s < 2.0 for s in stamps)


def test_noise_is_seeded_and_independent_of_how_often_it_is_read():
    def run(step):
        src = ScriptedSkeletonSource([keyframe(0.0)], 30.0, noise_m=0.01, seed=5)
        out = []
        t = 0.0
        while t < 2.0:
            t += step
            out += src.read(t)
        return np.array([f.joints_m["head"] for f in out if f.stamp_s <= 1.9])

    np.testing.assert_array_equal(run(0.01), run(0.25))


def test_noisy_frames_are_the_noise_free_frame_plus_draws_in_joint_name_order():
    """Noise: one draw of (joints, 3) per frame, added to the joints sorted by name (the order
    the recordings of the seeded runs were made with); confidences as the noise-free frame's."""
    frames = [
        keyframe(0.0),
        keyframe(0.5, "kick", confidence=0.6),
        keyframe(1.0, lost=True),
        keyframe(1.2),
    ]
    noisy = ScriptedSkeletonSource(frames, 30.0, noise_m=0.01, seed=3)
    clean = ScriptedSkeletonSource(frames, 30.0)
    rng = np.random.default_rng(3)
    got = noisy.read(2.0)
    assert len(got) > 40
    for frame in got:
        ref = clean.frame_at(frame.stamp_s)
        assert ref is not None
        names = sorted(ref.joints_m)
        want = np.array([ref.joints_m[n] for n in names]) + rng.normal(0.0, 0.01, (len(names), 3))
        assert list(frame.joints_m) == names
        assert np.array_equal(np.array([frame.joints_m[n] for n in names]), want)
        assert frame.confidence == ref.confidence


def test_unknown_pose_and_joint_are_named():
    with pytest.raises(DriverError, match="unknown body pose 'dab'; known poses:"):
        keyframe(0.0, "dab")
    with pytest.raises(DriverError, match="unknown joint 'tail'"):
        keyframe(0.0, joints={"tail": [0, 0, 0]})


def _frames() -> list[SkeletonFrame]:
    src = ScriptedSkeletonSource([keyframe(0.0), keyframe(1.0, "kick")], 30.0, 0.01, 1)
    return src.read(1.0)


@pytest.mark.parametrize("suffix", [".jsonl", ".csv"])
def test_recorded_files_round_trip(tmp_path: Path, suffix: str):
    frames = _frames()
    path = tmp_path / f"rec{suffix}"
    (write_skeleton_jsonl if suffix == ".jsonl" else write_skeleton_csv)(path, frames)
    back = read_skeleton_file(path)
    assert len(back) == len(frames)
    for a, b in zip(frames, back, strict=True):
        assert a.stamp_s == b.stamp_s
        for name in POSES["standing"]:
            np.testing.assert_array_equal(a.joints_m[name], b.joints_m[name])


def test_kinect_named_file_maps_to_canonical_joints(tmp_path: Path):
    path = tmp_path / "kinect.jsonl"
    path.write_text(
        '{"format": "ambidex-skeleton", "version": 1, "tracker": "kinect"}\n'
        '{"t": 5.0, "joints": {"HandLeft": [0.1, 0.2, 0.3], "HandRight": [0.1, -0.2, 0.3]},'
        ' "confidence": {"HandLeft": 0.5}}\n'
        '{"t": 5.1, "joints": {}}\n'
    )
    frames = read_skeleton_file(path)
    assert len(frames) == 1
    assert frames[0].confidence == {
        "left_hand": 0.5,
        "right_hand": 1.0,
        "left_wrist": 0.5,
        "right_wrist": 1.0,
    }
    csv = tmp_path / "kinect.csv"
    csv.write_text(
        "# tracker: kinect\nt,HandLeft_x,HandLeft_y,HandLeft_z\n5.0,0.1,0.2,0.3\n5.1,,,\n"
    )
    frames = read_skeleton_file(csv)
    np.testing.assert_array_equal(frames[0].joints_m["left_hand"], [0.1, 0.2, 0.3])
    assert len(frames) == 1


def test_recorded_source_replays_on_the_run_clock(tmp_path: Path):
    path = tmp_path / "rec.jsonl"
    write_skeleton_jsonl(
        path,
        [SkeletonFrame(100.0 + k / 10, {"head": np.zeros(3)}, {"head": 1.0}) for k in range(10)],
    )
    src = RecordedSkeletonSource.from_file(path, start_s=2.0)
    assert src.read(1.9) == []
    got = src.read(2.25)
    assert [f.stamp_s for f in got] == pytest.approx([2.0, 2.1, 2.2])
    assert len(src.read(10.0)) == 7


def test_malformed_file_errors_carry_the_line(tmp_path: Path):
    path = tmp_path / "bad.jsonl"
    path.write_text('{"t": 0, "joints": {}}\n{"joints": {"head": [0, 0, 0]}}\n')
    with pytest.raises(DriverError, match=r"bad.jsonl:2: frame has no 't'"):
        read_skeleton_file(path)
    path.write_text('{"t": 0, "joints": {"head": [0, 0]}}\n')
    with pytest.raises(DriverError, match=r"bad.jsonl:1: joint 'head' position must have 3 values"):
        read_skeleton_file(path)
    with pytest.raises(DriverError, match="unknown skeleton file type"):
        read_skeleton_file(tmp_path / "x.txt")
