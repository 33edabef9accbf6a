"""``move_held_object`` leaf: move the squeezed box to a desired pose through the grasp matrix.

The task error is the box's, expressed for both grippers through the grasp matrix (Kruse et al.,
eq. 7) while the squeeze keeps regulating along the line between the palms. The desired pose
comes from a blackboard key (default ``/operator/box_pose``, written by the operator leaf) on
every tick, or from fixed parameters; either way it passes a jerk-limited Cartesian smoother
(ruckig) at the servo rate. With a key the leaf follows until halted; with a fixed pose (or
``until_reached``) it succeeds on arrival.

Task metrics (summary, over every activation of the node in the run): ``<name>.force_n``, the
squeeze force's mean, std, min, max and RMS error to the desired force [N]; ``<name>.box_error_m``,
the distance of the box (its pose implied by the grasp at the set point) from the desired pose
as read (the operator's command, before this leaf's smoother) as rms, mean, max and final [m].
"""

from __future__ import annotations

import math

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from behaviours.control.common import ArmLeaf, installed_dls, pose_from_value
from behaviours.registry import bb_read, register_leaf
from skills.control.dls import TaskSpaceDls
from skills.control.grasp import palm_midpoint_frame
from skills.control.orientation import matrix_from_rotation_vector, pose_distance
from skills.control.tracking import SmoothedTargets
from skills.metrics import force_error_stats, tracking_rmse


