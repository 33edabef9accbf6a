"""The streaming SOS filter equals scipy.signal.sosfilt bit for bit, for any chunking."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from ambidex.errors import SkillError
from skills.operator.emg_filter import SosStream


def test_chunked_stream_equals_sosfilt_of_the_whole_signal_bit_for_bit() -> None:
    sos = np.vstack(
        [
            signal.butter(4, 10.0, btype="highpass", fs=1500.0, output="sos"),
            signal.butter(4, 450.0, btype="lowpass", fs=1500.0, output="sos"),
        ]
    )
    rng = np.random.default_rng(0)
    x = rng.standard_normal((2, 3000))
    whole = signal.sosfilt(sos, x, axis=-1)
    stream = SosStream(sos, 2)
    parts, i = [], 0
    while i < x.shape[1]:
        n = int(rng.integers(0, 40))
        parts.append(stream.process(x[:, i : i + n]))
        i += n
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)


def test_first_order_section_equals_lfilter_and_reset_restarts_from_silence() -> None:
    alpha = 0.02
    x = np.random.default_rng(1).uniform(size=(1, 500))
    expected = signal.lfilter([alpha], [1.0, alpha - 1.0], x, axis=-1)
    stream = SosStream(np.array([[alpha, 0.0, 0.0, 1.0, alpha - 1.0, 0.0]]), 1)
    np.testing.assert_array_equal(stream.process(x), expected)
    stream.reset()
    np.testing.assert_array_equal(stream.process(x[:, :100]), expected[:, :100])


def test_input_block_is_left_unchanged() -> None:
    x = np.ones((2, 20))
    SosStream(signal.butter(2, 100.0, fs=1500.0, output="sos"), 2).process(x)
    np.testing.assert_array_equal(x, np.ones((2, 20)))


@pytest.mark.parametrize(
    ("sos", "channels", "match"),
    [
        (np.ones((2, 5)), 2, "shape"),
        (np.array([[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]]), 2, "a0"),
        (np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]]), 0, "n_channels"),
    ],
)
def test_bad_sections_or_channels_raise(sos: np.ndarray, channels: int, match: str) -> None:
    with pytest.raises(SkillError, match=match):
        SosStream(sos, channels)


def test_a_block_of_the_wrong_channel_count_raises() -> None:
    stream = SosStream(np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]]), 2)
    with pytest.raises(SkillError, match="block of shape"):
        stream.process(np.zeros((3, 4)))
