"""Servo-rate guard latches: conditions checked on every servo step, reported on the next tick.

A controller calls ``monitors.observe(inp, status)`` at the end of each step; a latch that sees
its condition keeps the first :class:`GuardTrip` (time, value, threshold) until reset, so a
guard leaf ticking at the task rate still fails within one servo period of the condition.

Latches read the controller's status record by attribute: the squeeze force
(``squeeze_force_n`` of the DLS, ``contact_force_n`` of the hybrid controller), the task
frames' positions (``frame_positions_m``) and the measured joints (``ServoInput.q``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ambidex.errors import SkillError
from ambidex.servo import ServoInput


@dataclass(frozen=True)
class GuardTrip:
    """The first servo step on which a guard's condition held.

    Attributes:
        guard: which condition (``slip``, ``crush``, ``joint_limit``, ``workspace``).
        stamp_s: servo time of the step [s].
        value: the offending value [N, rad or m].
        threshold: the threshold it crossed [same unit].
        message: a sentence naming both and what they belong to.
    """

    guard: str
    stamp_s: float
    value: float
    threshold: float
    message: str


class ServoMonitor(Protocol):
    """Something a controller shows every servo step's input and status."""

    def observe(self, inp: ServoInput, status: object) -> None: ...


class MonitorList:
    """The monitors attached to one controller (attach and detach from leaves)."""

    def __init__(self) -> None:
        self._items: list[ServoMonitor] = []

    def attach(self, monitor: ServoMonitor) -> None:
        """Add a monitor (no-op if attached already)."""
        if all(m is not monitor for m in self._items):
            self._items.append(monitor)

    def detach(self, monitor: ServoMonitor) -> None:
        """Remove a monitor if attached."""
        self._items = [m for m in self._items if m is not monitor]

    def __contains__(self, monitor: object) -> bool:
        return any(m is monitor for m in self._items)

    def observe(self, inp: ServoInput, status: object) -> None:
        """Show every monitor this step."""
        for m in self._items:
            m.observe(inp, status)


class Latch:
    """Base of the latches: keeps the first trip until :meth:`reset`."""

    guard = "guard"

    def __init__(self) -> None:
        self.trip: GuardTrip | None = None

    def reset(self) -> None:
        """Clear the trip (a guard leaf does this in ``initialise``)."""
        self.trip = None

    def observe(self, inp: ServoInput, status: object) -> None:
        """Check one servo step (the base checks nothing)."""

    def _latch(self, stamp_s: float, value: float, threshold: float, message: str) -> None:
        if self.trip is None:
            self.trip = GuardTrip(self.guard, stamp_s, value, threshold, message)


def squeeze_force(status: object) -> float | None:
    """The squeeze or contact force of a controller status [N], NaN without a reading."""
    for name in ("squeeze_force_n", "contact_force_n"):
        value = getattr(status, name, None)
        if value is not None:
            return float(value)
    return None


class SlipLatch(Latch):
    """Trips when the squeeze force falls below ``min_force_n`` once it has been above it.

    A lost force reading (NaN) after the grasp is established trips too: the grasp can no longer
    be confirmed. With ``max_object_motion_m`` set, :meth:`observe_object` also trips when the
    object moves that far relative to a gripper since the first pose it was shown.
    """

    guard = "slip"

    def __init__(self, min_force_n: float, max_object_motion_m: float | None = None) -> None:
        """Args:
        min_force_n: slip threshold on the squeeze force [N] (> 0).
        max_object_motion_m: slip threshold on the object's motion in the gripper frame [m]
            (> 0); None: force only.
        """
        super().__init__()
        if min_force_n <= 0:
            raise SkillError(f"slip threshold must be > 0, got {min_force_n}")
        if max_object_motion_m is not None and max_object_motion_m <= 0:
            raise SkillError(f"slip object motion must be > 0 m, got {max_object_motion_m}")
        self.min_force_n = float(min_force_n)
        self.max_object_motion_m = max_object_motion_m
        self.armed = False
        self.p_gripper_object_ref_m: np.ndarray | None = None

    def reset(self) -> None:
        super().reset()
        self.armed = False
        self.p_gripper_object_ref_m = None

    def observe_object(
        self, stamp_s: float, T_world_gripper: np.ndarray, T_world_object: np.ndarray
    ) -> None:
        """Check the object's position in the gripper frame against the first one seen.

        Args:
            stamp_s: time of the estimate [s].
            T_world_gripper: gripper pose (4x4) [m].
            T_world_object: object pose estimate (4x4) [m].
        """
        if self.max_object_motion_m is None:
            return
        R_wg, p_wg = T_world_gripper[:3, :3], T_world_gripper[:3, 3]
        p_go = R_wg.T @ (np.asarray(T_world_object)[:3, 3] - p_wg)
        if self.p_gripper_object_ref_m is None:
            self.p_gripper_object_ref_m = p_go
            return
        moved = float(np.linalg.norm(p_go - self.p_gripper_object_ref_m))
        if moved > self.max_object_motion_m:
            self._latch(
                stamp_s,
                moved,
                self.max_object_motion_m,
                f"box moved {moved * 1000:.1f} mm relative to the gripper "
                f"(threshold {self.max_object_motion_m * 1000:.1f} mm)",
            )

    def observe(self, inp: ServoInput, status: object) -> None:
        f = squeeze_force(status)
        if f is None:
            return
        if not self.armed:
            self.armed = f >= self.min_force_n
            return
        if math.isnan(f):
            self._latch(inp.stamp_s, f, self.min_force_n, "squeeze force reading lost")
        elif f < self.min_force_n:
            self._latch(
                inp.stamp_s,
                f,
                self.min_force_n,
                f"squeeze force {f:.2f} N fell below the slip threshold {self.min_force_n:.2f} N",
            )


