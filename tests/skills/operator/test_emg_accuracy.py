"""Accuracy report: correct, error and no-detection counts per class."""

from __future__ import annotations

import pytest

from skills.operator.emg_accuracy import Trial, contraction_session, score_session
from skills.operator.emg_classes import EmgClass as C


def test_each_trial_counts_by_its_first_command():
    trials = [
        Trial(C.WEAK_FLEXION, 0, 2),
        Trial(C.WEAK_FLEXION, 4, 6),
        Trial(C.STRONG_FLEXION, 8, 10),
    ]
    trials += [Trial(C.REST, 12, 14), Trial(C.REST, 16, 18)]
    commands = [
        (1.0, C.WEAK_FLEXION),
        (9.0, C.WEAK_FLEXION),
        (9.5, C.STRONG_FLEXION),
        (13.0, C.WEAK_EXTENSION),
    ]
    report = score_session(trials, commands)
    wf, sf, rest = report.row(C.WEAK_FLEXION), report.row(C.STRONG_FLEXION), report.row(C.REST)
    assert (wf.trials, wf.correct, wf.errors, wf.no_detections) == (2, 1, 0, 1)
    assert (sf.correct, sf.errors) == (0, 1)
    assert (rest.correct, rest.errors) == (1, 1)
    assert report.accuracy == pytest.approx(2 / 5)


def test_session_schedule_holds_each_class_then_rests():
    schedule, trials = contraction_session([C.WEAK_FLEXION, C.STRONG_FLEXION], 1.5, 2.0, 1.0)
    assert schedule == [
        (0.0, C.REST),
        (1.0, C.WEAK_FLEXION),
        (2.5, C.REST),
        (4.5, C.STRONG_FLEXION),
        (6.0, C.REST),
    ]
    assert [(t.start_s, t.end_s) for t in trials] == [(1.0, 2.5), (4.5, 6.0)]
