"""EMG calibration: thresholds from rest and graded contractions, stored per operator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ambidex.errors import SkillError
from skills.operator.emg_calibration import EmgThresholds, calibrate_thresholds
from skills.operator.emg_envelope import EmgEnvelope
from skills.operator.emg_synthesis import ActivationProfile, EmgSynthesisParams, EmgSynthesizer

RATE = 1500.0
SEGMENTS = {
    "rest": (0.0, 3.0),
    "weak_flexion": (3.0, 6.0),
    "strong_flexion": (8.0, 11.0),
    "weak_extension": (13.0, 16.0),
}


def _calibration_envelope(weak, strong, ext, gain, seed):
    profile = ActivationProfile(
        [0.0, 3.0, 6.0, 8.0, 11.0, 13.0, 16.0],
        [(0, 0), (weak, 0), (0, 0), (strong, 0), (0, 0), (0, ext), (0, 0)],
    )
    params = EmgSynthesisParams(gain_mv=gain, noise_floor_mv=0.0, hum_mv=0.0, crosstalk=0.0)
    raw = EmgSynthesizer(profile, params, seed).generate(int(17 * RATE))
    return EmgEnvelope(2).process(raw)


@settings(max_examples=12, deadline=None)
@given(
    weak=st.floats(0.1, 0.3),
    strong=st.floats(0.5, 0.9),
    ext=st.floats(0.1, 0.3),
    gain=st.floats(0.5, 2.0),
    seed=st.integers(0, 1000),
)
def test_calibration_recovers_thresholds_from_known_levels(weak, strong, ext, gain, seed):
    th = calibrate_thresholds(_calibration_envelope(weak, strong, ext, gain, seed), RATE, SEGMENTS)
    # a Gaussian carrier of RMS g*a rectifies to a mean of g*a*sqrt(2/pi)
    k = gain * np.sqrt(2 / np.pi)
    assert th.rest_flexor == pytest.approx(0.0, abs=1e-3 * gain)
    assert th.weak_flexion == pytest.approx(k * weak / 2, rel=0.06)
    assert th.strong_flexion == pytest.approx(k * (weak + strong) / 2, rel=0.06)
    # the extensor estimate varies more with the seed (7 % seen at seed 366)
    assert th.weak_extension == pytest.approx(k * ext / 2, rel=0.1)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_thresholds_round_trip_through_the_operator_file(tmp_path: Path, suffix: str):
    th = EmgThresholds("alice", ("flexor", "extensor"), 0.01, 0.012, 0.1, 0.3, 0.09)
    path = tmp_path / f"alice{suffix}"
    th.save(path)
    assert EmgThresholds.load(path) == th


def test_bad_operator_files_name_the_file_and_the_problem(tmp_path: Path):
    path = tmp_path / "bob.yaml"
    path.write_text("rest_flexor: 0.01\n")
    with pytest.raises(SkillError, match=r"bob.yaml: EMG thresholds miss rest_extensor"):
        EmgThresholds.load(path)
    path.write_text(
        "rest_flexor: 0.01\nrest_extensor: 0.01\nweak_flexion: 0.1\n"
        "strong_flexion: 0.05\nweak_extension: 0.1\n"
    )
    with pytest.raises(SkillError, match="rest < weak < strong"):
        EmgThresholds.load(path)
    with pytest.raises(SkillError, match="cannot read"):
        EmgThresholds.load(tmp_path / "missing.yaml")


def test_calibration_without_contraction_is_refused():
    env = np.full((int(17 * RATE), 2), 0.01)
    with pytest.raises(SkillError, match="do not rise"):
        calibrate_thresholds(env, RATE, SEGMENTS)
    with pytest.raises(SkillError, match="lacks segments"):
        calibrate_thresholds(env, RATE, {"rest": (0.0, 3.0)})
