"""Streaming IIR filtering in second-order sections with state kept across blocks.

``scipy.signal.sosfilt(sos, x, zi=zi)`` validates its inputs, resolves an array namespace and
moves axes on every call: 150-600 us for a block of 15 samples of two channels, against a few
microseconds for the filtering itself. The EMG chain filters one such block per executive tick
(10 ms at 1500 Hz), so :class:`SosStream` checks the coefficients and the layout once and then
runs SciPy's own SOS kernel (the loop ``sosfilt`` calls, direct form II transposed per section)
on each block: the same arithmetic in the same order, so the output equals ``sosfilt``'s bit
for bit for any chunking.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from ambidex.errors import SkillError


@functools.cache
def _sos_kernel() -> Callable[..., Any] | None:
    """SciPy's compiled kernel behind ``sosfilt`` (private: the public function is the fallback),
    imported with the first filter: ``scipy.signal`` costs about a CPU second to import, which
    the systems without EMG (A, B) should not pay at start-up."""
    try:
        from scipy.signal._sosfilt import _sosfilt
    except ImportError:  # pragma: no cover - a SciPy that moved it
        return None
    return _sosfilt  # type: ignore[no-any-return]


class SosStream:
    """A second-order-section filter over ``n_channels`` channels, with its state.

    Args:
        sos: sections, shape (n_sections, 6): ``b0 b1 b2 a0 a1 a2`` with ``a0 = 1``
            (``scipy.signal.butter(..., output="sos")``).
        n_channels: independent channels filtered with the same sections.
    """

    def __init__(self, sos: np.ndarray, n_channels: int) -> None:
        s = np.array(sos, dtype=float, order="C")
        if s.ndim != 2 or s.shape[1] != 6 or s.shape[0] < 1:
            raise SkillError(f"sos must have shape (n_sections, 6), got {np.shape(sos)}")
        if not np.all(s[:, 3] == 1.0):
            raise SkillError(f"each section's a0 must be 1 (normalised), got {s[:, 3].tolist()}")
        if n_channels < 1:
            raise SkillError(f"n_channels must be >= 1, got {n_channels}")
        self.sos = s
        self.n_channels = n_channels
        self._kernel = _sos_kernel()
        self.reset()

    def reset(self) -> None:
        """Zero the state (the filter starts from silence)."""
        self._zi = np.zeros((self.n_channels, self.sos.shape[0], 2))

    @property
    def state(self) -> np.ndarray:
        """The filter state, shape (n_channels, n_sections, 2): SciPy's ``zi`` per channel.

        The live array, for a compiled chain that filters in place
        (``skills.operator.emg_envelope_kernel``); :meth:`reset` replaces it.
        """
        return self._zi

    def process(self, x: np.ndarray) -> np.ndarray:
        """Filter the next block, channel-major: ``x`` shape (n_channels, n) -> same shape.

        ``x`` is not modified; the state moves on to the end of the block.
        """
        y = np.array(x, dtype=float, order="C")  # the kernel filters in place
        if y.ndim != 2 or y.shape[0] != self.n_channels:
            raise SkillError(f"expected a block of shape ({self.n_channels}, n), got {np.shape(x)}")
        if self._kernel is None:  # pragma: no cover - see the import
            from scipy import signal

            y, zi = signal.sosfilt(self.sos, y, axis=-1, zi=self._zi.transpose(1, 0, 2))
            self._zi = np.ascontiguousarray(zi.transpose(1, 0, 2))
            return np.asarray(y)
        if y.shape[1]:
            self._kernel(self.sos, y, self._zi)
        return y
