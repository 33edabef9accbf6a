"""``PlanInterpolator.sample_ahead`` (one compiled call) against ``PlanInterpolator.at``."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ambidex.errors import SkillError
from skills.planning.sampled_plan import PlanInterpolator


def _plan(stamps: np.ndarray, k: int, seed: int) -> PlanInterpolator:
    """k frames turning and moving at random (up to ~0.5 rad between samples, some still)."""
    rng = np.random.default_rng(seed)
    m = stamps.size
    poses = np.zeros((m, k, 4, 4))
    turns = rng.normal(size=(m, k, 3)) * rng.uniform(0, 0.5, size=(m, k, 1))
    turns[m // 3 : m // 3 + 5] = 0.0  # still stretches: the small-angle branch
    R = Rotation.from_rotvec(np.cumsum(turns, axis=0).reshape(-1, 3)).as_matrix()
    poses[:, :, :3, :3] = R.reshape(m, k, 3, 3)
    poses[:, :, :3, 3] = np.cumsum(rng.normal(size=(m, k, 3)), axis=0) * 0.01
    poses[:, :, 3, 3] = 1.0
    return PlanInterpolator(stamps, poses, rng.normal(size=(m, k, 3)))


@pytest.mark.parametrize("uniform", [True, False])
def test_sample_ahead_gives_at_to_the_bit_across_blocks_up_to_the_end(uniform: bool) -> None:
    m = 400  # four blocks of rotation vectors
    stamps = np.arange(m) * 1e-3
    if not uniform:
        stamps = np.cumsum(np.r_[0.0, np.random.default_rng(3).uniform(5e-4, 2e-3, m - 1)])
    plan = _plan(stamps, 2, seed=1)
    t0 = 12.345
    times = t0 + np.r_[-0.002, 0.0, np.linspace(1e-5, plan.duration_s * 1.02, 700)]
    for frame in (0, 1):
        poses, velocities = plan.sample_ahead(times, t0, frame)
        elapsed = [t - t0 for t in times.tolist()]
        expected = [plan.at(e) for e in elapsed if not plan.finished(e)]
        assert 0 < poses.shape[0] == len(expected) < times.size
        for n, (T, v) in enumerate(expected):
            assert poses[n].tobytes() == T[frame].tobytes(), n
            assert velocities[n].tobytes() == v[frame].tobytes(), n


def test_sample_ahead_at_or_past_the_end_gives_no_rows_and_checks_the_frame() -> None:
    plan = _plan(np.arange(10) * 1e-3, 1, seed=2)
    end = plan.duration_s
    poses, velocities = plan.sample_ahead(np.array([end, end + 1e-3]), 0.0)
    assert poses.shape == (0, 4, 4) and velocities.shape == (0, 3)
    with pytest.raises(SkillError, match="frame 1 of 1"):
        plan.sample_ahead(np.array([0.0]), 0.0, frame=1)
