"""The box-pose commander on floats gives the bits of its formulas on numpy arrays.

``_ArrayCommander`` below is the commander as it was written on 3-vectors and 4x4 arrays (numpy
norms, ``np.clip``, ``rotation_vector`` and ``matrix_from_rotation_vector``); the shipped one
computes the same operations on floats and must give the same commands, bit for bit, on random
walks of the hands that clamp, rate-limit, lose tracking and pass through vertical rays.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skills.control.orientation import matrix_from_rotation_vector, rotation_vector
from skills.operator.box_pose import (
    BoxPoseCommander,
    BoxPoseParams,
    _clip,
    _rotation_vector,
    compute_box_pose_operator,
)
from skills.operator.vec3 import norm

_X, _Y = np.eye(3)[0], np.eye(3)[1]


class _ArrayCommander:
    """The array formulas (the reference; the commander's ``update`` before it ran on floats)."""

    def __init__(self, params: BoxPoseParams) -> None:
        self.params = params
        self.last: tuple[float, np.ndarray] | None = None
        self._z = params.up_operator / np.linalg.norm(params.up_operator)
        self._up = params.up_operator / norm(params.up_operator)

    def update(self, stamp_s, left, right, confidence):
        p = self.params
        if (
            left is None
            or right is None
            or not (np.isfinite(left).all() and np.isfinite(right).all())
            or not math.isfinite(stamp_s)
            or not confidence >= p.min_hand_confidence
        ):
            return None
        ray = np.subtract(left, right)
        distance = norm(ray)
        if distance < p.min_hand_distance_m:
            return None
        ray = ray / distance
        z_ref = next(
            c for c in (self._up, self._z, _X, _Y) if abs(float(ray @ c)) <= p.max_ray_up_cos
        )
        T_op = compute_box_pose_operator(left, right, z_ref)
        self._z = T_op[:3, 2].copy()
        target = np.eye(4)
        target[:3, :3] = p.R_world_operator @ T_op[:3, :3]
        target[:3, 3] = p.offset_m + p.scale * (p.R_world_operator @ T_op[:3, 3])
        clipped = np.clip(target[:3, 3], p.workspace_min_m, p.workspace_max_m)
        clamped = bool((clipped != target[:3, 3]).any())
        target[:3, 3] = clipped
        limited = False
        if self.last is not None:
            dt = min(max(stamp_s - self.last[0], 0.0), p.max_step_dt_s)
            target, limited = _array_rate_limit(
                self.last[1], target, p.max_speed_m_s * dt, p.max_angular_speed_rad_s * dt
            )
        self.last = (stamp_s, target)
        return target, clamped, limited


def _array_rate_limit(T_from, T_to, max_step_m, max_step_rad):
    T = np.array(T_to, dtype=float)
    limited = False
    dp = T_to[:3, 3] - T_from[:3, 3]
    dist = norm(dp)
    if dist > max_step_m:
        T[:3, 3] = T_from[:3, 3] + dp * (max_step_m / dist)
        limited = True
    rotvec = rotation_vector(T_from[:3, :3].T @ T_to[:3, :3])
    angle = norm(rotvec)
    if angle > max_step_rad:
        step = matrix_from_rotation_vector(rotvec * (max_step_rad / angle))
        T[:3, :3] = T_from[:3, :3] @ step
        limited = True
    return T, limited


@pytest.mark.parametrize("seed", range(6))
def test_the_float_commander_gives_the_bits_of_the_array_formulas(seed):
    rng = np.random.default_rng(seed)
    up = rng.standard_normal(3) if seed % 2 else np.array([0.0, 0.0, 1.0])
    params = BoxPoseParams(
        scale=float(rng.uniform(0.5, 2.0)),
        R_world_operator=Rotation.random(random_state=seed).as_matrix(),
        offset_m=rng.uniform(-0.5, 0.5, 3),
        up_operator=up,
        workspace_min_m=np.array([-0.4, -0.4, 0.0]),
        workspace_max_m=np.array([0.4, 0.4, 0.8]),
        max_speed_m_s=0.25,
        max_angular_speed_rad_s=0.5,
    )
    shipped, reference = BoxPoseCommander(params), _ArrayCommander(params)
    centre, ray = rng.uniform(-0.3, 0.3, 3), np.array([0.0, 0.4, 0.0])
    kinds = {"fresh": 0, "clamped": 0, "limited": 0, "held": 0}
    for k in range(400):
        stamp = k / 30.0
        centre = centre + rng.normal(0.0, 0.03, 3)
        ray = ray + rng.normal(0.0, 0.05, 3)
        if k % 97 == 50:
            ray = np.array([0.0, 0.0, 0.3])  # vertical: the roll reference falls back
        left, right = centre + 0.5 * ray, centre - 0.5 * ray
        if k % 41 == 7:
            left = np.array([np.nan, 0.0, 0.0])
        confidence = 0.2 if k % 53 == 3 else 0.9
        expected = reference.update(stamp, left, right, confidence)
        got = shipped.update(stamp, left, right, confidence)
        if expected is None:
            assert got is None or not got.fresh
            kinds["held"] += 1
            continue
        T, clamped, limited = expected
        assert got is not None and got.fresh
        assert got.T_world_box.tobytes() == T.tobytes(), f"frame {k}"
        assert (got.clamped, got.rate_limited) == (clamped, limited), f"frame {k}"
        kinds["fresh"] += 1
        kinds["clamped"] += clamped
        kinds["limited"] += limited
    assert min(kinds.values()) > 0, kinds  # every branch was taken


def test_clip_picks_as_numpy_does_between_signed_zeros_and_keeps_nan():
    values = (-0.0, 0.0, -1.0, 1.0, 0.5, math.nan)
    for v in values:
        for lo in (-0.0, 0.0, -1.0):
            for hi in (-0.0, 0.0, 1.0):
                if lo > hi:
                    continue
                expected = float(np.clip(np.array([v]), np.array([lo]), np.array([hi]))[0])
                got = _clip(v, lo, hi)
                assert np.array(got).tobytes() == np.array(expected).tobytes(), (v, lo, hi)


def test_rotation_vector_on_floats_is_the_array_one():
    rotations = Rotation.random(2000, random_state=7).as_matrix()
    near_identity = [matrix_from_rotation_vector(np.full(3, 10.0**-e)) for e in range(3, 15)]
    for R in [*rotations, *near_identity, np.eye(3)]:
        expected = rotation_vector(R)
        assert np.array(_rotation_vector(R.tolist())).tobytes() == expected.tobytes()
