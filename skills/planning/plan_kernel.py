"""A sampled plan's playback at many times in one compiled call (``PlanInterpolator.sample_ahead``).

:func:`sample_ahead` does per time what :meth:`skills.planning.sampled_plan.PlanInterpolator.at`
does on Python floats, with the same IEEE operations in the same order (linear position and
velocity, the rotation vector of each interval scaled by the fraction through Rodrigues'
formula with ``sqrt`` / ``sin`` / ``cos`` of the C library, the 3x3 product summed left to
right), so the same bits (``tests/skills/planning/test_sampled_plan_ahead.py`` compares them).
A batch of servo periods (``drivers.mujoco.servo_batch``) samples a plan for all of its periods
at once instead of one Python call per period and session.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NEEDS_NOTHING = -1
""":func:`sample_ahead`'s ``need`` when every asked-for time was sampled or it stopped at the
plan's end or a non-finite velocity."""


@njit(cache=True, nogil=True)
def sample_ahead(  # type: ignore[no-untyped-def]
    ts, P, V, R, have, block, uniform, step, stamps, t0, frame, start, poses, velocities
):  # fmt: skip
    """Frame ``frame``'s pose and velocity at ``stamps[n] - t0`` [s] for n from ``start``,
    into ``poses`` (n, 4, 4) and ``velocities`` (n, 3), up to the first time at or past the
    plan's end (``ts[-1]``) or with a non-finite velocity.

    Args:
        ts: sample times (m,) [s]; P: poses (m, k, 4, 4); V: velocities (m, k, 3).
        R: each interval's rotation vector (m - 1, k, 3), valid in blocks marked in ``have``
            (``block`` intervals each).
        uniform: whether the samples are ``step`` [s] apart.

    Returns:
        (rows sampled from 0, the block of rotation vectors to compute first or
        :data:`NEEDS_NOTHING`): a needed block stops the sampling at its first time; call
        again from the returned row once it is computed.
    """
    m = ts.shape[0]
    end = ts[m - 1]
    n = start
    while n < stamps.shape[0]:
        t_s = stamps[n] - t0
        if t_s >= end:
            return n, NEEDS_NOTHING
        if t_s <= 0.0:
            for r in range(4):
                for c in range(4):
                    poses[n, r, c] = P[0, frame, r, c]
            for c in range(3):
                velocities[n, c] = V[0, frame, c]
        else:
            if uniform:
                i = min(int(t_s / step), m - 2)
                if ts[i] > t_s:  # float rounding at a sample boundary
                    i -= 1
            else:
                i = np.searchsorted(ts, t_s, side="right") - 1
            if not have[i // block]:
                return n, i // block
            t_a, t_b = ts[i], ts[i + 1]
            a = (t_s - t_a) / (t_b - t_a)
            b = 1.0 - a
            x, y, z = a * R[i, frame, 0], a * R[i, frame, 1], a * R[i, frame, 2]
            angle2 = x * x + y * y + z * z
            if angle2 < 1e-24:
                s00, s01, s02, s10, s11, s12, s20, s21, s22 = 1.0, -z, y, z, 1.0, -x, -y, x, 1.0
            else:
                angle = math.sqrt(angle2)
                s = math.sin(angle) / angle
                c = (1.0 - math.cos(angle)) / angle2
                s00 = 1.0 - c * (y * y + z * z)
                s01 = c * x * y - s * z
                s02 = c * x * z + s * y
                s10 = c * x * y + s * z
                s11 = 1.0 - c * (x * x + z * z)
                s12 = c * y * z - s * x
                s20 = c * x * z - s * y
                s21 = c * y * z + s * x
                s22 = 1.0 - c * (x * x + y * y)
            for r in range(3):
                r0, r1, r2 = P[i, frame, r, 0], P[i, frame, r, 1], P[i, frame, r, 2]
                poses[n, r, 0] = r0 * s00 + r1 * s10 + r2 * s20
                poses[n, r, 1] = r0 * s01 + r1 * s11 + r2 * s21
                poses[n, r, 2] = r0 * s02 + r1 * s12 + r2 * s22
                poses[n, r, 3] = b * P[i, frame, r, 3] + a * P[i + 1, frame, r, 3]
            poses[n, 3, 0] = 0.0
            poses[n, 3, 1] = 0.0
            poses[n, 3, 2] = 0.0
            poses[n, 3, 3] = 1.0
            for c in range(3):
                velocities[n, c] = b * V[i, frame, c] + a * V[i + 1, frame, c]
        for c in range(3):
            if not math.isfinite(velocities[n, c]):
                return n, NEEDS_NOTHING
        n += 1
    return n, NEEDS_NOTHING
