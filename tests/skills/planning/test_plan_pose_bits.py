"""The plans' per-tick poses and velocities are the array formulas' floats, to the bit.

The servo leaves ask a plan for its pose twice a tick; ``pose_at`` takes the translation on
floats and builds the rotation once for a pure translation. The references below are the array
formulas the plans used before (``np.eye`` + ``R0 @ exp(s r)`` + ``p0 + s dp``, or the table's
linear interpolation): recordings depend on every bit of them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skills.control.orientation import matrix_from_rotation_vector, rotation_vector
from skills.planning.human_like import TABLE_DT_S, HumanLikePlanner, MinimumJerkPlan, minimum_jerk


def _reference_pose(T0: np.ndarray, T1: np.ndarray, duration_s: float, t_s: float) -> np.ndarray:
    """The array formula: ``R0 exp(s r)`` and ``p0 + s (p1 - p0)`` in a fresh ``np.eye(4)``."""
    p0 = np.array(T0, dtype=float)[:3, 3]
    dp = np.array(T1, dtype=float)[:3, 3] - p0
    R0 = np.array(T0, dtype=float)[:3, :3]
    r = rotation_vector(R0.T @ np.asarray(T1, dtype=float)[:3, :3])
    s = minimum_jerk(t_s / duration_s)
    T = np.eye(4)
    T[:3, :3] = R0 @ matrix_from_rotation_vector(s * r)
    T[:3, 3] = p0 + s * dp
    return T


def _reference_velocity(
    T0: np.ndarray, T1: np.ndarray, duration_s: float, t_s: float
) -> np.ndarray:
    """``30 u^2 (1 - u)^2 / T`` times ``p1 - p0`` on arrays, zero outside (0, 1)."""
    dp = np.array(T1, dtype=float)[:3, 3] - np.array(T0, dtype=float)[:3, 3]
    u = t_s / duration_s
    if u <= 0.0 or u >= 1.0:
        return np.zeros(3)
    return np.asarray(30.0 * u**2 * (1.0 - u) ** 2 / duration_s * dp)


def _plans(rng: np.random.Generator, n: int) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Random plans: pure translations (as the hybrid leaves build them), rotations, rotations
    below Rodrigues' small-angle threshold, and a start rotation with signed zeros."""
    out = []
    for i in range(n):
        T0 = np.eye(4)
        T0[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
        T0[:3, 3] = rng.normal(size=3)
        T1 = T0.copy()
        kind = i % 4
        if kind == 0:
            T1[:3, 3] += 0.1 * rng.normal(size=3)
        elif kind == 1:
            T1[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
            T1[:3, 3] = rng.normal(size=3)
        elif kind == 2:
            T1[:3, :3] = T0[:3, :3] @ Rotation.from_rotvec(1e-13 * rng.normal(size=3)).as_matrix()
        else:
            T0[:3, :3] = np.array([[1.0, -0.0, 0.0], [0.0, 1.0, -0.0], [-0.0, 0.0, 1.0]])
            T1 = T0.copy()
            T1[2, 3] += 0.05
        out.append((T0, T1, float(rng.uniform(0.1, 5.0))))
    return out


def _times(rng: np.random.Generator, duration_s: float) -> list[float]:
    return [
        *rng.uniform(-0.5, duration_s + 0.5, size=25).tolist(),
        0.0,
        -0.0,
        duration_s,
        1e-300,
        math.inf,
        -math.inf,
        math.nan,
    ]


@pytest.mark.parametrize("seed", [0, 1])
def test_pose_and_velocity_are_the_array_formula_to_the_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for T0, T1, d in _plans(rng, 100):
        plan = MinimumJerkPlan(T0, T1, d)
        for t in _times(rng, d):
            got, want = plan.pose_at(t), _reference_pose(T0, T1, d, t)
            assert got.dtype == want.dtype and got.shape == want.shape
            assert got.tobytes() == want.tobytes(), (T0, T1, d, t)
            v_got, v_want = plan.velocity_at(t), _reference_velocity(T0, T1, d, t)
            assert v_got.tobytes() == v_want.tobytes(), (T0, T1, d, t)


def test_a_pure_translation_keeps_the_start_rotation_and_each_pose_is_a_new_array() -> None:
    T0 = np.eye(4)
    T0[:3, :3] = Rotation.from_rotvec([0.3, -0.2, 0.1]).as_matrix()
    T1 = T0.copy()
    T1[:3, 3] += (0.0, 0.0, 0.08)
    plan = MinimumJerkPlan(T0, T1, 2.0)
    a = plan.pose_at(1.0)
    a[2, 3] = 99.0  # the hybrid leaves edit the pose they get (the landing height)
    b = plan.pose_at(1.0)
    assert b[2, 3] == T0[2, 3] + 0.5 * 0.08
    np.testing.assert_allclose(b[:3, :3], T0[:3, :3], atol=1e-15)
    assert b.flags.writeable and a is not b


def _reference_human_like_pose(T0: np.ndarray, T1: np.ndarray, d: float, t_s: float) -> np.ndarray:
    """HumanLikePlan's table formula on arrays (the plan's own weights: same planner)."""
    plan = HumanLikePlanner().plan(T0, T1, d)
    n = max(2, int(np.ceil(d / TABLE_DT_S)) + 1)
    table = plan.axis_values(np.linspace(0.0, d, n), 0).T.copy()
    R0 = np.array(np.asarray(T0)[:3, :3], dtype=float)
    r = rotation_vector(R0.T @ np.asarray(T1, dtype=float)[:3, :3])
    s = min(max(t_s / d, 0.0), 1.0)
    u = s * (table.shape[0] - 1)
    k = min(int(u), table.shape[0] - 2)
    a = u - k
    T = np.eye(4)
    T[:3, 3] = (1.0 - a) * table[k] + a * table[k + 1]
    s = 10 * s**3 - 15 * s**4 + 6 * s**5
    T[:3, :3] = R0 @ matrix_from_rotation_vector(s * r)
    return T


def test_human_like_pose_is_the_table_formula_to_the_bit() -> None:
    rng = np.random.default_rng(2)
    for T0, T1, d in _plans(rng, 12):
        plan = HumanLikePlanner().plan(T0, T1, d)
        for t in _times(rng, d)[:-1]:  # (NaN: int(NaN) raises in both)
            got, want = plan.pose_at(t), _reference_human_like_pose(T0, T1, d, t)
            assert got.tobytes() == want.tobytes(), (T0, T1, d, t)
