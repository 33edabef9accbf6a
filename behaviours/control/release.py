"""``release`` leaf: stop squeezing and open both palms along the line between them."""

from __future__ import annotations

from py_trees.common import Status
from pydantic import Field

from behaviours.control.common import (
    ArmLeaf,
    DlsLeafParams,
    frames_by_role,
    installed_dls,
    make_dls,
)
from behaviours.registry import register_leaf
from skills.control.dls import TaskSpaceDls
from skills.control.orientation import rotation_vector
from skills.control.squeeze import release_targets


class ReleaseParams(DlsLeafParams):
    """Parameters of ``release``."""

    distance_m: float = Field(0.06, gt=0, le=0.5, description="each palm backs off this far [m]")
    tolerance_m: float = Field(0.003, gt=0, description="arrival radius of the palms [m]")
    open_grippers: bool = Field(True, description="also open the robot's grippers (if any)")
    report_object: str = Field(
        "",
        description="scene object whose ground-truth pose is reported as a task metric once "
        "released ('' for none) [m, rad]",
    )


@register_leaf("release", ReleaseParams, category="control")
class Release(ArmLeaf):
    """Stop the squeeze, leave the held-object task and back both palms off the box."""

    params: ReleaseParams

    def initialise(self) -> None:
        """Freeze the squeeze and retarget both palms outward along the squeeze line."""
        current = installed_dls(self.arm)
        grippers = frames_by_role(self.arm, "gripper", self.name)
        if current is not None:
            starts = current.setpoint_poses()
            if current.squeeze is not None:
                current.squeeze.freeze()
                current.squeeze.reset(0.0)
            current.release_object()
            self._ctl: TaskSpaceDls = current
        else:
            self._ctl = make_dls(self.world, self.arm, self.params, self.name)
            starts = [self.arm.frame_pose(f) for f in grippers]
        self._ctl.set_targets(release_targets(starts, self.params.distance_m))
        self.install(self._ctl)
        if self.params.open_grippers:
            for gripper in self.world.robot.grippers.values():
                gripper.open()
        self.start_clock()

    def update(self) -> Status:
        """Succeed when the palms have backed off."""
        st = self._ctl.status
        if not st.stamp_s > self._start_s:  # no servo step with the new targets yet
            return Status.RUNNING
        if st.position_error_m and max(st.position_error_m) <= self.params.tolerance_m:
            self.feedback_message = "released"
            self._report_object()
            return Status.SUCCESS
        if self.elapsed_s() > self.params.timeout_s:
            self.feedback_message = f"timeout while backing off ({max(st.position_error_m):.3f} m)"
            return Status.FAILURE
        self.feedback_message = "backing off"
        return Status.RUNNING

    def _report_object(self) -> None:
        """Report where the released object ended up (ground truth, for the run summary)."""
        name = self.params.report_object
        if not name:
            return
        T = self.world.object_pose(name)
        self.ctx.metrics.report(
            f"{self.name}.{name}_pose",
            {
                "xyz_m": [round(float(v), 6) for v in T[:3, 3]],
                "rotvec_rad": [round(float(v), 6) for v in rotation_vector(T[:3, :3])],
            },
        )

    def halt(self, new_status: Status) -> None:
        """Stop where the set point is."""
        if hasattr(self, "_ctl"):
            self._ctl.hold_setpoints()
