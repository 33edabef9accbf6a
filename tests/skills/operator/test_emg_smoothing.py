"""The compiled moving mean of the contraction detector is numpy's running-sum form bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from skills.operator.emg_smoothing import moving_means_at, rectified_means


def _numpy_form(
    history: np.ndarray, envelope: np.ndarray, picked: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """The detector's numpy code this replaced (concatenate, cumsum, difference)."""
    h = history.shape[0]
    x = np.concatenate([history, envelope]) if h else envelope
    c = np.empty((x.shape[0] + 1, 2))
    c[0] = 0.0
    np.cumsum(x, axis=0, out=c[1:])
    k = picked + h + 1
    lo = np.maximum(0, k - n)
    out = (c[k] - c[lo]) / (k - lo)[:, None]
    return out, x[max(0, x.shape[0] - (n - 1)) :] if n > 1 else x[:0]


@pytest.mark.parametrize("n", [1, 2, 75, 225])
def test_means_and_history_equal_the_numpy_form_over_a_stream_in_uneven_chunks(n: int) -> None:
    rng = np.random.default_rng(n)
    stream = np.abs(rng.normal(0.0, 0.05, size=(6000, 2))) * rng.choice([1e-3, 1.0, 40.0], 1)
    mine = theirs = np.zeros((0, 2))
    start = index = 0
    stride = 6
    while start < stream.shape[0]:
        m = int(rng.integers(1, 40))
        chunk = stream[start : start + m]
        start += chunk.shape[0]
        first = (-index) % stride
        index += chunk.shape[0]
        picked = np.arange(first, chunk.shape[0], stride)
        out, mine = moving_means_at(mine, np.ascontiguousarray(chunk), picked, n)
        want, theirs = _numpy_form(theirs, chunk, picked, n)
        assert out.shape == want.shape
        assert np.array_equal(out.view(np.int64), want.view(np.int64))
        assert np.array_equal(mine, theirs)


def _numpy_envelope_means(
    history: np.ndarray, filtered: np.ndarray, w: int
) -> tuple[np.ndarray, np.ndarray]:
    """The envelope's numpy code this replaced (rectify, concatenate, sum strided windows)."""
    rectified = np.concatenate([history, np.abs(filtered)], axis=1)
    kept = rectified[:, rectified.shape[1] - history.shape[1] :]
    step_c, step_s = rectified.strides
    windows = np.ndarray(
        (rectified.shape[0], rectified.shape[1] - w + 1, w),
        dtype=rectified.dtype,
        buffer=rectified,
        strides=(step_c, step_s, step_s),
    )
    return np.ascontiguousarray((windows.sum(axis=2) / w).T), kept


@pytest.mark.parametrize("w", [1, 5, 8, 75, 129, 300])
def test_rectified_means_equal_the_numpy_form_over_a_stream_in_uneven_chunks(w: int) -> None:
    """Window lengths below 8, one block, and over 128 (the pairwise halves) alike."""
    rng = np.random.default_rng(w)
    stream = rng.normal(0.0, 0.05, size=(2, 5000)) * rng.choice([1e-3, 1.0, 40.0], 1)
    stream[:, 100:110] = -0.0
    mine = theirs = np.zeros((2, w - 1))
    start = 0
    while start < stream.shape[1]:
        m = int(rng.choice([1, 7, 15, 16, 40, 700]))
        chunk = np.ascontiguousarray(stream[:, start : start + m])
        start += chunk.shape[1]
        out, mine = rectified_means(mine, chunk, w)
        want, theirs = _numpy_envelope_means(theirs, chunk, w)
        assert out.shape == want.shape and out.flags.c_contiguous
        assert np.array_equal(out.view(np.int64), want.view(np.int64))
        assert np.array_equal(mine.view(np.int64), theirs.view(np.int64))
