"""Step-halving correction along the approach axis, as the paper describes it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ambidex.errors import SkillError
from skills.operator.emg_correction import ApproachCorrection, CorrectionParams, offset_along_axis


def test_paper_sequence_5cm_steps_halved_at_each_reversal():
    c = ApproachCorrection(CorrectionParams(min_step_m=0.001, min_offset_m=-1, max_offset_m=1))
    got = [c.apply(d) for d in (+1, +1, -1, -1, +1, -1)]
    assert [s.step_m for s in got] == pytest.approx([0.05, 0.05, 0.025, 0.025, 0.0125, 0.00625])
    assert [s.reversed for s in got] == [False, False, True, False, True, True]
    assert got[-1].offset_m == pytest.approx(0.05 + 0.05 - 0.025 - 0.025 + 0.0125 - 0.00625)


@given(st.lists(st.sampled_from([-1, 1]), max_size=40))
def test_step_is_5cm_over_two_to_the_number_of_reversals(directions):
    params = CorrectionParams(min_step_m=0.05 / 2**41, min_offset_m=-10, max_offset_m=10)
    c = ApproachCorrection(params)
    reversals, offset = 0, 0.0
    for k, d in enumerate(directions):
        if k and d != directions[k - 1]:
            reversals += 1
        step = c.apply(d)
        offset += d * 0.05 / 2**reversals
        assert step.step_m == pytest.approx(0.05 / 2**reversals)
        assert step.offset_m == pytest.approx(offset)


@given(st.lists(st.sampled_from([-1, 1]), max_size=60))
def test_offset_stays_within_limits_and_step_above_its_floor(directions):
    c = ApproachCorrection()
    for d in directions:
        s = c.apply(d)
        assert c.params.min_offset_m <= s.offset_m <= c.params.max_offset_m
        assert s.step_m >= c.params.min_step_m


def test_bad_direction_and_bad_limits_are_refused():
    with pytest.raises(SkillError, match=r"\+1 or -1"):
        ApproachCorrection().apply(0)
    with pytest.raises(SkillError, match="min_offset_m <= 0"):
        CorrectionParams(min_offset_m=0.01)


def test_offset_moves_the_pose_along_its_own_axis_and_keeps_its_orientation():
    T = np.eye(4)
    T[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # hand x along world y
    T[:3, 3] = [0.5, 0.0, 1.0]
    moved = offset_along_axis(T, 0, 0.05)
    np.testing.assert_allclose(moved[:3, 3], [0.5, 0.05, 1.0])
    np.testing.assert_array_equal(moved[:3, :3], T[:3, :3])
    assert not moved.flags.writeable
    with pytest.raises(SkillError, match="axis must be 0, 1 or 2"):
        offset_along_axis(T, 3, 0.05)
