"""``hybrid_move_object`` leaf: move the squeezed box rigidly with both tips (system B).

Every arm's target and pinned contact point move by the same rigid displacement of the box
(default: lift 10 cm straight up) along a minimum-jerk profile of ``duration_s``, while the
force loops keep squeezing; used for lift, hold (zero displacement) and put-down. The target
velocity of the profile goes with each target, so the impedance damps the velocity error.

Task metrics (on success, halt or failure): the estimated contact force of every arm at the
servo rate against ``force_n`` (``skills.metrics.force_error_stats``), and, with ``object`` set
(simulation only), the object's ground-truth motion: its largest rise and tilt during the leaf
and, against the pose stored on ``object_reference_key`` (e.g. by the lift, ``object_start_key``),
where it ended up. Ground truth feeds metrics only, never the control.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.control.common import ArmsLeaf, installed_hybrid
from behaviours.registry import bb_read, bb_write, register_leaf
from skills.control.hybrid import HybridForceImpedance, StatusLog
from skills.metrics import force_error_stats, tilt_deg
from skills.planning.human_like import MinimumJerkPlan


class HybridMoveObjectParams(BaseModel):
    """Parameters of ``hybrid_move_object``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arms: tuple[str, ...] = Field(("left", "right"), min_length=1, description="squeezing arms")
    displacement_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.10), description="box translation in the world (lift: +z) [m]"
    )
    duration_s: float = Field(2.0, gt=0, le=30, description="duration of the motion [s]")
    settle_s: float = Field(0.5, ge=0, description="wait after the motion before success [s]")
    force_n: float = Field(
        10.0, ge=0, le=100, description="f_d the force error statistics refer to [N]"
    )
    object: str = Field(
        "", description="ground-truth object whose motion is reported (simulation; '' = none)"
    )
    object_start_key: str = bb_write(
        "", "where to store the object's ground-truth pose at the start (4x4) [m]; '' = nowhere"
    )
    object_reference_key: str = bb_read(
        "", "ground-truth pose (4x4) [m] the final object pose is compared with; '' = the start"
    )


@register_leaf("hybrid_move_object", HybridMoveObjectParams, category="control")
class HybridMoveObject(ArmsLeaf):
    """Translate the squeezed box with every tip's target on a minimum-jerk profile."""

    params: HybridMoveObjectParams

    def __init__(self, name: str, params: HybridMoveObjectParams) -> None:
        super().__init__(name, params)
        self._starts: list[tuple[HybridForceImpedance, np.ndarray]] = []
        self._plans: list[MinimumJerkPlan] = []
        self._logs: list[StatusLog] = []
        for key, access in (
            (params.object_start_key, py_trees.common.Access.WRITE),
            (params.object_reference_key, py_trees.common.Access.READ),
        ):
            if key:
                self._bb.register_key(key, access=access)
        self._T_ref: np.ndarray | None = None
        self._max_rise_m = 0.0
        self._max_tilt_deg = 0.0

    def initialise(self) -> None:
        """Remember each arm's target at the start; start the force logs and object watch."""
        p = self.params
        self._starts = []
        self._logs = []
        for arm in self._arms:
            ctl = installed_hybrid(arm)
            if ctl is not None and ctl.target is not None:
                self._starts.append((ctl, ctl.target))
                log = StatusLog()
                ctl.monitors.attach(log)
                self._logs.append(log)
        self._plans = []
        for _, T0 in self._starts:
            T1 = T0.copy()
            T1[:3, 3] += p.displacement_m
            self._plans.append(MinimumJerkPlan(T0, T1, p.duration_s))
        self._T_ref = None
        self._max_rise_m = 0.0
        self._max_tilt_deg = 0.0
        if p.object:
            T = self._object_pose()
            if p.object_start_key:
                T.setflags(write=False)
                self._bb.set(p.object_start_key, T)
            ref = p.object_reference_key
            self._T_ref = np.array(self._bb.get(ref)) if ref and self._bb.exists(ref) else T
        self.start_clock()

    def _object_pose(self) -> np.ndarray:
        return np.array(self.ctx.require_world(self.name).object_pose(self.params.object))

    def _watch_object(self) -> None:
        if self._T_ref is None:
            return
        T = self._object_pose()
        self._max_rise_m = max(self._max_rise_m, float(T[2, 3] - self._T_ref[2, 3]))
        self._max_tilt_deg = max(self._max_tilt_deg, tilt_deg(self._T_ref[:3, :3], T[:3, :3]))

    def update(self) -> Status:
        """Move the targets along the profile; succeed after it ends and settles."""
        p = self.params
        if len(self._starts) != len(self._arms):
            self.feedback_message = "not every arm runs a hybrid controller with a target"
            return Status.FAILURE
        t = self.elapsed_s()
        for (ctl, _), plan in zip(self._starts, self._plans, strict=True):
            T = plan.pose_at(t)
            ctl.set_target(T, plan.velocity_at(t))
            ctl.set_contact(T[:3, 3])
        self._watch_object()
        if t >= p.duration_s + p.settle_s:
            forces = [round(c.status.contact_force_n, 2) for c, _ in self._starts]
            self.feedback_message = f"moved by {list(p.displacement_m)} m, forces {forces} N"
            return Status.SUCCESS
        self.feedback_message = f"moving ({min(t / p.duration_s, 1.0) * 100:.0f} %)"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        """Stop the force logs and report the metrics (the squeeze keeps running)."""
        for (ctl, _), log in zip(self._starts, self._logs, strict=False):
            ctl.monitors.detach(log)
        if self._ctx is None or not self._logs:
            return
        report = self.ctx.metrics.report
        for arm, log in zip(self._arms, self._logs, strict=False):
            if log.contact_force_n:
                stats = force_error_stats(np.array(log.contact_force_n), self.params.force_n)
                report(f"{self.name}.{arm.name}.force_error_n", _rounded(dataclasses.asdict(stats)))
        if self._T_ref is not None:
            self._watch_object()
            T = self._object_pose()
            report(f"{self.name}.object_max_rise_m", round(self._max_rise_m, 5))
            report(f"{self.name}.object_max_tilt_deg", round(self._max_tilt_deg, 3))
            offset = T[:3, 3] - self._T_ref[:3, 3]
            report(f"{self.name}.object_offset_m", [round(float(v), 5) for v in offset])
        self._logs = []


def _rounded(values: dict[str, Any]) -> dict[str, Any]:
    return {k: round(float(v), 4) for k, v in values.items()}
