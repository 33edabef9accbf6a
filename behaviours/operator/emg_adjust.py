"""``emg_adjust`` leaf: move the hand target along its approach axis on EMG commands until grasp.

Each ``adjust`` command (weak flexion +1, weak extension -1) moves the target by the step-halving
correction (``skills.operator.emg_correction``); a ``grasp`` (strong flexion) ends the correction
with SUCCESS. The leaf only writes the target pose; a control leaf reading ``target_key`` moves the
arm there.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ambidex.errors import BehaviourError, SkillError
from behaviours.operator.base import OperatorLeaf
from behaviours.registry import bb_read, bb_write, register_leaf
from skills.operator.emg_classes import ADJUST_DIRECTION, EmgClass, class_of_event
from skills.operator.emg_correction import (
    ApproachCorrection,
    CorrectionParams,
    offset_along_axis,
)
from skills.operator.faults import OPERATOR_FAULT, fault_message

_AXES = {"x": 0, "y": 1, "z": 2}


class EmgAdjustParams(BaseModel):
    """Parameters of ``emg_adjust``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    start_pose_key: str = bb_read(
        "/grasp/pregrasp_pose", "hand pose the correction starts from (4x4) [m]"
    )
    target_key: str = bb_write("/hand/target_pose", "corrected hand target in the world (4x4) [m]")
    offset_key: str = bb_write(
        "", "blackboard key receiving the offset along the axis [m] (empty: none)"
    )
    approach_axis: Literal["x", "y", "z"] = Field(
        "z", description="axis of the hand frame pointing toward the object"
    )
    initial_step_m: float = Field(0.05, gt=0, le=0.2, description="first step [m] (paper: 5 cm)")
    min_step_m: float = Field(0.005, gt=0, description="steps are not halved below this [m]")
    min_offset_m: float = Field(-0.10, le=0, description="furthest retreat along the axis [m]")
    max_offset_m: float = Field(0.10, ge=0, description="furthest advance along the axis [m]")
    sources: tuple[str, ...] = Field((), description="accept commands only from these (empty: any)")
    timeout_s: float | None = Field(None, gt=0, description="fail without a grasp this long [s]")

    @model_validator(mode="after")
    def _steps(self) -> EmgAdjustParams:
        try:
            self.correction()
        except SkillError as e:
            raise ValueError(str(e)) from e
        return self

    def correction(self) -> CorrectionParams:
        """The step-halving settings of the skill."""
        return CorrectionParams(
            self.initial_step_m, self.min_step_m, self.min_offset_m, self.max_offset_m
        )


@register_leaf("emg_adjust", EmgAdjustParams, category="operator")
class EmgAdjust(OperatorLeaf):
    """Step the hand target along its approach axis on EMG adjust commands; succeed on grasp."""

    def __init__(self, name: str, params: EmgAdjustParams) -> None:
        super().__init__(name)
        self.params = params
        self._correction = ApproachCorrection(params.correction())
        self._cursor = 0
        self._start_s = 0.0
        self._steps = 0
        self._T_start = np.eye(4)
        self._bb = self.attach_blackboard_client(name=name)
        self._bb.register_key(params.start_pose_key, access=py_trees.common.Access.READ)
        self._bb.register_key(params.target_key, access=py_trees.common.Access.WRITE)
        if params.offset_key:
            self._bb.register_key(params.offset_key, access=py_trees.common.Access.WRITE)

    def initialise(self) -> None:
        """Read the start pose, reset the correction, and write the start as the first target."""
        view = self.events()
        self._cursor = view.cursor()
        self._start_s = view.now_s()
        self._steps = 0
        self._correction.reset()
        try:
            T = np.array(self._bb.get(self.params.start_pose_key), dtype=float)
        except KeyError as e:
            raise BehaviourError(
                f"{self.name}: blackboard key '{self.params.start_pose_key}' is not set"
            ) from e
        if T.shape != (4, 4):
            raise BehaviourError(
                f"{self.name}: '{self.params.start_pose_key}' is not a 4x4 pose: shape {T.shape}"
            )
        self._T_start = T
        self._write(0.0)

    def _write(self, offset_m: float) -> None:
        axis = _AXES[self.params.approach_axis]
        self._bb.set(self.params.target_key, offset_along_axis(self._T_start, axis, offset_m))
        if self.params.offset_key:
            self._bb.set(self.params.offset_key, offset_m)

    def update(self) -> Status:
        """Apply each new adjust command; succeed on grasp; fail on the timeout."""
        view = self.events()
        p = self.params
        for event in view.events_after(self._cursor, ("adjust", "grasp", OPERATOR_FAULT)):
            fault = fault_message(event.name, event.payload, "emg")
            if fault is not None:
                self.feedback_message = f"EMG source '{event.source}' failed: {fault}"
                return Status.FAILURE
            if p.sources and event.source not in p.sources:
                continue
            emg_class = class_of_event(event.name, event.payload)
            if emg_class == EmgClass.STRONG_FLEXION:
                self._cursor = view.cursor()
                self.feedback_message = (
                    f"grasp after {self._steps} steps, offset {self._correction.offset_m:+.3f} m"
                )
                return Status.SUCCESS
            if emg_class is None or emg_class not in ADJUST_DIRECTION:
                continue
            step = self._correction.apply(ADJUST_DIRECTION[emg_class])
            self._steps += 1
            self._write(step.offset_m)
            if self._metrics is not None:
                self._metrics.signal(f"{self.name}.offset_m", step.offset_m)
        self._cursor = view.cursor()
        waited = view.now_s() - self._start_s
        if p.timeout_s is not None and waited >= p.timeout_s:
            self.feedback_message = f"no grasp command within {p.timeout_s} s"
            return Status.FAILURE
        c = self._correction
        self.feedback_later("offset {:+.3f} m, next step {:.3f} m", c.offset_m, c.step_m)
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        """Report the correction; the arm is held by the control leaf that reads the target."""
        if self._metrics is not None and self._view is not None:
            self._metrics.report(f"{self.name}.steps", self._steps)
            self._metrics.report(f"{self.name}.offset_m", self._correction.offset_m)
