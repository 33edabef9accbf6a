"""``clear_approach`` leaf: turn the wrap grasp to a side whose reach clears the perceived
obstacles, and write the via poses of that reach (system C).

Reads the hand poses of ``hand_grasp_pose`` (grasp, approach, pre-grasp), the ranked object
(``/grasp/object``: centroid and main axis) and the points of the other objects that
``rank_grasp_points`` saw (``/grasp/obstacles``), plus the hand's measured pose now; plans with
``skills.planning.clear_approach`` in a job (10-400 ms of CPU) and writes the turned poses and the
via poses (raised start, above the pre-grasp; both equal to the start and the pre-grasp when the
direct reach is clear). With ``check_reach`` (default) a candidate is taken only when the arm's
own controller gets through its reach, rolled out on a private copy of the arm's kinematic model
from the measured joints (``skills.planning.reach_rollout``: the grasp, ``final_m`` further and
``lift_m`` up from there; turns of -35..-40 deg left the Panda at a singularity, 7-24 mm short).
The tree then moves rise -> above -> pre-grasp -> approach. A turn about
the main axis keeps the grasp the same only for an object symmetric about it (the can:
``hand_grasp_pose`` with ``approach: robot``). Missing keys are a FAILURE naming
them; a plan that is not clear by the margin still succeeds with the clearest turn and says so
in the feedback and the metrics (``<name>.clearance_m``, ``<name>.clear``; ``<name>.reachable``
False when no candidate passed the roll-out, ``<name>.reach_checks`` how many were rolled out).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError, SkillError
from behaviours.context import JobQueue, MetricsSink, PendingJob, context_from_kwargs
from behaviours.control.common import pose_from_value
from behaviours.perception.depth_leaf import read_only_copy
from behaviours.registry import bb_read, bb_write, register_leaf
from drivers.interfaces import Arm
from skills.kinematics.model import RobotModel
from skills.planning.clear_approach import ClearApproach, ClearApproachParams, plan_clear_approach
from skills.planning.reach_rollout import ReachChecker, ReachRolloutParams, grasp_waypoints

CLEAR_APPROACH_LATENCY_S = 0.01
"""Simulated latency of the plan [s] (``bench/reach_contacts.py``: 1-20 ms CPU on one core)."""


class ClearApproachLeafParams(BaseModel):
    """Parameters of ``clear_approach``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field(default="arm", min_length=1, description="the arm whose hand reaches")
    frame_role: str = Field(
        default="gripper", min_length=1, description="the hand's grasp frame role"
    )
    planner: ClearApproachParams = Field(
        default_factory=ClearApproachParams, description="the planner (margin, turns, boxes)"
    )
    latency_s: float = Field(
        default=CLEAR_APPROACH_LATENCY_S, ge=0.0, le=5.0, description="simulated planning time [s]"
    )
    check_reach: bool = Field(
        default=True, description="take only plans the arm's controller gets through (roll-out)"
    )
    rollout: ReachRolloutParams = Field(
        default_factory=ReachRolloutParams, description="the kinematic roll-out of the reach"
    )
    final_m: float = Field(
        default=0.02,
        ge=0.0,
        le=0.2,
        description="how far past the grasp along the approach the roll-out goes [m] (the "
        "tree's 1 cm final advance plus 1 cm of the operator's correction)",
    )
    lift_m: float = Field(
        default=0.10, ge=0.0, le=0.5, description="the lift checked above that [m] (the tree's)"
    )
    object_key: str = bb_read("/grasp/object", "ranked object (centroid_m, axis)")
    obstacles_key: str = bb_read("/grasp/obstacles", "other objects' points (n, 3) [m]")
    grasp_in_key: str = bb_read("/hand/nominal/grasp_pose", "wrap grasp pose (4x4) [m]")
    approach_in_key: str = bb_read("/hand/nominal/approach_pose", "approach pose (4x4) [m]")
    pregrasp_in_key: str = bb_read("/hand/nominal/pregrasp_pose", "pre-grasp pose (4x4) [m]")
    grasp_key: str = bb_write("/hand/grasp_pose", "turned grasp pose (4x4) [m]")
    approach_key: str = bb_write("/hand/approach_pose", "turned approach pose (4x4) [m]")
    pregrasp_key: str = bb_write("/hand/pregrasp_pose", "turned pre-grasp pose (4x4) [m]")
    above_key: str = bb_write("/hand/above_pose", "via pose above the pre-grasp (4x4) [m]")
    rise_key: str = bb_write("/hand/rise_pose", "the start raised to the via height (4x4) [m]")


