"""EMG classifier: 0.5 s windows, confirmation, step latency, chunking, held-out accuracy."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ambidex.errors import SkillError
from drivers.operator.emg_synthetic import calibrate_synthetic
from skills.operator.emg_accuracy import contraction_session, score_session
from skills.operator.emg_calibration import EmgThresholds
from skills.operator.emg_classes import EmgClass
from skills.operator.emg_classifier import (
    EmgClassifier,
    EmgClassifierParams,
    EmgEventFilter,
    classify_levels,
)
from skills.operator.emg_envelope import EmgEnvelope
from skills.operator.emg_synthesis import ActivationProfile, EmgSynthesizer

RATE = 1500.0
THRESHOLDS = calibrate_synthetic(seed=1000)


def _decode(
    raw: np.ndarray,
    th: EmgThresholds = THRESHOLDS,
    chunk: int = 150,
    params: EmgClassifierParams | None = None,
):
    env, clf, filt = EmgEnvelope(2), EmgClassifier(th, params), EmgEventFilter()
    windows, commands = [], []
    for i in range(0, raw.shape[0], chunk):
        for w in clf.update(env.process(raw[i : i + chunk]), i / RATE):
            windows.append(w)
            c = filt.update(w)
            if c is not None:
                commands.append((w.end_s, c))
    return windows, commands, env


def test_levels_classify_against_the_thresholds():
    th = EmgThresholds("t", ("flexor", "extensor"), 0.01, 0.01, 0.1, 0.3, 0.1)
    assert classify_levels(np.array([0.02, 0.02]), th)[0] == EmgClass.REST
    assert classify_levels(np.array([0.15, 0.02]), th)[0] == EmgClass.WEAK_FLEXION
    assert classify_levels(np.array([0.02, 0.15]), th)[0] == EmgClass.WEAK_EXTENSION
    assert classify_levels(np.array([0.4, 0.2]), th)[0] == EmgClass.STRONG_FLEXION
    # co-contraction: the channel further above its threshold decides
    assert classify_levels(np.array([0.12, 0.25]), th)[0] == EmgClass.WEAK_EXTENSION


@settings(max_examples=20, deadline=None)
@given(step_s=st.floats(1.0, 2.0), seed=st.integers(0, 500))
def test_a_step_in_activation_crosses_the_threshold_within_one_window(step_s, seed):
    profile = ActivationProfile.from_classes(
        [(0.0, EmgClass.REST), (step_s, EmgClass.WEAK_FLEXION)]
    )
    raw = EmgSynthesizer(profile, seed=seed).generate(int(4 * RATE))
    _windows, commands, _ = _decode(raw)
    env = EmgEnvelope(2).process(raw)[:, 0]
    first_cross = np.argmax(env[int(step_s * RATE) :] > THRESHOLDS.weak_flexion) / RATE
    assert first_cross < 0.5
    assert commands and commands[0][1] == EmgClass.WEAK_FLEXION
    # decided at the end of the first window that is wholly active: within two windows
    assert step_s < commands[0][0] <= step_s + 1.0 + 1e-9


@settings(max_examples=20, deadline=None)
@given(step_s=st.floats(1.0, 1.5), seed=st.integers(0, 500))
def test_a_strong_contraction_onset_never_reads_as_a_weak_one(step_s, seed):
    profile = ActivationProfile.from_classes(
        [(0.0, EmgClass.REST), (step_s, EmgClass.STRONG_FLEXION), (step_s + 1.5, EmgClass.REST)]
    )
    raw = EmgSynthesizer(profile, seed=seed).generate(int(4 * RATE))
    _, commands, _ = _decode(raw)
    assert [c for _, c in commands] == [EmgClass.STRONG_FLEXION]


@settings(max_examples=15, deadline=None)
@given(chunk=st.integers(1, 2000))
def test_windows_do_not_depend_on_the_chunk_size(chunk):
    schedule, _ = contraction_session([EmgClass.WEAK_FLEXION, EmgClass.WEAK_EXTENSION], 1.0, 1.0)
    raw = EmgSynthesizer(ActivationProfile.from_classes(schedule), seed=3).generate(int(6 * RATE))
    ref, ref_cmd, _ = _decode(raw, chunk=750)
    got, got_cmd, _ = _decode(raw, chunk=chunk)
    assert [(w.start_s, w.emg_class) for w in got] == [(w.start_s, w.emg_class) for w in ref]
    np.testing.assert_allclose(
        [w.mean_levels for w in got], [w.mean_levels for w in ref], atol=1e-12
    )
    assert got_cmd == ref_cmd


def test_event_filter_acts_once_per_contraction():
    schedule, _ = contraction_session([EmgClass.WEAK_FLEXION], hold_s=3.0, rest_s=1.0)
    raw = EmgSynthesizer(ActivationProfile.from_classes(schedule), seed=4).generate(int(5 * RATE))
    windows, commands, _ = _decode(raw)
    assert sum(w.emg_class == EmgClass.WEAK_FLEXION for w in windows) >= 4
    assert [c for _, c in commands] == [EmgClass.WEAK_FLEXION]


def test_held_out_session_is_classified_like_table_1():
    rng = np.random.default_rng(7)
    classes = [EmgClass(c) for c in rng.choice(list(EmgClass), size=40)]
    schedule, trials = contraction_session(classes, hold_s=2.0, rest_s=2.0, start_s=1.3)
    raw = EmgSynthesizer(ActivationProfile.from_classes(schedule), seed=11).generate(
        int((trials[-1].end_s + 2.0) * RATE)
    )
    _, commands, _ = _decode(raw)
    report = score_session(trials, commands)
    assert report.trials == 40
    assert report.accuracy >= 0.95
    table = report.to_markdown()
    assert (
        table.splitlines()[0] == "| class | trials | correct | errors | no detection | accuracy |"
    )
    assert len(table.splitlines()) == 2 + len(report.rows) + 1


def _step_latencies_s(params: EmgClassifierParams, phases_s: np.ndarray) -> np.ndarray:
    latencies = []
    for k, phase in enumerate(phases_s):
        step_s = 1.0 + phase
        profile = ActivationProfile.from_classes(
            [(0.0, EmgClass.REST), (step_s, EmgClass.WEAK_FLEXION)]
        )
        raw = EmgSynthesizer(profile, seed=40 + k).generate(int(3 * RATE))
        _, commands, _ = _decode(raw, params=params)
        assert [c for _, c in commands] == [EmgClass.WEAK_FLEXION]
        latencies.append(commands[0][0] - step_s)
    return np.array(latencies)


def test_confirming_undecided_windows_brings_the_median_step_latency_under_a_window():
    phases = np.linspace(0.0, 0.5, 10, endpoint=False)
    confirmed = _step_latencies_s(EmgClassifierParams(), phases)
    paper = _step_latencies_s(EmgClassifierParams(n_subwindows=2, confirm_s=None), phases)
    assert np.median(confirmed) <= 0.5 < np.median(paper)
    assert confirmed.max() <= 0.5 + 0.1 + 0.05  # the next window, or a confirmation after one


def test_an_undecided_window_is_settled_by_the_span_right_after_it():
    profile = ActivationProfile.from_classes([(0.0, EmgClass.REST), (1.3, EmgClass.WEAK_FLEXION)])
    raw = EmgSynthesizer(profile, seed=8).generate(int(3 * RATE))
    windows, commands, _ = _decode(raw)
    undecided = [k for k, w in enumerate(windows) if w.emg_class is None]
    assert undecided
    for k in undecided:
        confirmation = windows[k + 1]
        assert confirmation.confirmation and confirmation.start_s == windows[k].end_s
        assert confirmation.end_s - confirmation.start_s == pytest.approx(0.1)
    assert commands == [(windows[undecided[0] + 1].end_s, EmgClass.WEAK_FLEXION)]


def test_the_papers_rule_never_confirms_and_bad_spans_are_refused():
    profile = ActivationProfile.from_classes([(0.0, EmgClass.REST), (1.3, EmgClass.WEAK_FLEXION)])
    raw = EmgSynthesizer(profile, seed=8).generate(int(3 * RATE))
    windows, _, _ = _decode(raw, params=EmgClassifierParams(n_subwindows=2, confirm_s=None))
    assert not any(w.confirmation for w in windows)
    assert [w.end_s for w in windows] == pytest.approx([0.5, 1.0, 1.5, 2.0, 2.5, 3.0])
    with pytest.raises(SkillError, match="confirm_s must be in"):
        EmgClassifierParams(confirm_s=0.6)
