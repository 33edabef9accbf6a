"""The one-call envelope kernel equals the two-call chain it replaced (SciPy's SOS kernel via
``SosStream``, then ``rectified_means``) bit for bit, over many uneven chunks with the state
carried across them, on synthetic EMG and on the recordings the EMG tests use; and the detector
fed through the fused kernel (``update_raw``) decides as ``update`` of the envelope does."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy import signal
from scipy.signal import resample_poly

from ambidex.errors import SkillError
from drivers.operator.emg_file import read_emg_file
from drivers.operator.recordings import EMG_BURSTS, HDEMG_RAMP, package_file
from skills.operator.emg_calibration import EmgThresholds
from skills.operator.emg_classes import EmgClass
from skills.operator.emg_contraction import ContractionCommand, ContractionDetector
from skills.operator.emg_envelope import EmgEnvelope, EmgEnvelopeParams
from skills.operator.emg_envelope_kernel import envelope_chunk
from skills.operator.emg_filter import SosStream
from skills.operator.emg_smoothing import moving_means_at, rectified_means
from skills.operator.emg_synthesis import ActivationProfile, EmgSynthesizer


class _TwoCallChain:
    """The envelope's chain before the kernel: filter a channel-major copy, then the means."""

    def __init__(self, sos: np.ndarray, n_channels: int, w: int) -> None:
        self.filter = SosStream(sos, n_channels)
        self.history = np.zeros((n_channels, w - 1))
        self.w = w

    def process(self, x: np.ndarray) -> np.ndarray:
        y = self.filter.process(x.T)
        out, self.history = rectified_means(self.history, y, self.w)
        return out


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.int64)


def _compare_in_chunks(raw: np.ndarray, params: EmgEnvelopeParams, seed: int) -> int:
    """Feed ``raw`` (n, c) in random chunks (1-60 samples, empty ones too) to both; returns the
    number of chunks after asserting every output, state and history equal bit for bit."""
    c = raw.shape[1]
    env = EmgEnvelope(c, params)
    ref = _TwoCallChain(env._sos, c, params.window_samples)
    rng = np.random.default_rng(seed)
    start = chunks = 0
    while start < raw.shape[0]:
        m = int(rng.integers(0, 61))
        x = raw[start : start + m]
        start += x.shape[0]
        chunks += 1
        if x.shape[0] == 0:
            assert env.process(x).shape == (0, c)
            continue
        got, want = env.process(x), ref.process(x)
        assert got.shape == want.shape == (x.shape[0], c)
        assert np.array_equal(_bits(got), _bits(want)), f"chunk {chunks} at sample {start}"
        assert np.array_equal(_bits(env._filter.state), _bits(ref.filter.state))
        assert np.array_equal(_bits(env._history), _bits(ref.history))
    return chunks


def _synthetic(seconds: float, seed: int) -> np.ndarray:
    schedule = [
        (0.0, EmgClass.REST),
        (0.5, EmgClass.WEAK_FLEXION),
        (1.5, EmgClass.REST),
        (2.0, EmgClass.STRONG_FLEXION),
        (3.0, EmgClass.WEAK_EXTENSION),
    ]
    synth = EmgSynthesizer(ActivationProfile.from_classes(schedule), seed=seed)
    return synth.generate(int(seconds * synth.params.rate_hz))


@pytest.mark.parametrize(
    ("seed", "params"),
    [
        (0, EmgEnvelopeParams()),
        (1, EmgEnvelopeParams(highpass_hz=None)),
        (2, EmgEnvelopeParams(filter_order=2, window_s=0.004)),
    ],
)
def test_synthetic_emg_in_uneven_chunks_equals_the_two_call_chain(
    seed: int, params: EmgEnvelopeParams
) -> None:
    raw = _synthetic(4.0, seed) * (1e3 if seed == 2 else 1.0)  # mV, and uV-sized values
    assert _compare_in_chunks(raw, params, seed) > 100


def test_reset_restarts_both_from_silence_the_same_way() -> None:
    raw = _synthetic(1.0, 3)
    env = EmgEnvelope(2)
    env.process(raw[:700])
    env.reset()
    ref = _TwoCallChain(env._sos, 2, env.params.window_samples)
    assert np.array_equal(_bits(env.process(raw[700:])), _bits(ref.process(raw[700:])))


def test_the_kernel_leaves_its_input_unchanged_and_moves_the_state_in_place() -> None:
    sos = signal.butter(4, 450.0, fs=1500.0, output="sos")
    zi = np.zeros((2, sos.shape[0], 2))
    x = np.random.default_rng(4).normal(size=(15, 2))
    before = x.copy()
    out, history = envelope_chunk(sos, zi, np.zeros((2, 74)), x, 75)
    assert np.array_equal(x, before)
    assert np.any(zi != 0.0)
    assert out.shape == (15, 2) and history.shape == (2, 74)


def test_recorded_biceps_bursts_equal_the_two_call_chain() -> None:
    path = package_file(*EMG_BURSTS)
    if path is None:
        pytest.skip("biosignalsnotebooks not installed (pip install --no-deps biosignalsnotebooks)")
    rec = read_emg_file(path)
    biceps = resample_poly(rec.samples[:, 0], 3, 2)[: 20 * 1500]  # 20 s, as test_real_emg
    other = 0.05 * biceps + np.random.default_rng(0).normal(0.0, 0.002, biceps.size)
    assert _compare_in_chunks(np.column_stack([biceps, other]), EmgEnvelopeParams(), 5) > 500


