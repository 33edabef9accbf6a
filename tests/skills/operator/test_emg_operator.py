"""The simulated operator of system C: converges on the depth and grasps, against a scripted plant.

The plant is the tree's side of the protocol without the EMG: a command of the operator's class
arrives ``DECODE_S`` after a weak contraction ends (the contraction detector issues weak commands
at the release), the step-halving correction moves the hand target, and the hand moves there at
5 cm/s. The decoder is tested with the model in
``tests/drivers/operator/test_emg_operator_loop.py``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.operator.emg_classes import ADJUST_DIRECTION, EmgClass
from skills.operator.emg_correction import ApproachCorrection
from skills.operator.emg_operator import EmgOperatorModel, OperatorParams, Phase
from skills.operator.hand_object_offset import HandObjectOffset, hand_object_offset

DT_S = 0.01
DECODE_S = 0.3
SPEED_M_S = 0.05


def run_plant(
    model: EmgOperatorModel, start_depth_m: float, t_end_s: float = 40.0, lose_first: int = 0
) -> tuple[float, list[float]]:
    """Close the loop for ``t_end_s``; the final true depth and the depth at each look. The
    first ``lose_first`` commands never reach the tree."""
    correction = ApproachCorrection()
    target = start_depth_m  # depth still to go at the hand target
    depth = start_depth_m  # the hand's
    pending: list[tuple[float, EmgClass]] = []
    lost = int(lose_first)
    t = 0.0
    while t < t_end_s:
        hand_x = start_depth_m - depth  # the hand moves along its approach (world x)
        c = model.update(t, HandObjectOffset(depth, 0.001, (hand_x, 0.0, 0.4)))
        if c is not None:
            delay = c.duration_s + DECODE_S if c.emg_class != EmgClass.STRONG_FLEXION else 0.2
            pending.append((c.start_s + delay, c.emg_class))
        for due, k in list(pending):
            if t >= due:
                pending.remove((due, k))
                if lost:
                    lost -= 1
                    continue
                if k in ADJUST_DIRECTION:
                    target = start_depth_m - correction.apply(ADJUST_DIRECTION[k]).offset_m
        step = float(np.clip(target - depth, -SPEED_M_S * DT_S, SPEED_M_S * DT_S))
        depth += step
        t += DT_S
        if model.phase == Phase.DONE and not pending:
            break
    return depth, [c.true_depth_m for c in model.contractions]


@pytest.mark.parametrize("error_m", [-0.03, -0.012, 0.0, 0.004, 0.028])
def test_operator_converges_on_the_depth_and_grasps(error_m):
    """The hand stops 5 cm short of a grasp pose ``error_m`` off; the operator corrects while a
    step brings it closer, then grasps."""
    params = OperatorParams()
    model = EmgOperatorModel(params, np.random.default_rng(7))
    final, _ = run_plant(model, 0.05 + error_m)
    assert model.phase == Phase.DONE
    assert model.contractions[-1].emg_class == EmgClass.STRONG_FLEXION
    reach = max(params.tolerance_m, 0.5 * model.next_step_m(final))
    assert abs(final) <= reach + 3 * params.depth_noise_std_m
    assert model.corrections <= params.max_corrections


def test_with_exact_eyes_every_correction_brings_the_hand_closer():
    params = OperatorParams(depth_noise_std_m=0.0)
    for seed in range(20):
        error = np.random.default_rng(seed).uniform(-0.03, 0.03)
        model = EmgOperatorModel(params, np.random.default_rng(seed))
        final, looks = run_plant(model, 0.05 + error)
        depths = [*looks[:-1], final]  # the depth at each look, and where the grasp is made
        assert all(abs(b) < abs(a) for a, b in itertools.pairwise(depths)), depths
        assert abs(final) <= max(params.tolerance_m, 0.5 * model.next_step_m(final)) + 1e-9


def test_a_small_error_is_not_worth_a_5cm_step():
    model = EmgOperatorModel(OperatorParams(depth_noise_std_m=0.0), np.random.default_rng(2))
    final, _ = run_plant(model, 0.05 + 0.012)
    assert [c.emg_class for c in model.contractions] == [
        EmgClass.WEAK_FLEXION, EmgClass.STRONG_FLEXION
    ]  # fmt: skip
    assert final == pytest.approx(0.012, abs=1e-6)


def test_operator_waits_for_the_hand_to_be_still_and_near():
    model = EmgOperatorModel(OperatorParams(), np.random.default_rng(0))
    for k in range(300):  # far away, still
        assert model.update(k * DT_S, HandObjectOffset(0.4, 0.2, (0.0, 0.0, 0.4))) is None
    for k in range(300, 600):  # near, but moving at 0.5 m/s
        t = k * DT_S
        assert model.update(t, HandObjectOffset(0.05, 0.0, (0.5 * t, 0.0, 0.4))) is None
    decided = [model.update(k * DT_S, HandObjectOffset(0.05, 0.0, (3.0, 0.0, 0.4)))
               for k in range(600, 700)]  # fmt: skip
    first = next(k for k, c in enumerate(decided) if c is not None)
    # still for settle_s as seen a reaction time ago
    assert first * DT_S == pytest.approx(model.params.settle_s + model.reaction_s, abs=0.02)
    contraction = decided[first]
    assert contraction is not None and contraction.emg_class == EmgClass.WEAK_FLEXION


def test_reaction_time_is_drawn_per_trial_within_its_range():
    times = {EmgOperatorModel(OperatorParams(), np.random.default_rng(s)).reaction_s
             for s in range(30)}  # fmt: skip
    assert len(times) == 30
    assert min(times) >= 0.2 and max(times) <= 0.3


def test_a_lost_command_is_made_again():
    model = EmgOperatorModel(OperatorParams(depth_noise_std_m=0.0), np.random.default_rng(1))
    final, looks = run_plant(model, 0.05, lose_first=True)
    assert abs(final) <= model.params.tolerance_m
    assert looks[0] == pytest.approx(0.05) and looks[1] == pytest.approx(0.05)


def test_two_unanswered_commands_in_a_row_and_the_operator_grasps_where_the_hand_is():
    # the first two commands are lost (as when the correction is at its offset limit): the
    # operator does not keep asking until the tree's timeout, it grasps
    model = EmgOperatorModel(OperatorParams(depth_noise_std_m=0.0), np.random.default_rng(1))
    final, _ = run_plant(model, 0.05, lose_first=2)
    classes = [c.emg_class for c in model.contractions]
    assert classes == [EmgClass.WEAK_FLEXION, EmgClass.WEAK_FLEXION, EmgClass.STRONG_FLEXION]
    assert final == pytest.approx(0.05)
    assert model.contractions[-1].seen_depth_m is None  # decided on the missing answers


def test_without_correction_a_lost_blind_flexion_is_made_again():
    model = EmgOperatorModel(OperatorParams(correct=False), np.random.default_rng(3))
    final, _ = run_plant(model, 0.05 + 0.012, lose_first=1)
    classes = [c.emg_class for c in model.contractions]
    assert classes == [EmgClass.WEAK_FLEXION, EmgClass.WEAK_FLEXION, EmgClass.STRONG_FLEXION]
    assert final == pytest.approx(0.012, abs=1e-6)


def test_without_correction_one_blind_flexion_then_grasp_wherever_the_hand_is():
    model = EmgOperatorModel(OperatorParams(correct=False), np.random.default_rng(3))
    final, _ = run_plant(model, 0.05 + 0.012)
    classes = [c.emg_class for c in model.contractions]
    assert classes == [EmgClass.WEAK_FLEXION, EmgClass.STRONG_FLEXION]
    assert final == pytest.approx(0.012, abs=1e-6)
    assert all(c.seen_depth_m is None for c in model.contractions)


def test_time_must_not_go_back_and_params_are_checked():
    model = EmgOperatorModel(OperatorParams(), np.random.default_rng(0))
    model.update(1.0, HandObjectOffset(0.1, 0.0, (0.0, 0.0, 0.0)))
    with pytest.raises(SkillError, match="back in time"):
        model.update(0.5, HandObjectOffset(0.1, 0.0, (0.0, 0.0, 0.0)))
    with pytest.raises(SkillError, match="reaction_time_s"):
        OperatorParams(reaction_time_s=(0.3, 0.2))
    with pytest.raises(SkillError, match="tolerance_m"):
        OperatorParams(tolerance_m=0.0)


def _pose(R: np.ndarray, p: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def test_depth_is_the_advance_to_the_axis_and_lateral_the_miss():
    R_hand = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # z along world x
    hand = _pose(R_hand, (0.50, 0.02, 0.45))
    can = _pose(np.eye(3), (0.60, 0.05, 0.41))  # axis vertical
    o = hand_object_offset(hand, can)
    assert o.depth_m == pytest.approx(0.10)
    assert o.lateral_m == pytest.approx(0.03)  # the height difference runs along the axis
    assert hand_object_offset(_pose(R_hand, (0.65, 0.05, 0.3)), can).depth_m == pytest.approx(-0.05)
    with pytest.raises(SkillError, match="along the object's axis"):
        hand_object_offset(_pose(np.eye(3), (0.5, 0.0, 0.5)), can)
