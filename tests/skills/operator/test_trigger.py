"""Hysteresis trigger: debounce, once per occurrence, refractory time."""

from __future__ import annotations

import pytest

from ambidex.errors import SkillError
from skills.operator.trigger import HysteresisTrigger, TriggerParams, TriggerState


def _feed(trigger, samples, dt=0.1):
    return [trigger.update(k * dt, v) for k, v in enumerate(samples)]


def test_fires_after_the_hold_and_only_once_while_inside():
    trig = HysteresisTrigger(TriggerParams(1.0, 0.5, 0.2, 0.0, above=True))
    out = _feed(trig, [0.0, 1.2, 1.2, 1.2, 1.2, 1.2])
    assert [o is not None for o in out] == [False, False, False, True, False, False]


def test_values_between_the_thresholds_keep_an_occurrence_going():
    trig = HysteresisTrigger(TriggerParams(1.0, 0.5, 0.0, 0.0, above=True))
    out = _feed(trig, [1.1, 0.7, 1.1, 0.4, 1.1])
    assert [o is not None for o in out] == [True, False, False, False, True]


def test_refractory_time_blocks_a_quick_second_firing():
    trig = HysteresisTrigger(TriggerParams(1.0, 0.5, 0.0, 1.0, above=True))
    out = _feed(trig, [1.1, 0.0, 1.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.1])
    assert [k for k, o in enumerate(out) if o is not None] == [0, 11]


def test_unobserved_sample_drops_a_pending_hold_but_not_an_active_one():
    trig = HysteresisTrigger(TriggerParams(0.1, 0.2, 0.3, 0.0, above=False))
    assert trig.update(0.0, 0.05) is None
    trig.update(0.1, None)
    assert trig.state == TriggerState.IDLE
    trig.update(0.2, 0.05)
    assert trig.update(0.5, 0.05) is not None
    trig.update(0.6, None)
    assert trig.state == TriggerState.ACTIVE


def test_exit_on_the_wrong_side_is_refused():
    with pytest.raises(SkillError, match="below"):
        TriggerParams(1.0, 1.5, 0.1, 0.0, above=True)
