"""Time-parameterised plans as samples, and their interpolation at the servo rate.

A plan callable (``pose_at(t)``, ``velocity_at(t)``) cannot cross a process boundary; its
samples can (``ambidex.session.FollowPlan``). :func:`sample_plans` samples k plans on one time
grid; :class:`PlanInterpolator` plays the samples back on the driver side: position and
velocity linearly, rotation along the geodesic between neighbouring samples (slerp, as the
rotation vector of ``R_i^T R_{i+1}`` scaled by the fraction), holding the last sample after
the end. At the default 1 ms grid the playback equals the plans' own 1 ms position tables
(:data:`skills.planning.human_like.TABLE_DT_S`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.spatial.transform import Rotation

from ambidex.errors import SkillError

DEFAULT_SAMPLE_DT_S = 1e-3
"""Sample period of a plan sent to the servo loop [s] (the human-like plan's table period)."""


class TimedPath(Protocol):
    """A time-parameterised path with a duration [s] and vectorised samples: poses (m, 4, 4)
    [m] and linear velocities (m, 3) [m/s] at times (m,) [s] (the plans of
    :mod:`skills.planning.human_like`)."""

    @property
    def duration_s(self) -> float: ...

    def samples(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class PlanSamples:
    """k plans sampled on one time grid (the payload of ``FollowPlan``).

    Attributes:
        stamps_s: sample times from the plans' start [s], shape (m,), increasing, first 0.
        poses: sampled poses ``T_world_frame``, shape (m, k, 4, 4) [m].
        velocities_m_s: sampled linear velocities, world axes, shape (m, k, 3) [m/s].
    """

    stamps_s: np.ndarray
    poses: np.ndarray
    velocities_m_s: np.ndarray


def sample_plans(plans: Sequence[TimedPath], dt_s: float = DEFAULT_SAMPLE_DT_S) -> PlanSamples:
    """Sample every plan from 0 to the longest duration, ``dt_s`` apart, the end included.

    Args:
        plans: k >= 1 plans (a shorter one holds its end pose, velocity 0 after its end).
        dt_s: sample period [s] (> 0).

    Raises:
        SkillError: no plans, a non-positive period, or a plan without a positive duration.
    """
    if not plans:
        raise SkillError("sample_plans: need at least one plan")
    if not dt_s > 0:
        raise SkillError(f"sample_plans: sample period must be > 0, got {dt_s}")
    durations = [float(p.duration_s) for p in plans]
    if min(durations) <= 0 or not all(math.isfinite(d) for d in durations):
        raise SkillError(f"sample_plans: every duration must be finite and > 0, got {durations}")
    n = max(2, math.ceil(max(durations) / dt_s - 1e-9) + 1)
    stamps = np.linspace(0.0, (n - 1) * dt_s, n)
    stamps[-1] = min(stamps[-1], max(durations))
    poses = np.empty((n, len(plans), 4, 4))
    velocities = np.empty((n, len(plans), 3))
    for k, plan in enumerate(plans):
        poses[:, k], velocities[:, k] = plan.samples(stamps)
    return PlanSamples(stamps, poses, velocities)


_BLOCK = 128
"""Samples per block converted to float lists at a time (see :meth:`PlanInterpolator._block`)."""

_Block = tuple[list[list[list[list[float]]]], list[list[list[float]]], list[list[list[float]]]]
"""Poses, velocities and rotation vectors of one block, per sample and frame."""


class PlanInterpolator:
    """Playback of sampled plans at any time: poses and velocities of the k frames."""

    def __init__(
        self, stamps_s: np.ndarray, poses: np.ndarray, velocities_m_s: np.ndarray | None = None
    ) -> None:
        """Args:
        stamps_s: sample times [s], shape (m,), m >= 1, strictly increasing, first 0.
        poses: poses (m, k, 4, 4) [m].
        velocities_m_s: linear velocities (m, k, 3) [m/s], or None (zero).

        Raises:
            SkillError: shapes that do not agree, stamps not increasing from 0, non-finite values.
        """
        t = np.array(stamps_s, dtype=float).reshape(-1)
        P = np.array(poses, dtype=float)
        if P.ndim != 4 or P.shape[0] != t.size or P.shape[2:] != (4, 4) or P.shape[1] < 1:
            raise SkillError(
                f"plan: poses must have shape (m, k, 4, 4) with m = {t.size} stamps, got {P.shape}"
            )
        if t.size < 1 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise SkillError("plan: stamps must start at 0 s and strictly increase")
        V = (
            np.zeros((t.size, P.shape[1], 3))
            if velocities_m_s is None
            else np.array(velocities_m_s, dtype=float)
        )
        if V.shape != (t.size, P.shape[1], 3):
            raise SkillError(
                f"plan: velocities must have shape {(t.size, P.shape[1], 3)}, got {V.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(P)) and np.all(np.isfinite(V))):
            raise SkillError("plan: stamps, poses and velocities must be finite")
        self._t = t
        self._P = P
        self._V = V
        self._k = P.shape[1]
        # rotation vector from each sample to the next, per frame (body axes of sample i)
        self._ts: list[float] = t.tolist()
        self._blocks: dict[int, _Block] = {}
        self._uniform = t.size > 1 and bool(np.allclose(np.diff(t), t[1] - t[0], rtol=1e-9, atol=0))
        self._step = float(t[1] - t[0]) if t.size > 1 else 1.0
        self._rotvec = np.empty((max(t.size - 1, 0), self._k, 3))
        """Every interval's rotation vector, filled block by block (:meth:`_block`)."""
        self._have = np.zeros(max(t.size - 2, 0) // _BLOCK + 1, dtype=np.bool_)
        """Per block of :data:`_BLOCK` intervals: whether ``_rotvec`` holds it."""

    @property
    def duration_s(self) -> float:
        """Time of the last sample [s]."""
        return float(self._t[-1])

    @property
    def n_frames(self) -> int:
        """Number of frames k."""
        return self._k

    def at(self, t_s: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Poses (4x4 each, fresh) and velocities (3,) of the k frames at ``t_s`` [s].

        Before 0: the first sample; after the end: the last pose with zero velocity.
        """
        t = self._t
        if t_s >= t[-1]:
            return [self._P[-1, j].copy() for j in range(self._k)], [
                np.zeros(3) for _ in range(self._k)
            ]
        if t_s <= 0.0:
            return [self._P[0, j].copy() for j in range(self._k)], [
                self._V[0, j].copy() for j in range(self._k)
            ]
        if self._uniform:
            i = min(int(t_s / self._step), len(self._ts) - 2)
            if self._ts[i] > t_s:  # float rounding at a sample boundary
                i -= 1
        else:
            i = int(np.searchsorted(t, t_s, side="right")) - 1
        t0, t1 = self._ts[i], self._ts[i + 1]
        a = (t_s - t0) / (t1 - t0)
        b = 1.0 - a
        n_block, j0 = divmod(i, _BLOCK)
        block = self._blocks.get(n_block)
        if block is None:
            block = self._block(n_block)
        P, V, R = block
        start, end, rotation = P[j0], P[j0 + 1], R[j0]
        v_start, v_end = V[j0], V[j0 + 1]
        poses, velocities = [], []
        for j in range(self._k):
            (r00, r01, r02, x0), (r10, r11, r12, y0), (r20, r21, r22, z0), _ = start[j]
            x1, y1, z1 = end[j][0][3], end[j][1][3], end[j][2][3]
            s00, s01, s02, s10, s11, s12, s20, s21, s22 = _rodrigues(rotation[j], a)
            poses.append(
                np.array(
                    [
                        [
                            r00 * s00 + r01 * s10 + r02 * s20,
                            r00 * s01 + r01 * s11 + r02 * s21,
                            r00 * s02 + r01 * s12 + r02 * s22,
                            b * x0 + a * x1,
                        ],
                        [
                            r10 * s00 + r11 * s10 + r12 * s20,
                            r10 * s01 + r11 * s11 + r12 * s21,
                            r10 * s02 + r11 * s12 + r12 * s22,
                            b * y0 + a * y1,
                        ],
                        [
                            r20 * s00 + r21 * s10 + r22 * s20,
                            r20 * s01 + r21 * s11 + r22 * s21,
                            r20 * s02 + r21 * s12 + r22 * s22,
                            b * z0 + a * z1,
                        ],
                        [0.0, 0.0, 0.0, 1.0],
                    ]
                )
            )
            u0, u1, u2 = v_start[j]
            w0, w1, w2 = v_end[j]
            velocities.append(np.array([b * u0 + a * w0, b * u1 + a * w1, b * u2 + a * w2]))
        return poses, velocities

    def _block(self, b: int) -> _Block:
        """Samples ``b * _BLOCK .. (b + 1) * _BLOCK`` (one more than a block: the last
        interval's end) as nested float lists with the rotation vector of each interval (body
        axes of its start), converted when first played: converting every sample up front
        costs milliseconds in the command, a block ~0.1 ms at its first servo step."""
        lo, hi = b * _BLOCK, (b + 1) * _BLOCK + 1
        R = self._P[lo:hi, :, :3, :3]
        relative = np.einsum("ijba,ijbc->ijac", R[:-1], R[1:]).reshape(-1, 3, 3)
        rotvec = Rotation.from_matrix(relative).as_rotvec().reshape(R.shape[0] - 1, self._k, 3)
        self._rotvec[lo : lo + rotvec.shape[0]] = rotvec
        self._have[b] = True
        block = (self._P[lo:hi].tolist(), self._V[lo:hi].tolist(), rotvec.tolist())
        if len(self._blocks) > 2:
            self._blocks.clear()
        self._blocks[b] = block
        return block

    def sample_ahead(
        self, stamps_s: np.ndarray, t0_s: float, frame: int = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Frame ``frame``'s poses (n, 4, 4) and velocities (n, 3) [m/s] at the times
        ``stamps_s - t0_s`` [s], as :meth:`at` gives them (the same bits, one compiled call:
        ``skills.planning.plan_kernel``), for the leading times before the plan's end (a time
        at or past it, or a non-finite velocity, ends the rows).

        Raises:
            SkillError: no such frame.
        """
        if not 0 <= frame < self._k:
            raise SkillError(f"plan: frame {frame} of {self._k} frames")
        from skills.planning.plan_kernel import NEEDS_NOTHING, sample_ahead

        stamps = np.ascontiguousarray(stamps_s, dtype=float)
        n = stamps.shape[0]
        poses, velocities = np.empty((n, 4, 4)), np.empty((n, 3))
        done = 0
        while True:
            done, need = sample_ahead(
                self._t, self._P, self._V, self._rotvec, self._have, _BLOCK, self._uniform,
                self._step, stamps, float(t0_s), frame, done, poses, velocities,
            )  # fmt: skip
            if need == NEEDS_NOTHING:
                return poses[:done], velocities[:done]
            self._block(int(need))

    def finished(self, t_s: float) -> bool:
        """Whether ``t_s`` [s] is at or past the last sample."""
        return t_s >= self._t[-1]


def _rodrigues(r: Sequence[float], a: float) -> tuple[float, ...]:
    """Row-major entries (9) of the rotation matrix of the rotation vector ``a r`` [rad]
    (Rodrigues, on floats: at servo rate a few numpy calls cost more than this arithmetic)."""
    x, y, z = a * r[0], a * r[1], a * r[2]
    angle2 = x * x + y * y + z * z
    if angle2 < 1e-24:
        return (1.0, -z, y, z, 1.0, -x, -y, x, 1.0)
    angle = math.sqrt(angle2)
    s = math.sin(angle) / angle
    c = (1.0 - math.cos(angle)) / angle2
    return (
        1.0 - c * (y * y + z * z),
        c * x * y - s * z,
        c * x * z + s * y,
        c * x * y + s * z,
        1.0 - c * (x * x + z * z),
        c * y * z - s * x,
        c * x * z - s * y,
        c * y * z + s * x,
        1.0 - c * (x * x + y * y),
    )