class MoveHeldObjectParams(BaseModel):
    """Parameters of ``move_held_object``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group holding the box")
    target_key: str = bb_read("/operator/box_pose", "desired box pose (4x4) [m]; '' for fixed")
    box_pose_key: str = bb_read(
        "/box/pose",
        "box pose estimate (4x4) that fixes the grasp; '' = a frame at the palms' midpoint "
        "with y from the right palm to the left one and z up",
    )
    target_xyz_m: tuple[float, float, float] | None = Field(
        None, description="fixed desired box position when target_key is '' [m]"
    )
    target_rotvec_rad: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="fixed desired box orientation, axis-angle [rad]"
    )
    until_reached: bool = Field(
        False, description="succeed on arrival (always so for a fixed target)"
    )
    position_tolerance_m: float = Field(0.005, gt=0, description="arrival radius [m]")
    orientation_tolerance_rad: float = Field(0.03, gt=0, description="arrival angle [rad]")
    position_gain_per_s: float = Field(
        8.0, gt=0, le=50, description="K of the box task's position rows while moving [1/s]"
    )
    orientation_gain_per_s: float = Field(
        8.0, gt=0, le=50, description="K of the box task's orientation rows while moving [1/s]"
    )
    max_speed_m_s: float = Field(0.1, gt=0, le=2, description="smoother velocity limit [m/s]")
    max_acceleration_m_s2: float = Field(0.3, gt=0, description="smoother acceleration [m/s^2]")
    max_jerk_m_s3: float = Field(3.0, gt=0, description="smoother jerk limit [m/s^3]")
    max_angular_speed_rad_s: float = Field(0.4, gt=0, description="smoother [rad/s]")
    timeout_s: float = Field(60.0, gt=0, description="fail when not arrived after this long [s]")


@register_leaf("move_held_object", MoveHeldObjectParams, category="control")
class MoveHeldObject(ArmLeaf):
    """Move the squeezed box to the desired pose (operator stream or fixed), squeeze running."""

    params: MoveHeldObjectParams

    def __init__(self, name: str, params: MoveHeldObjectParams) -> None:
        super().__init__(name, params)
        self._bb = self.attach_blackboard_client(name=name)
        for key in (params.target_key, params.box_pose_key):
            if key:
                self._bb.register_key(key, access=py_trees.common.Access.READ)
        self._ctl: TaskSpaceDls | None = None
        # over the whole run (every activation of this node): squeeze force and tracking error
        self._forces_n: list[float] = []
        self._desired_n: list[float] = []
        self._errors_m: list[float] = []

    def _fixed_goal(self) -> np.ndarray | None:
        p = self.params
        if p.target_key or p.target_xyz_m is None:
            return None
        T = np.eye(4)
        T[:3, :3] = matrix_from_rotation_vector(np.array(p.target_rotvec_rad))
        T[:3, 3] = p.target_xyz_m
        return T

    def _goal(self) -> np.ndarray | None:
        key = self.params.target_key
        if key and self._bb.exists(key):
            return pose_from_value(self._bb.get(key), self.name, key)
        return self._fixed_goal()

    def initialise(self) -> None:
        """Fix the grasp on the installed squeeze and install the smoothed box task."""
        self._ctl = installed_dls(self.arm)
        self._smoother: SmoothedTargets | None = None
        self.start_clock()
        ctl = self._ctl
        if ctl is None or ctl.squeeze is None:
            return
        if not ctl.holding_object:
            key = self.params.box_pose_key
            if key and self._bb.exists(key):
                T_box = pose_from_value(self._bb.get(key), self.name, key)
            else:
                poses = ctl.setpoint_poses()
                T_box = palm_midpoint_frame(poses[0][:3, 3], poses[1][:3, 3])
            ctl.hold_object(T_box)
        ctl.squeeze.resume()
        p = self.params
        ctl.set_gains(p.position_gain_per_s, p.orientation_gain_per_s)
        start = ctl.object_target
        if start is None:
            raise BehaviourError(f"{self.name}: the DLS on '{self.arm.name}' holds no object")
        self._smoother = SmoothedTargets(
            ctl,
            lambda Ts: ctl.set_object_target(Ts[0]),
            [start],
            linear=(p.max_speed_m_s, p.max_acceleration_m_s2, p.max_jerk_m_s3),
            angular=(p.max_angular_speed_rad_s, 3 * p.max_angular_speed_rad_s, 30.0),
        )
        goal = self._goal()
        if goal is not None:
            self._smoother.set_goals([goal])
        self.install(self._smoother)

    def update(self) -> Status:
        """Retarget from the key; succeed on arrival when asked to; fail without a grasp."""
        ctl, sm, p = self._ctl, self._smoother, self.params
        if ctl is None or sm is None:
            self.feedback_message = f"no squeeze is holding an object on arm '{self.arm.name}'"
            return Status.FAILURE
        goal = self._goal()
        if goal is None:
            self.feedback_message = f"waiting for a desired pose on '{p.target_key}'"
            return Status.RUNNING
        sm.set_goals([goal])
        T_o = ctl.object_pose_estimate()
        e_p, e_o = pose_distance(T_o, goal)
        f = ctl.status.squeeze_force_n
        self.ctx.metrics.signal(f"{self.name}.box_target_m", goal[:3, 3].tolist())
        self.ctx.metrics.signal(f"{self.name}.box_m", T_o[:3, 3].tolist())
        self.ctx.metrics.signal(f"{self.name}.force_n", None if math.isnan(f) else f)
        if not math.isnan(f) and ctl.squeeze is not None:
            self._forces_n.append(f)
            self._desired_n.append(ctl.squeeze.force_n)
        self._errors_m.append(e_p)
        arrive = p.until_reached or not p.target_key
        if (
            arrive
            and sm.finished
            and e_p <= p.position_tolerance_m
            and e_o <= p.orientation_tolerance_rad
        ):
            self.feedback_message = f"box at goal: {e_p * 1000:.1f} mm, {math.degrees(e_o):.1f} deg"
            return Status.SUCCESS
        if arrive and self.elapsed_s() > p.timeout_s:
            self.feedback_message = f"timeout: box {e_p * 1000:.1f} mm from its goal"
            return Status.FAILURE
        self.feedback_message = (
            f"moving box: {e_p * 1000:.1f} mm, {math.degrees(e_o):.1f} deg, squeeze {f:.1f} N"
        )
        return Status.RUNNING

    def _report(self) -> None:
        """Squeeze force and box position error (to the desired pose) over the run so far."""
        metrics = self.ctx.metrics
        if self._forces_n:
            forces = np.array(self._forces_n)
            err = force_error_stats(forces, np.array(self._desired_n))
            metrics.report(
                f"{self.name}.force_n",
                {
                    "mean": float(forces.mean()),
                    "std": float(forces.std()),
                    "min": float(forces.min()),
                    "max": float(forces.max()),
                    "error_rmse": err.rmse_n,
                    "samples": int(forces.size),
                },
            )
        if self._errors_m:
            e = np.array(self._errors_m)
            metrics.report(
                f"{self.name}.box_error_m",
                {
                    "rms": tracking_rmse(np.zeros_like(e), e),
                    "mean": float(e.mean()),
                    "max": float(e.max()),
                    "final": float(e[-1]),
                    "samples": int(e.size),
                },
            )

    def halt(self, new_status: Status) -> None:
        """Stop the box where it is, squeeze frozen; the bare DLS stays installed."""
        if self._ctx is not None:
            self._report()
        if self._ctl is not None and getattr(self, "_smoother", None) is not None:
            self._ctl.hold_setpoints()
            if self._arm is not None:
                self._arm.install(self._ctl)