@register_leaf("clear_approach", ClearApproachLeafParams, category="perception")
class ClearApproachLeaf(py_trees.behaviour.Behaviour):
    """Choose the approach side that clears the other objects; write the reach's poses."""

    def __init__(self, name: str, params: ClearApproachLeafParams) -> None:
        super().__init__(name)
        self.params = params
        self._bb = self.attach_blackboard_client(name=name)
        p = params
        self._reads = (
            p.object_key,
            p.obstacles_key,
            p.grasp_in_key,
            p.approach_in_key,
            p.pregrasp_in_key,
        )
        for key in self._reads:
            self._bb.register_key(key, access=py_trees.common.Access.READ)
        for key in (p.grasp_key, p.approach_key, p.pregrasp_key, p.above_key, p.rise_key):
            self._bb.register_key(key, access=py_trees.common.Access.WRITE)
        self._arm: Arm | None = None
        self._jobs: JobQueue | None = None
        self._metrics: MetricsSink | None = None
        self._job: PendingJob[ClearApproach] | None = None
        self._arm_model: RobotModel | None = None

    def setup(self, **kwargs: Any) -> None:
        """Take the arm (its grasp frame must exist), the job queue and the metrics sink."""
        ctx = context_from_kwargs(kwargs, self.name)
        arm = ctx.arm(self.params.arm, self.name)
        if self.params.frame_role not in arm.frames:
            raise BehaviourError(
                f"{self.name}: arm '{arm.name}' has no '{self.params.frame_role}' frame; "
                f"frames are {dict(arm.frames)}",
                node=self.name,
                arm=arm.name,
            )
        self._arm, self._jobs, self._metrics = arm, ctx.jobs, ctx.metrics
        if self.params.check_reach:
            self._arm_model = ctx.require_world(self.name).robot.model.reduced(arm.joint_names)

    def _reachable(self, arm: Arm) -> Callable[[ClearApproach], bool] | None:
        """The plan's kinematic check from the arm's measured joints now (None without
        ``check_reach``), on its own copy of the model: the job runs beside the servo and
        may outlive this plan (``terminate``)."""
        p, model = self.params, self._arm_model
        if model is None:
            return None
        checker = ReachChecker(
            RobotModel(model.pin_model, model.frames),
            arm.joint_names,
            arm.frames[p.frame_role],
            p.rollout,
        )
        q_start = np.array(arm.state().q, dtype=float)

        def reachable(plan: ClearApproach) -> bool:
            waypoints = grasp_waypoints(plan, p.final_m, p.lift_m)
            return checker.roll_out(q_start, waypoints, range(len(waypoints))).feasible

        return reachable

    def initialise(self) -> None:
        """Forget an earlier plan."""
        self._job = None

    def _submit(self) -> str | None:
        """Submit the plan; the reason when an input is missing."""
        p = self.params
        missing = [k for k in self._reads if not self._bb.exists(k)]
        if missing:
            return f"blackboard keys {missing} are not set"
        if self._arm is None or self._jobs is None:
            raise BehaviourError(f"{self.name}: ticked before setup", node=self.name)
        obj = self._bb.get(p.object_key)
        try:
            centre, axis = np.array(obj.centroid_m, float), np.array(obj.axis, float)
            extent = float(obj.extent_m)
        except AttributeError as e:
            raise BehaviourError(
                f"{self.name}: '{p.object_key}' has no centroid_m / axis / extent_m: "
                f"{type(obj).__name__}",
                node=self.name,
                key=p.object_key,
            ) from e
        obstacles = np.array(self._bb.get(p.obstacles_key), dtype=float).reshape(-1, 3)
        poses = [
            pose_from_value(self._bb.get(k), self.name, k)
            for k in (p.grasp_in_key, p.approach_in_key, p.pregrasp_in_key)
        ]
        start = np.array(self._arm.frame_pose(self._arm.frames[p.frame_role]), dtype=float)
        self._job = self._jobs.submit(
            "clear_approach",
            plan_clear_approach,
            start,
            *poses,
            centre,
            axis,
            obstacles,
            p.planner,
            extent,
            None,
            self._reachable(self._arm),
            latency_s=p.latency_s,
        )
        return None

    def update(self) -> Status:
        """Plan on the first tick; write the poses on the tick the plan is done."""
        p = self.params
        if self._job is None:
            reason = self._submit()
            if reason is not None:
                self.feedback_message = f"no ranked grasp to plan from: {reason}"
                return Status.FAILURE
        job = self._job
        if job is None or not job.done():
            self.feedback_message = "planning the reach"
            return Status.RUNNING
        try:
            plan = job.result()
        except SkillError as e:
            self.feedback_message = str(e)
            return Status.FAILURE
        for key, T in (
            (p.grasp_key, plan.T_world_grasp),
            (p.approach_key, plan.T_world_approach),
            (p.pregrasp_key, plan.T_world_pregrasp),
            (p.above_key, plan.T_world_above),
            (p.rise_key, plan.T_world_rise),
        ):
            self._bb.set(key, read_only_copy(T))
        clearance = round(plan.clearance_m, 4) if np.isfinite(plan.clearance_m) else None
        if self._metrics is not None:
            self._metrics.report(f"{self.name}.yaw_deg", round(float(np.rad2deg(plan.yaw_rad)), 1))
            self._metrics.report(f"{self.name}.clearance_m", clearance)
            self._metrics.report(f"{self.name}.clear", plan.clear)
            self._metrics.report(f"{self.name}.raise_m", round(plan.raise_m, 3))
            self._metrics.report(
                f"{self.name}.pitch_deg", round(float(np.rad2deg(plan.pitch_rad)), 1)
            )
            self._metrics.report(f"{self.name}.reachable", plan.reachable)
            self._metrics.report(f"{self.name}.reach_checks", plan.reach_checks)
            self._metrics.report(
                f"{self.name}.grasp_xyz_m", np.round(plan.T_world_grasp[:3, 3], 4).tolist()
            )
        verdict = "clear" if plan.clear else f"NOT clear by {p.planner.margin_m} m"
        if not plan.reachable:
            verdict += "; no candidate's reach passed the arm's roll-out"
        self.feedback_message = (
            f"approach turned {np.rad2deg(plan.yaw_rad):+.0f} deg, raised {plan.raise_m:.2f} m "
            f"and tilted down {np.rad2deg(plan.pitch_rad):.0f} deg, "
            f"clearance {clearance} m at {plan.closest or 'nothing'} ({verdict}; "
            f"{plan.candidates} candidates checked)"
        )
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        """Drop a plan in flight (the queue lets it finish and discards it)."""
        if new_status is Status.INVALID:
            self._job = None
