"""The synthetic EMG source synthesises a fixed profile ahead and hands out the very samples a
tick-by-tick synthesis gives; a live profile is synthesised up to the tick only."""

from __future__ import annotations

import numpy as np

from drivers.operator.emg_synthetic import LOOKAHEAD_S, SyntheticEmgSource
from skills.operator.emg_classes import EmgClass
from skills.operator.emg_synthesis import (
    ActivationProfile,
    EmgSynthesizer,
    LiveActivationProfile,
)


def test_a_fixed_profile_read_per_tick_gives_the_samples_of_a_per_tick_synthesis() -> None:
    schedule = [(0.0, EmgClass.REST), (0.4, EmgClass.STRONG_FLEXION), (1.1, EmgClass.REST)]
    source = SyntheticEmgSource(ActivationProfile.from_classes(schedule), seed=5)
    reference = EmgSynthesizer(ActivationProfile.from_classes(schedule), seed=5)
    calls = []
    generate = source._synth.generate
    source._synth.generate = lambda n: calls.append(n) or generate(n)  # type: ignore[method-assign]
    ticks = np.arange(0, 150) * 0.01 + 0.003  # 10 ms ticks off the sample grid
    for now in ticks.tolist():
        chunks = source.read(now)
        expected = reference.generate_until(now + 1e-12)
        if expected.shape[0] == 0:
            assert chunks == []
            continue
        (chunk,) = chunks
        assert np.array_equal(chunk.samples, expected)  # bit for bit, chunk by chunk
        assert chunk.stamp_s == reference.time_of(reference.samples_done - expected.shape[0])
    # synthesised ahead, a quarter second and a tick per call: 6 calls for 1.5 s, not 150
    done_s = source._synth.samples_done / source.rate_hz
    assert ticks[-1] <= done_s <= ticks[-1] + LOOKAHEAD_S + 0.01
    assert len(calls) == 6


def test_a_live_profile_is_synthesised_up_to_the_tick_only() -> None:
    profile = LiveActivationProfile()
    source = SyntheticEmgSource(profile, seed=2)
    source.read(0.1)
    profile.append(0.1, 0.6, 0.0)  # the closed-loop operator decides now, for what follows
    (chunk,) = source.read(0.2)
    done_s = source._synth.samples_done / source.rate_hz
    assert abs(done_s - 0.2) < 2.0 / source.rate_hz
    assert np.abs(chunk.samples).max() > 0.05  # the new activation is in the samples [mV]
