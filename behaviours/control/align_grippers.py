"""``align_grippers`` leaf: turn both palms to face each other (collinear normals) in place."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import Field

from ambidex.errors import BehaviourError
from behaviours.control.common import ArmLeaf, DlsLeafParams, frames_by_role, make_dls
from behaviours.registry import register_leaf
from skills.control.alignment import aligned_gripper_targets, palm_misalignment_rad


class AlignGrippersParams(DlsLeafParams):
    """Parameters of ``align_grippers``."""

    palm_axis: int = Field(2, ge=0, le=2, description="gripper-frame axis of the palm normal")
    tolerance_rad: float = Field(
        0.01, gt=0, description="succeed when both normals are this close to the line [rad]"
    )


@register_leaf("align_grippers", AlignGrippersParams, category="control")
class AlignGrippers(ArmLeaf):
    """Rotate both grippers in place until their palm normals lie on the line between them."""

    params: AlignGrippersParams

    def initialise(self) -> None:
        """Install the DLS towards the aligned orientations of the current poses."""
        grippers = frames_by_role(self.arm, "gripper", self.name)
        if len(grippers) != 2:
            raise BehaviourError(
                f"{self.name}: aligning needs two grippers on arm '{self.arm.name}'"
            )
        self._grippers = grippers
        self._ctl = make_dls(self.world, self.arm, self.params, self.name)
        poses = [self.arm.frame_pose(f) for f in grippers]
        self._ctl.set_targets(aligned_gripper_targets(poses[0], poses[1], self.params.palm_axis))
        self.install(self._ctl)
        self.start_clock()

    def update(self) -> Status:
        """Succeed when the measured palms are aligned within tolerance."""
        poses = [self.arm.frame_pose(f) for f in self._grippers]
        err = palm_misalignment_rad(poses[0], poses[1], self.params.palm_axis)
        if err <= self.params.tolerance_rad:
            self.feedback_message = f"aligned within {np.rad2deg(err):.2f} deg"
            return Status.SUCCESS
        if self.elapsed_s() > self.params.timeout_s:
            self.feedback_message = f"timeout: palms {np.rad2deg(err):.2f} deg off the line"
            return Status.FAILURE
        self.feedback_message = f"aligning: {np.rad2deg(err):.2f} deg"
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """Stop where the set point is."""
        if hasattr(self, "_ctl"):
            self._ctl.hold_setpoints()
