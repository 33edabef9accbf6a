"""The envelope chain of one chunk in one compiled call (numba): filter, rectify, moving mean.

``skills.operator.emg_envelope`` filtered a chunk with SciPy's SOS kernel
(``skills.operator.emg_filter.SosStream``) and then rectified and averaged it with
``skills.operator.emg_smoothing.rectified_means``: two compiled calls with the transposes, copies
and checks around them, on 15 samples of two channels per tick. :func:`envelope_chunk` does the
same arithmetic in one call, in the same order, so its floats are the two-call chain's bit for
bit (``tests/skills/operator/test_emg_envelope_kernel.py`` compares them over synthetic and
recorded EMG in uneven chunks, state carried across chunks):

- the filter is SciPy's ``_sosfilt`` loop (direct form II transposed per section, the sections
  in order): ``y = b0 x + z0``, ``z0 = (b1 x - a1 y) + z1``, ``z1 = b2 x - a2 y``;
- the rectified samples are averaged per window by ``emg_smoothing.rectified_means`` itself
  (the chain's second call: numpy's pairwise summation order).

No ``fastmath`` (it would reorder the sums); ``cache=True`` keeps the machine code beside this
file. Numba keys that cache on this file alone, so the hash of ``emg_smoothing``'s source (the
kernels called here) is a closure constant of both functions, which numba's cache key includes:
an edited callee recompiles instead of loading stale machine code (as
``drivers.mujoco.servo_batch`` and ``skills.control.hybrid_kernel`` do).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from ambidex.kernel_sources import sources_hash
from skills.operator import emg_smoothing
from skills.operator.emg_smoothing import moving_means_at, rectified_means

_DEPENDS = sources_hash(emg_smoothing)
"""The source of the kernels called here (see the module docstring)."""


def _build() -> tuple[Any, Any]:  # the closure's only cell is the callees' hash
    depends = _DEPENDS

    @njit(cache=True)
    def envelope_chunk(
        sos: np.ndarray, zi: np.ndarray, history: np.ndarray, samples: np.ndarray, w: int
    ) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled; tested through its output
        """Envelope of the next samples, filter state and window carried in and out.

        Args:
            sos: the filter's sections, shape (s, 6), ``b0 b1 b2 1 a1 a2`` (checked by the caller).
            zi: the filter state per channel, shape (c, s, 2); moved on to the chunk's end in place.
            history: the last ``w - 1`` rectified filtered samples, channel-major, shape (c, w - 1).
            samples: the raw chunk, sample-major, shape (m, c) (not modified).
            w: the moving-mean length in samples (>= 1).

        Returns:
            The envelope ending at each new sample, shape (m, c), and the next history, shape
            (c, w - 1).
        """
        if len(depends) == 0:  # never: keeps the callees' hash in the cache key
            w = 1
        m, c = samples.shape
        n_sections = sos.shape[0]
        filtered = np.empty((c, m))
        for ch in range(c):
            for i in range(m):
                x_cur = samples[i, ch]
                for s in range(n_sections):
                    x_new = sos[s, 0] * x_cur + zi[ch, s, 0]
                    zi[ch, s, 0] = sos[s, 1] * x_cur - sos[s, 4] * x_new + zi[ch, s, 1]
                    zi[ch, s, 1] = sos[s, 2] * x_cur - sos[s, 5] * x_new
                    x_cur = x_new
                filtered[ch, i] = x_cur
        return rectified_means(history, filtered, w)  # the two-call chain's own second call

    @njit(cache=True)
    def envelope_levels_chunk(
        sos: np.ndarray,
        zi: np.ndarray,
        history: np.ndarray,
        samples: np.ndarray,
        w: int,
        smooth_history: np.ndarray,
        first: int,
        stride: int,
        smooth_n: int,
        rest: np.ndarray,
        span: np.ndarray,
    ) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool
    ]:  # pragma: no cover - compiled; tested through its output
        """:func:`envelope_chunk` and the contraction detector's smoothing of it in one call.

        The detector (``skills.operator.emg_contraction``) examines every ``stride``-th sample of
        the envelope from ``first`` on: the mean over ``smooth_n`` envelope samples ending there
        (``emg_smoothing.moving_means_at``) and its activity ``(level - rest) / span``, numpy's
        elementwise arithmetic on each value.

        Args:
            sos, zi, history, samples, w: as :func:`envelope_chunk` (two channels).
            smooth_history: the detector's kept envelope samples, shape (h, 2), h < smooth_n.
            first: index in the chunk of the first examined sample; stride: samples between them.
            smooth_n: the detector's smoothing length in samples.
            rest, span: per channel (2,): the rest level and the weak threshold minus rest.

        Returns:
            The picked indices (p,), their smoothed levels (p, 2) and activities (p, 2), the
            envelope's and the detector's next histories, and whether the envelope is all finite.
        """
        if len(depends) == 0:  # never: keeps the callees' hash in the cache key
            w = 1
        # the module's global (a dispatcher in the closure would change the cache key)
        env, history = _envelope_chunk(sos, zi, history, samples, w)
        finite = True
        for i in range(env.shape[0]):
            for ch in range(env.shape[1]):
                if not np.isfinite(env[i, ch]):
                    finite = False
        picked = np.arange(first, env.shape[0], stride)
        levels, smooth_history = moving_means_at(smooth_history, env, picked, smooth_n)
        activity = np.empty_like(levels)
        for r in range(levels.shape[0]):
            for ch in range(2):
                activity[r, ch] = (levels[r, ch] - rest[ch]) / span[ch]
        return picked, levels, activity, history, smooth_history, finite

    return envelope_chunk, envelope_levels_chunk


envelope_chunk, envelope_levels_chunk = _build()
_envelope_chunk = envelope_chunk
"""What :func:`envelope_levels_chunk` calls (a global, resolved when it compiles)."""


def warm_up() -> None:
    """Load (or compile, the first time on a machine) the kernel for the types the envelope
    passes (C-ordered float64 arrays, an int), where the chain is built rather than in a tick."""
    envelope_chunk(
        np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]]),
        np.zeros((2, 1, 2)),
        np.zeros((2, 1)),
        np.zeros((3, 2)),
        2,
    )
    envelope_levels_chunk(
        np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]]),
        np.zeros((2, 1, 2)),
        np.zeros((2, 1)),
        np.zeros((3, 2)),
        2,
        np.zeros((0, 2)),
        0,
        2,
        2,
        np.zeros(2),
        np.ones(2),
    )
