"""The moving means of the EMG chain, compiled (numba): the envelope's and the detector's.

Both run on every chunk a tick brings (15 samples at 1500 Hz), where numpy spends tens of
microseconds in dispatch on a few hundred values. Each function here is the numpy code it
replaced, operation for operation, so its floats are numpy's bit for bit
(``tests/skills/operator/test_emg_smoothing.py`` compares them over streams in uneven chunks):

- :func:`rectified_means` (what ``skills.operator.emg_envelope`` called after the filter; now
  the reference of ``skills.operator.emg_envelope_kernel``, which runs filter and means in one
  call and sums with :func:`_pairwise_sum`): full-wave rectification and the
  moving mean over ``w`` samples (50 ms). Each window is summed as ``ndarray.sum`` sums a
  contiguous run (numpy's pairwise summation: eight interleaved partial sums in blocks of 128,
  halves beyond), then divided by ``w``.
- :func:`moving_means_at` (``skills.operator.emg_contraction``): the mean over ``n`` samples
  (150 ms) at the examined samples. The numpy form took the running sum (``np.cumsum``, which
  adds sequentially) from zero over the kept samples and the chunk and differenced it,
  ``(c[k] - c[lo]) / (k - lo)``; so does this.

No ``fastmath``; ``cache=True`` keeps the machine code beside this file (``__pycache__``),
compiled the first time a machine imports it (seconds), loaded by later processes.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def moving_means_at(
    history: np.ndarray, envelope: np.ndarray, picked: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled; tested through its output
    """Mean over the ``n`` samples ending at each picked sample of ``envelope``.

    Args:
        history: the samples before ``envelope``, shape (h, 2), h < n (the previous chunk's
            returned history; empty at the start).
        envelope: the new samples, shape (m, 2).
        picked: indices into ``envelope`` (ascending), shape (p,), int64.
        n: the window length in samples (>= 1); fewer samples at the start of the stream.

    Returns:
        The means, shape (p, 2), and the history for the next call: the last ``n - 1``
        samples of history + envelope (a copy), shape (min(h + m, n - 1), 2).
    """
    h = history.shape[0]
    total = h + envelope.shape[0]
    c = np.empty((total + 1, 2))
    c[0, 0] = 0.0
    c[0, 1] = 0.0
    for i in range(total):
        if i < h:
            a, b = history[i, 0], history[i, 1]
        else:
            a, b = envelope[i - h, 0], envelope[i - h, 1]
        c[i + 1, 0] = c[i, 0] + a
        c[i + 1, 1] = c[i, 1] + b
    out = np.empty((picked.shape[0], 2))
    for r in range(picked.shape[0]):
        k = picked[r] + h + 1  # running-sum index just after the picked sample
        lo = max(0, k - n)
        count = float(k - lo)
        out[r, 0] = (c[k, 0] - c[lo, 0]) / count
        out[r, 1] = (c[k, 1] - c[lo, 1]) / count
    keep = min(total, n - 1)
    kept = np.empty((keep, 2))
    for i in range(keep):
        j = total - keep + i
        if j < h:
            kept[i, 0], kept[i, 1] = history[j, 0], history[j, 1]
        else:
            kept[i, 0], kept[i, 1] = envelope[j - h, 0], envelope[j - h, 1]
    return out, kept


@njit(cache=True)
def _pairwise_sum(a: np.ndarray, lo: int, n: int) -> float:  # pragma: no cover - compiled
    """``a[lo:lo + n].sum()`` in numpy's order (``pairwise_sum`` of its ``loops_utils``)."""
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[lo + i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
        r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
        i = 8
        while i < n - n % 8:
            j = lo + i
            r0 += a[j]
            r1 += a[j + 1]
            r2 += a[j + 2]
            r3 += a[j + 3]
            r4 += a[j + 4]
            r5 += a[j + 5]
            r6 += a[j + 6]
            r7 += a[j + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[lo + i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_sum(a, lo, n2) + _pairwise_sum(a, lo + n2, n - n2)


@njit(cache=True)
def rectified_means(
    history: np.ndarray, filtered: np.ndarray, w: int
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled; tested through its output
    """Moving mean over ``w`` samples of ``|filtered|`` after the kept rectified samples.

    Args:
        history: the last ``w - 1`` rectified samples, channel-major, shape (c, w - 1).
        filtered: the new filtered samples, channel-major, shape (c, m).
        w: the window length in samples (>= 1).

    Returns:
        The means ending at each new sample, shape (m, c), and the next history: the last
        ``w - 1`` rectified samples, shape (c, w - 1).
    """
    c, m = filtered.shape
    h = history.shape[1]
    rectified = np.empty((c, h + m))
    for ch in range(c):
        for i in range(h):
            rectified[ch, i] = history[ch, i]
        for i in range(m):
            rectified[ch, h + i] = abs(filtered[ch, i])
    out = np.empty((m, c))
    for ch in range(c):
        row = rectified[ch]
        for i in range(m):
            out[i, ch] = _pairwise_sum(row, i, w) / w
    return out, rectified[:, m:].copy()


def warm_up() -> None:
    """Load (or compile, the first time on a machine) both kernels for the types the chain
    passes (C-ordered float64 arrays, an int64 index array, ints), where the chain is built
    rather than in a tick."""
    moving_means_at(np.zeros((0, 2)), np.zeros((3, 2)), np.arange(0, 3, 2), 2)
    rectified_means(np.zeros((2, 1)), np.zeros((2, 3)), 2)