class CrushLatch(Latch):
    """Trips when the squeeze force exceeds ``max_force_n``."""

    guard = "crush"

    def __init__(self, max_force_n: float) -> None:
        super().__init__()
        if max_force_n <= 0:
            raise SkillError(f"crush threshold must be > 0, got {max_force_n}")
        self.max_force_n = float(max_force_n)

    def observe(self, inp: ServoInput, status: object) -> None:
        f = squeeze_force(status)
        if f is not None and f > self.max_force_n:
            self._latch(
                inp.stamp_s,
                f,
                self.max_force_n,
                f"squeeze force {f:.2f} N exceeds the crush threshold {self.max_force_n:.2f} N",
            )


class LimitLatch(Latch):
    """Trips when a measured joint comes within ``margin_rad`` of a limit, or a task frame
    leaves the axis-aligned workspace box ``[lower_m, upper_m]``."""

    guard = "limits"

    def __init__(
        self,
        joint_names: Sequence[str],
        q_min: np.ndarray,
        q_max: np.ndarray,
        margin_rad: float = 0.02,
        workspace_lower_m: np.ndarray | None = None,
        workspace_upper_m: np.ndarray | None = None,
    ) -> None:
        super().__init__()
        self._names = tuple(joint_names)
        self._lo = np.asarray(q_min, dtype=float) + margin_rad
        self._hi = np.asarray(q_max, dtype=float) - margin_rad
        self.margin_rad = float(margin_rad)
        self._ws_lo = None if workspace_lower_m is None else np.asarray(workspace_lower_m, float)
        self._ws_hi = None if workspace_upper_m is None else np.asarray(workspace_upper_m, float)

    def observe(self, inp: ServoInput, status: object) -> None:
        if self.trip is not None:
            return
        q = np.asarray(inp.q)
        bad = np.flatnonzero((q < self._lo) | (q > self._hi))
        if bad.size:
            k = int(bad[0])
            limit = self._lo[k] if q[k] < self._lo[k] else self._hi[k]
            self.guard = "joint_limit"
            self._latch(
                inp.stamp_s,
                float(q[k]),
                float(limit),
                f"joint {self._names[k]} at {q[k]:.3f} rad is within {self.margin_rad:.3f} rad "
                f"of its limit",
            )
            return
        if self._ws_lo is None or self._ws_hi is None:
            return
        for k, p in enumerate(getattr(status, "frame_positions_m", ()) or ()):
            p = np.asarray(p)
            out = np.flatnonzero((p < self._ws_lo) | (p > self._ws_hi))
            if out.size:
                a = int(out[0])
                bound = self._ws_lo[a] if p[a] < self._ws_lo[a] else self._ws_hi[a]
                self.guard = "workspace"
                self._latch(
                    inp.stamp_s,
                    float(p[a]),
                    float(bound),
                    f"task frame {k} at {np.round(p, 3).tolist()} m left the workspace "
                    f"({'xyz'[a]} bound {bound:.3f} m)",
                )
                return
