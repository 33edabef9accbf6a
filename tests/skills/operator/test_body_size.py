"""The body-size estimator's running medians are numpy's medians of the same window."""

from __future__ import annotations

from collections import deque

import numpy as np

from skills.operator.body_size import STRIDE, BodySizeEstimator, measure_segments
from skills.operator.skeleton import CANONICAL_JOINTS, Skeleton

_SIZE = ("shoulder_width_m", "leg_length_m", "arm_length_m")


def _frame(rng: np.random.Generator, t_s: float, quantum_m: float) -> Skeleton:
    """A T-pose-like frame: joints jittered on a grid of ``quantum_m`` (repeated lengths)."""
    base = {
        "left_shoulder": (0.18, 0.0, 1.45),
        "right_shoulder": (-0.18, 0.0, 1.45),
        "left_elbow": (0.46, 0.0, 1.45),
        "right_elbow": (-0.46, 0.0, 1.45),
        "left_wrist": (0.73, 0.0, 1.45),
        "right_wrist": (-0.73, 0.0, 1.45),
        "left_hip": (0.1, 0.0, 0.92),
        "right_hip": (-0.1, 0.0, 0.92),
        "left_knee": (0.1, 0.0, 0.5),
        "right_knee": (-0.1, 0.0, 0.5),
        "left_ankle": (0.1, 0.0, 0.08),
        "right_ankle": (-0.1, 0.0, 0.08),
    }
    joints = {n: np.array(p) + quantum_m * rng.integers(-3, 4, size=3) for n, p in base.items()}
    if rng.random() < 0.2:  # one side untracked now and then: that measure from one side only
        del joints["right_knee"]
    assert set(joints) <= set(CANONICAL_JOINTS)
    return Skeleton(t_s, joints, dict.fromkeys(joints, 1.0))


def test_running_medians_equal_numpy_medians_of_the_last_window() -> None:
    rng = np.random.default_rng(3)
    window, min_frames = 9, 4
    estimator = BodySizeEstimator(window=window, min_frames=min_frames)
    reference: dict[str, deque[float]] = {k: deque(maxlen=window) for k in _SIZE}
    measured = 0
    for i in range(400):
        sk = _frame(rng, i / 30.0, 0.004)
        if i % STRIDE == 0:
            measured += 1
            for name, value in measure_segments(sk).items():
                if value is not None:
                    reference[name].append(value)
        size = estimator.update(sk)
        for name in _SIZE:
            values = reference[name]
            want = float(np.median(values)) if len(values) >= min_frames else None
            if want is not None:
                assert getattr(size, name) == want, (i, name)
    assert measured > 100


def test_both_sides_are_averaged_as_numpy_averages_them() -> None:
    rng = np.random.default_rng(5)
    for i in range(200):
        sk = _frame(rng, 0.0, 0.003)
        m = measure_segments(sk)
        j = sk.joints_m
        legs = [
            float(np.linalg.norm(j[f"{s}_hip"] - j[f"{s}_knee"]))
            + float(np.linalg.norm(j[f"{s}_knee"] - j[f"{s}_ankle"]))
            for s in ("left", "right")
            if f"{s}_knee" in j
        ]
        assert m["leg_length_m"] == float(np.mean(legs)), i
