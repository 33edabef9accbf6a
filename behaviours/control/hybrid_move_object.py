"""``hybrid_move_object`` leaf: move the squeezed box rigidly with both tips (system B).

Takes the squeezing sessions over from ``session_in`` (written by ``hybrid_squeeze``). Every
arm's target and pinned contact point move by the same rigid displacement of the box (default:
lift 10 cm straight up) along a minimum-jerk profile of ``duration_s``, retargeted every tick
with the profile's velocity (so the impedance damps the velocity error), while the force loops
keep squeezing; used for lift, hold (zero displacement) and put-down. The leaf never looks at
the box itself: the box moves with the tips that squeeze it.

Put-down (``stop_at_touchdown``), a guarded placing: the impedance lets a carrying tip sag below
its target by its share of the weight over the stiffness (``sag0``, measured at the start, the
arms at rest). When the object lands, the support takes the weight and the sag recovers: once the
arms' mean sag has recovered by ``touchdown_fraction`` the object touches (a box tilted in the
grasp touches with one edge first, 5-30 mm above flat). From there the targets go on down slowly
(``landing_speed_m_s``) to the profile's end, so the box turns flat on its edge gently, and at
the end every target is held where its tip is along z: the tips stop pressing the box into the
support (by the stiffness times the box's drop in the grasp, ~3-6 N per arm) before it is let go.
At the profile's speed (~6 cm/s at touchdown) the box slapped flat and, with 1500 N/m, the
squeeze dipped below the slip guard's 5 N.

Task metrics (on success, halt or failure), from the sessions' snapshots at every tick: each
arm's force error against the sessions' f_d (``skills.metrics.force_error_stats``), the tips'
mean rise during the leaf (``tips_max_rise_m``: the lift the tips made, the box's lift if it did
not slip), and, against the tips' positions stored on ``tips_start_key`` by an earlier move
(e.g. the lift), where the tips ended up (``tips_offset_m``: the placement, mean of the arms);
with ``stop_at_touchdown``, ``touchdown_s`` and ``landed_s`` (times into the motion at which the
object touched and the targets reached the end height; null if not reached) and ``sag_start_m``
(the arms' mean sag at the start), and the signal ``<name>.sag_m`` (the arms' mean sag while
lowering, until touchdown).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.session import SetContact, SetTargets
from behaviours.control.arms_leaf import ArmsLeaf
from behaviours.registry import bb_read, bb_write, register_leaf
from skills.metrics import force_error_stats
from skills.planning.human_like import MinimumJerkPlan


class HybridMoveObjectParams(BaseModel):
    """Parameters of ``hybrid_move_object``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arms: tuple[str, ...] = Field(
        default=("left", "right"), min_length=1, description="squeezing arms"
    )
    session_in: str = bb_read("/ctl/grasp", "the squeezing sessions: {arm: hybrid session}")
    displacement_m: tuple[float, float, float] = Field(
        default=(0.0, 0.0, 0.10), description="box translation in the world (lift: +z) [m]"
    )
    duration_s: float = Field(default=2.0, gt=0, le=30, description="duration of the motion [s]")
    settle_s: float = Field(
        default=0.5, ge=0, description="wait after the motion before success [s]"
    )
    tips_start_key: str = bb_write(
        "", "where to store the tips' points at the start: {arm: (3,)} [m]; '' = nowhere"
    )
    tips_reference_key: str = bb_read(
        "", "tips' points {arm: (3,)} [m] the final points are compared with; '' = the start"
    )
    stop_at_touchdown: bool = Field(
        default=False,
        description="lowering: stop and hold the tips where they are once the support takes "
        "the object's weight (the tips' sag recovered by touchdown_fraction)",
    )
    touchdown_fraction: float = Field(
        default=0.5, gt=0, lt=1, description="recovered fraction of the sag that is touchdown [1]"
    )
    landing_speed_m_s: float = Field(
        default=0.01, gt=0, le=0.1, description="lowering speed after touchdown [m/s]"
    )
    min_sag_m: float = Field(
        default=0.001,
        gt=0,
        description="a start sag smaller than this carries no measurable weight: no touchdown "
        "detection, the profile runs to its end [m]",
    )


