"""Scripted skeleton source: keyframes of named body poses, interpolated at the tracker rate.

A timeline's ``skeleton:`` section (see ``drivers.operator``) builds one of these. Each keyframe
has a time, a named pose (``body_poses.POSES``), optional per-joint overrides in the operator frame
[m], an optional tracking confidence, and ``lost: true`` to stop producing frames until the next
keyframe. Joints move linearly from one keyframe to the next; after the last keyframe the pose is
held. Optional Gaussian joint noise (seeded) imitates tracker jitter.
"""

from __future__ import annotations

import bisect
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ambidex.errors import DriverError
from drivers.interfaces import SkeletonFrame
from drivers.operator.body_poses import pose


@dataclass(frozen=True)
class SkeletonKeyframe:
    """One keyframe of a scripted skeleton.

    Attributes:
        t_s: time [s].
        joints_m: canonical joint -> position (3,) [m] in the operator frame.
        confidence: tracking confidence of every joint, in [0, 1].
        lost: no frames from this keyframe until the next one (tracking lost).
    """

    t_s: float
    joints_m: Mapping[str, np.ndarray]
    confidence: float = 1.0
    lost: bool = False


def keyframe(
    t_s: float,
    pose_name: str = "standing",
    joints: Mapping[str, Sequence[float]] | None = None,
    confidence: float = 1.0,
    lost: bool = False,
) -> SkeletonKeyframe:
    """A keyframe from a named pose with joint overrides."""
    joints_m = pose(pose_name)
    for name, p in (joints or {}).items():
        if name not in joints_m:
            raise DriverError(f"keyframe at {t_s} s overrides unknown joint '{name}'")
        v = np.asarray(p, dtype=float).reshape(-1)
        if v.shape != (3,):
            raise DriverError(f"keyframe at {t_s} s: joint '{name}' needs 3 values, got {list(p)}")
        joints_m[name] = v
    if not 0.0 <= confidence <= 1.0:
        raise DriverError(f"keyframe at {t_s} s: confidence {confidence} is not in [0, 1]")
    return SkeletonKeyframe(float(t_s), joints_m, float(confidence), bool(lost))


@dataclass
class ScriptedSkeletonSource:
    """A ``SkeletonSource`` playing keyframes at ``rate_hz``.

    Attributes:
        keyframes: in time order.
        rate_hz: tracker frame rate [Hz]. 30 Hz (Kinect).
        noise_m: standard deviation of Gaussian joint noise [m].
        seed: seeds the noise.
    """

    keyframes: Sequence[SkeletonKeyframe]
    rate_hz: float = 30.0
    noise_m: float = 0.0
    seed: int = 0
    _next: int = field(default=0, init=False)
    _rng: np.random.Generator = field(init=False)
    _pairs: dict[int, tuple[tuple[str, ...], np.ndarray, np.ndarray]] = field(
        default_factory=dict, init=False
    )
    _orders: dict[tuple[str, ...], tuple[np.ndarray, list[str]]] = field(
        default_factory=dict, init=False
    )
    """Per joint-name tuple: its rows in sorted name order and the sorted names (the noise)."""
    """Per keyframe index i: the joint names of keyframe i and, stacked (n, 3) in that order,
    its positions and those of keyframe i + 1 (its own where i + 1 lacks a joint)."""

    def __post_init__(self) -> None:
        if not self.keyframes:
            raise DriverError("a scripted skeleton needs at least one keyframe")
        times = [k.t_s for k in self.keyframes]
        if any(b < a for a, b in itertools.pairwise(times)):
            raise DriverError(f"skeleton keyframe times must not decrease: {times}")
        if self.rate_hz <= 0:
            raise DriverError(f"rate_hz must be > 0, got {self.rate_hz}")
        self._time_list: list[float] = [float(t) for t in times]
        self._rng = np.random.default_rng(self.seed)

    def frame_at(self, t_s: float) -> SkeletonFrame | None:
        """The (noise-free) frame at ``t_s``, or None where tracking is lost."""
        at = self._interpolated(t_s)
        if at is None:
            return None
        names, X, conf = at
        joints = dict(zip(names, X, strict=True))
        return SkeletonFrame(t_s, joints, dict.fromkeys(joints, conf))

    def _interpolated(self, t_s: float) -> tuple[tuple[str, ...], np.ndarray, float] | None:
        """The joint names, their stacked noise-free positions (n, 3) [m] and the confidence at
        ``t_s``; None where tracking is lost."""
        # bisect on the list: np.searchsorted's index (NaN too: after every time), without numpy
        i = bisect.bisect_right(self._time_list, t_s) - 1
        ks = self.keyframes
        if i < 0:
            a = b = ks[0]
            w = 0.0
        elif i >= len(ks) - 1:
            a = b = ks[-1]
            w = 0.0
        else:
            a, b = ks[i], ks[i + 1]
            w = (t_s - a.t_s) / (b.t_s - a.t_s) if b.t_s > a.t_s else 1.0
        if a.lost:
            return None
        names, A, B = self._pair(i, a, b)
        # one interpolation of the stacked joints (the same arithmetic per joint); rows as joints
        conf = a.confidence if b.lost else (1.0 - w) * a.confidence + w * b.confidence
        return names, (1.0 - w) * A + w * B, conf

    def _pair(
        self, i: int, a: SkeletonKeyframe, b: SkeletonKeyframe
    ) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        pair = self._pairs.get(i)
        if pair is None:
            names = tuple(a.joints_m)
            A = np.array([a.joints_m[n] for n in names], dtype=float).reshape(-1, 3)
            B = np.array([b.joints_m.get(n, a.joints_m[n]) for n in names], dtype=float)
            pair = self._pairs[i] = (names, A, B.reshape(-1, 3))
        return pair

    def read(self, now_s: float) -> list[SkeletonFrame]:
        """Every frame due since the last call, up to ``now_s`` [s], oldest first."""
        frames: list[SkeletonFrame] = []
        while self._next / self.rate_hz <= now_s + 1e-12:
            t = self._next / self.rate_hz
            self._next += 1
            at = self._interpolated(t)
            if at is None:
                continue
            names, X, conf = at
            if self.noise_m > 0:
                # noise drawn for the joints in name order, added to their rows in that order
                order, by_name = self._name_order(names)
                noise = self._rng.normal(0.0, self.noise_m, size=(len(names), 3))
                joints = dict(zip(by_name, X[order] + noise, strict=True))
            else:
                joints = dict(zip(names, X, strict=True))
            frames.append(SkeletonFrame(t, joints, dict.fromkeys(names, conf)))
        return frames

    def _name_order(self, names: tuple[str, ...]) -> tuple[np.ndarray, list[str]]:
        """The rows of ``names`` in sorted name order, and the sorted names (kept per tuple)."""
        order = self._orders.get(names)
        if order is None:
            by_name = sorted(names)
            index = {n: k for k, n in enumerate(names)}
            order = self._orders[names] = (np.array([index[n] for n in by_name]), by_name)
        return order