def test_recorded_hdemg_channels_equal_the_two_call_chain() -> None:
    path = package_file(*HDEMG_RAMP)
    if path is None:
        pytest.skip("openhdemg not installed (pip install --no-deps openhdemg)")
    rec = read_emg_file(path)
    raw = np.ascontiguousarray(rec.samples[: int(5 * rec.rate_hz), :4])  # 5 s of 4 channels
    params = replace(EmgEnvelopeParams(), rate_hz=rec.rate_hz)
    assert _compare_in_chunks(raw, params, 6) > 100


def _thresholds_for(env: np.ndarray) -> EmgThresholds:
    """Thresholds that make the stream's bursts contractions: rest at the quietest tenth,
    weak at a third of the way to the loudest, strong at two thirds."""
    lo, hi = np.percentile(env, 10, axis=0), env.max(axis=0)
    return EmgThresholds(
        "test",
        ("flexor", "extensor"),
        rest_flexor=float(lo[0]),
        rest_extensor=float(lo[1]),
        weak_flexion=float(lo[0] + (hi[0] - lo[0]) / 3),
        strong_flexion=float(lo[0] + 2 * (hi[0] - lo[0]) / 3),
        weak_extension=float(lo[1] + (hi[1] - lo[1]) / 3),
    )


def _compare_detectors(raw: np.ndarray, seed: int) -> list[ContractionCommand]:
    """``update_raw`` against ``update(envelope.process(...))`` over random chunks: the same
    commands, smoothing history and envelope state after every chunk."""
    th = _thresholds_for(EmgEnvelope(2).process(raw))
    env_a = EmgEnvelope(2)
    env_b = _TwoCallChain(env_a._sos, 2, env_a.params.window_samples)
    det_a, det_b = ContractionDetector(th), ContractionDetector(th)
    rng = np.random.default_rng(seed)
    start, stamp, commands = 0, 0.0, []
    while start < raw.shape[0]:
        x = raw[start : start + int(rng.integers(0, 40))]
        got = det_a.update_raw(env_a, x, stamp)
        assert got == det_b.update(env_b.process(x), stamp)
        assert np.array_equal(_bits(det_a._history), _bits(det_b._history))
        assert np.array_equal(_bits(env_a._filter.state), _bits(env_b.filter.state))
        assert det_a.phase == det_b.phase and det_a._sum == det_b._sum
        assert det_a._sum_activity == det_b._sum_activity
        commands += got
        start += x.shape[0]
        stamp += x.shape[0] / 1500.0
    return commands


def test_update_raw_decides_as_update_of_the_envelope_on_synthetic_emg() -> None:
    commands = _compare_detectors(_synthetic(4.0, 7), 7)
    assert {c.emg_class for c in commands} >= {EmgClass.STRONG_FLEXION}


def test_update_raw_decides_as_update_of_the_envelope_on_recorded_bursts() -> None:
    path = package_file(*EMG_BURSTS)
    if path is None:
        pytest.skip("biosignalsnotebooks not installed (pip install --no-deps biosignalsnotebooks)")
    biceps = resample_poly(read_emg_file(path).samples[:, 0], 3, 2)[: 20 * 1500]
    other = 0.05 * biceps + np.random.default_rng(0).normal(0.0, 0.002, biceps.size)
    assert _compare_detectors(np.column_stack([biceps, other]), 8)


def test_process_smoothed_levels_and_activity_are_the_detectors_numpy_arithmetic() -> None:
    raw = _synthetic(2.0, 10)
    env_a, env_b = EmgEnvelope(2), EmgEnvelope(2)
    det = ContractionDetector(_thresholds_for(env_b.process(raw)))
    env_b.reset()
    rest, span = det._rest, det._span
    history = np.zeros((0, 2))
    for k in range(0, raw.shape[0], 15):
        x = raw[k : k + 15]
        first = (-k) % 6
        picked, levels, activity, history_a, finite = env_a.process_smoothed(
            x, history, first, 6, 225, rest, span
        )
        want_picked = np.arange(first, x.shape[0], 6)
        want_levels, history_b = moving_means_at(history, env_b.process(x), want_picked, 225)
        assert finite and np.array_equal(picked, want_picked)
        assert np.array_equal(_bits(levels), _bits(want_levels))
        assert np.array_equal(_bits(activity), _bits((want_levels - rest) / span))
        assert np.array_equal(_bits(history_a), _bits(history_b))
        history = history_a


def test_update_raw_refuses_a_non_finite_envelope_and_other_channel_counts() -> None:
    th = _thresholds_for(EmgEnvelope(2).process(_synthetic(1.0, 9)))
    det = ContractionDetector(th)
    with pytest.raises(SkillError, match="non-finite"):
        det.update_raw(EmgEnvelope(2), np.full((5, 2), 1e308), 0.0)
    with pytest.raises(SkillError, match="two-channel"):
        det.update_raw(EmgEnvelope(3), np.zeros((5, 3)), 0.0)