@register_leaf("hybrid_move_object", HybridMoveObjectParams, category="control")
class HybridMoveObject(ArmsLeaf):
    """Translate the squeezed box with every tip's target on a minimum-jerk profile."""

    params: HybridMoveObjectParams

    def __init__(self, name: str, params: HybridMoveObjectParams) -> None:
        super().__init__(name, params, session_in=params.session_in)
        for key, access in (
            (params.tips_start_key, py_trees.common.Access.WRITE),
            (params.tips_reference_key, py_trees.common.Access.READ),
        ):
            if key:
                self._bb.register_key(key, access=access)
        self._plans: dict[str, MinimumJerkPlan] = {}
        self._forces: dict[str, list[float]] = {}
        self._f_d: dict[str, float] = {}
        self._start_m: dict[str, np.ndarray] = {}
        self._reference_m: dict[str, np.ndarray] = {}
        self._last_m: dict[str, np.ndarray] = {}
        self._max_rise_m = 0.0
        self._sag0_m = 0.0
        self._hold: dict[str, np.ndarray] | None = None
        self._touchdown_s: float | None = None
        self._landed_s: float | None = None
        self._touch_z_m: dict[str, float] = {}
        self._end_z_m: dict[str, float] = {}
        self._sag_signal = f"{name}.sag_m"

    def initialise(self) -> None:
        """Take the sessions over; plan each target's motion from where it is now."""
        p = self.params
        self._problem = None
        self._handles = {}
        self._plans = {}
        self._forces = {}
        self._f_d = {}
        self._start_m = {}
        self._last_m = {}
        self._max_rise_m = 0.0
        self._hold = None
        self._touchdown_s = None
        self._landed_s = None
        self._touch_z_m = {}
        self._end_z_m = {}
        self.start_clock()
        handles = self.sessions_in()
        if handles is None:
            return
        self._handles = handles
        statuses = self.statuses()
        if self.problem(statuses) is not None:
            return
        for arm, s in statuses.items():
            if not s.setpoints or not s.frame_poses:
                self._problem = f"the session of arm '{arm}' has no target to move"
                return
            T0 = np.array(s.setpoints[0])
            T1 = T0.copy()
            T1[:3, 3] += p.displacement_m
            self._plans[arm] = plan = MinimumJerkPlan(T0, T1, p.duration_s)
            self._end_z_m[arm] = float(plan.pose_at(p.duration_s)[2, 3])
            self._forces[arm] = []
            self._f_d[arm] = float(s.detail.get("force_n", 0.0))
            self._start_m[arm] = np.array(s.frame_poses[0][:3, 3])
        self._sag0_m = _mean([_sag_m(s) for s in statuses.values()])
        start = {a: x.copy() for a, x in self._start_m.items()}
        for x in start.values():
            x.setflags(write=False)
        if p.tips_start_key:
            self._bb.set(p.tips_start_key, start)
        ref = p.tips_reference_key
        if ref and self._bb.exists(ref):
            self._reference_m = {a: np.array(x) for a, x in dict(self._bb.get(ref)).items()}
        else:
            self._reference_m = start

    def update(self) -> Status:
        """Move the targets along the profile; succeed after it ends and settles."""
        p = self.params
        statuses = self.statuses()
        problem = self.problem(statuses)
        if problem is not None:
            self.feedback_message = problem
            return Status.FAILURE
        self._watch(statuses)
        t = self.elapsed_s()
        self._land(statuses, t)
        for arm, plan in self._plans.items():
            T, v = self._target(arm, plan, t)
            if not self.command(arm, SetTargets((T,), (v,)), SetContact(T[:3, 3])):
                self.feedback_message = self._problem or ""
                return Status.FAILURE
        if self._landed_s is not None and t >= self._landed_s + p.settle_s:
            self.feedback_message = (
                f"touched {self._touchdown_s:.2f} s into the motion, landed {self._landed_s:.2f} "
                "s; tips held where they are"
            )
            return Status.SUCCESS
        if self._touchdown_s is None and t >= p.duration_s + p.settle_s:
            forces = [round(f[-1], 2) for f in self._forces.values() if f]
            self.feedback_message = f"moved by {list(p.displacement_m)} m, forces {forces} N"
            return Status.SUCCESS
        self.feedback_later("moving ({:.0f} %)", min(t / p.duration_s, 1.0) * 100)
        return Status.RUNNING

    def _target(self, arm: str, plan: MinimumJerkPlan, t: float) -> tuple[np.ndarray, np.ndarray]:
        """This tick's target pose and velocity of ``arm``: the profile; after touchdown the
        slow landing (not below the profile's end); once landed, held on the tip."""
        if self._hold is not None:
            return self._hold[arm], np.zeros(3)
        T = plan.pose_at(t)
        if self._touchdown_s is None:
            return T, plan.velocity_at(t)
        v = np.zeros(3)
        z = self._touch_z_m[arm] - self.params.landing_speed_m_s * (t - self._touchdown_s)
        end_z = self._end_z_m[arm]
        if z > end_z:
            v[2] = -self.params.landing_speed_m_s
        T[2, 3] = max(z, end_z)
        return T, v

    def _land(self, statuses: dict[str, Any], t: float) -> None:
        """Advance the guarded placing: touchdown (the sag recovered by ``touchdown_fraction``),
        then the slow landing to the profile's end, then the targets held on the tips."""
        p = self.params
        if not p.stop_at_touchdown or self._hold is not None or self._sag0_m > -p.min_sag_m:
            return
        if self._touchdown_s is not None:
            drop = p.landing_speed_m_s * (t - self._touchdown_s)
            if all(self._touch_z_m[a] - drop <= self._end_z_m[a] for a in self._plans):
                self._landed_s = t
                self._hold = {
                    arm: _held_on_tip(self._target(arm, plan, t)[0], statuses[arm])
                    for arm, plan in self._plans.items()
                }
            return
        fresh = [s for s in statuses.values() if s.stepped and s.setpoints and s.frame_poses]
        if len(fresh) != len(self._plans):
            return
        sag = _mean([_sag_m(s) for s in fresh])
        self.ctx.metrics.signal(self._sag_signal, sag)
        if sag - self._sag0_m >= p.touchdown_fraction * -self._sag0_m:
            self._touchdown_s = t
            self._touch_z_m = {
                arm: float(plan.pose_at(t)[2, 3]) for arm, plan in self._plans.items()
            }

    def _watch(self, statuses: dict[str, Any]) -> None:
        """Keep each arm's force and the tips' rise from this tick's snapshots."""
        rises = []
        for arm, s in statuses.items():
            if arm not in self._forces or not s.stepped or s.squeeze_force_n is None:
                continue
            self._forces[arm].append(float(s.squeeze_force_n))
            x = np.array(s.frame_poses[0][:3, 3])
            self._last_m[arm] = x
            rises.append(float(x[2] - self._reference_m[arm][2]))
        if rises:
            self._max_rise_m = max(self._max_rise_m, _mean(rises))

    def halt(self, new_status: Status) -> None:
        """Report the metrics (the squeeze keeps running: the sessions stay with the key)."""
        if self._plans and new_status is not Status.SUCCESS:
            self._watch(self.statuses())
        report = self.ctx.metrics.report
        for arm, forces in self._forces.items():
            if forces:
                stats = force_error_stats(np.array(forces), self._f_d[arm])
                report(f"{self.name}.{arm}.force_error_n", _rounded(dataclasses.asdict(stats)))
        if self.params.stop_at_touchdown and self._plans:
            report(f"{self.name}.sag_start_m", round(self._sag0_m, 5))
            for what, when in (("touchdown", self._touchdown_s), ("landed", self._landed_s)):
                report(f"{self.name}.{what}_s", None if when is None else round(when, 3))
        if self._last_m:
            offsets = [self._last_m[a] - self._reference_m[a] for a in self._last_m]
            report(f"{self.name}.tips_max_rise_m", round(self._max_rise_m, 5))
            report(
                f"{self.name}.tips_offset_m",
                [round(float(v), 5) for v in np.mean(offsets, axis=0)],
            )
        self._forces = {}
        self._last_m = {}


def _mean(values: list[float]) -> float:
    """``float(np.mean(values))``, on floats for the few values of a tick (one per arm): numpy
    adds fewer than 8 values left to right from 0.0 (more: in 8 interleaved partial sums)."""
    if not values or len(values) >= 8:
        return float(np.mean(values))
    total = 0.0
    for v in values:
        total += v
    return total / len(values)


def _sag_m(status: Any) -> float:
    """How far the arm's point of interest is above its target along the world z [m] (a
    carrying arm's is negative: its share of the weight over the stiffness)."""
    return float(status.frame_poses[0][2, 3] - status.setpoints[0][2, 3])


def _held_on_tip(T_plan: np.ndarray, status: Any) -> np.ndarray:
    """The profile's target pose at touchdown with its z raised or lowered to the tip's own
    (no stiffness force along z: the tip neither presses the object down nor lifts it)."""
    T = np.array(T_plan, dtype=float)
    T[2, 3] = float(status.frame_poses[0][2, 3])
    return T


def _rounded(values: dict[str, Any]) -> dict[str, Any]:
    return {k: round(float(v), 4) for k, v in values.items()}
