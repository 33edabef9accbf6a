"""EMG envelope: causal, streaming (chunk-size independent), low-pass below 500 Hz, 50 ms mean."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ambidex.errors import SkillError
from skills.operator.emg_envelope import EmgEnvelope, EmgEnvelopeParams

RATE = 1500.0


def _raw(n: int = 3000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 2)) * np.linspace(0.1, 1.0, n)[:, None] + 0.3


@settings(max_examples=40, deadline=None)
@given(cuts=st.lists(st.integers(0, 3000), max_size=12), seed=st.integers(0, 100))
def test_any_chunking_gives_the_same_envelope(cuts, seed):
    x = _raw(seed=seed)
    whole = EmgEnvelope(2).process(x)
    env = EmgEnvelope(2)
    edges = [0, *sorted(cuts), x.shape[0]]
    parts = [env.process(x[a:b]) for a, b in itertools.pairwise(edges)]
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=0, atol=1e-12)


def test_envelope_of_a_sine_settles_on_its_rectified_mean():
    t = np.arange(3000) / RATE
    amplitude = 0.8
    x = amplitude * np.sin(2 * np.pi * 100 * t)
    env = EmgEnvelope(1).process(x)
    assert env[-500:].mean() == pytest.approx(2 * amplitude / np.pi, rel=0.02)


def test_content_above_500_hz_is_attenuated():
    t = np.arange(3000) / RATE
    low = EmgEnvelope(1).process(np.sin(2 * np.pi * 100 * t))[-500:].mean()
    high = EmgEnvelope(1).process(np.sin(2 * np.pi * 700 * t))[-500:].mean()
    assert high < 0.2 * low


def test_envelope_is_causal_and_averages_over_50_ms():
    x = np.zeros(600)
    x[300] = 1.0
    env = EmgEnvelope(1, EmgEnvelopeParams(highpass_hz=None)).process(x)[:, 0]
    assert np.all(env[:300] == 0.0)
    # an impulse spreads over the 75-sample mean (plus the low-pass's few-sample ringing)
    assert np.count_nonzero(env[300:] > 1e-4) < 75 + 15


def test_wrong_channel_count_and_bad_corners_are_refused():
    with pytest.raises(SkillError, match=r"shape \(n, 2\)"):
        EmgEnvelope(2).process(np.zeros((10, 3)))
    with pytest.raises(SkillError, match="lowpass_hz"):
        EmgEnvelopeParams(lowpass_hz=800.0)
