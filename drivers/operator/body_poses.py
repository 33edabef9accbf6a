"""Named whole-body poses of a standing operator, for scripted skeleton timelines.

Operator frame: origin on the floor between the feet, x forward (the way the person faces),
y to the person's left, z up; positions of the canonical joints in metres for an adult of about
1.75 m (thigh and shank 0.42 m each, upper arm 0.30 m, forearm 0.25 m).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ambidex.errors import DriverError

Vec3 = tuple[float, float, float]


def _swap_sides(pose: Mapping[str, Vec3]) -> dict[str, Vec3]:
    """The pose with its left and right joints exchanged (mirrored in the sagittal plane)."""
    out = dict(pose)
    for name, (x, y, z) in pose.items():
        for side, other in (("left_", "right_"), ("right_", "left_")):
            if name.startswith(side):
                out[other + name.removeprefix(side)] = (x, -y, z)
    return out


def _mirror(left: Mapping[str, Vec3]) -> dict[str, Vec3]:
    """Left-side joints completed with their mirror images on the right."""
    right = {k: v for k, v in _swap_sides(left).items() if k.startswith("right_")}
    return {**left, **right}


def _vec(v: np.ndarray) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


_TRUNK = {"head": (0.0, 0.0, 1.62), "neck": (0.0, 0.0, 1.45), "pelvis": (0.0, 0.0, 0.95)}
_LEGS = {
    "left_hip": (0.0, 0.10, 0.92),
    "left_knee": (0.0, 0.10, 0.50),
    "left_ankle": (0.0, 0.10, 0.08),
    "left_foot": (0.12, 0.10, 0.02),
}
_ARMS_DOWN = {
    "left_shoulder": (0.0, 0.18, 1.42),
    "left_elbow": (0.0, 0.20, 1.12),
    "left_wrist": (0.0, 0.20, 0.87),
    "left_hand": (0.0, 0.20, 0.80),
}

STANDING: dict[str, Vec3] = _mirror({**_TRUNK, **_LEGS, **_ARMS_DOWN})


def _kick() -> dict[str, Vec3]:
    """Left leg swung 50 deg forward with the knee straight."""
    pose = dict(STANDING)
    hip = np.array(pose["left_hip"])
    d = np.array([np.sin(np.radians(50.0)), 0.0, -np.cos(np.radians(50.0))])
    pose["left_knee"] = _vec(hip + 0.42 * d)
    pose["left_ankle"] = _vec(hip + 0.84 * d)
    pose["left_foot"] = _vec(hip + 0.84 * d + np.array([0.06, 0.0, 0.06]))
    return pose


def _march() -> dict[str, Vec3]:
    """Left thigh raised 60 deg with the shank hanging (walking in place)."""
    pose = dict(STANDING)
    hip = np.array(pose["left_hip"])
    knee = hip + 0.42 * np.array([np.sin(np.radians(60.0)), 0.0, -np.cos(np.radians(60.0))])
    pose["left_knee"] = _vec(knee)
    pose["left_ankle"] = _vec(knee + np.array([0.0, 0.0, -0.42]))
    pose["left_foot"] = _vec(knee + np.array([0.12, 0.0, -0.48]))
    return pose


POSES: Mapping[str, Mapping[str, Vec3]] = {
    "standing": STANDING,
    "kick": _kick(),
    "kick_right": _swap_sides(_kick()),
    "march_left": _march(),
    "march_right": _swap_sides(_march()),
    "reach_forward": {
        **STANDING,
        "right_elbow": (0.28, -0.20, 1.38),
        "right_wrist": (0.52, -0.20, 1.33),
        "right_hand": (0.60, -0.20, 1.32),
    },
    "hands_together": {
        **STANDING,
        **_mirror(
            {
                "left_elbow": (0.15, 0.22, 1.15),
                "left_wrist": (0.32, 0.05, 1.17),
                "left_hand": (0.36, 0.03, 1.18),
            }
        ),
    },
    "hands_apart": {
        **STANDING,
        **_mirror(
            {
                "left_elbow": (0.0, 0.48, 1.42),
                "left_wrist": (0.0, 0.73, 1.42),
                "left_hand": (0.0, 0.80, 1.42),
            }
        ),
    },
    "hold_box": {
        **STANDING,
        **_mirror(
            {
                "left_elbow": (0.15, 0.26, 1.15),
                "left_wrist": (0.36, 0.22, 1.12),
                "left_hand": (0.42, 0.20, 1.12),
            }
        ),
    },
    "reach_right": {
        **STANDING,
        **_mirror(
            {
                "left_elbow": (0.0, 0.20, 1.12),
                "left_wrist": (0.0, 0.20, 0.87),
                "left_hand": (0.0, 0.20, 0.80),
            }
        ),
        "right_elbow": (0.0, -0.50, 1.42),
        "right_wrist": (0.0, -0.78, 1.42),
        "right_hand": (0.0, -0.85, 1.42),
    },
}
"""Pose name -> canonical joint -> position [m] in the operator frame."""


def pose(name: str) -> dict[str, np.ndarray]:
    """A copy of a named pose as arrays; raises DriverError listing the names if unknown."""
    if name not in POSES:
        raise DriverError(f"unknown body pose '{name}'; known poses: {', '.join(sorted(POSES))}")
    return {j: np.array(p, dtype=float) for j, p in POSES[name].items()}
