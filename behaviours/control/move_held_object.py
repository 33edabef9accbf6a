"""``move_held_object`` leaf: move the squeezed box to a desired pose through the grasp matrix.

The task error is the box's, expressed for both grippers through the grasp matrix (Kruse et al.,
eq. 7) while the squeeze keeps regulating along the line between the palms. The leaf continues
the squeezing session handed over on ``session_in`` (``squeeze_to_force`` writes it): the
first time it fixes the grasp (``HoldObject``) at the box pose perception wrote, then every
tick sends the desired pose as the session's smoothed goal (``SetGoals``: a jerk-limited
Cartesian smoother, ruckig, at the servo rate). The desired pose comes from a blackboard key
(default ``/operator/box_pose``, written by the operator leaf) or from fixed parameters. With a
key the leaf follows until halted; with a fixed pose (or ``until_reached``) it succeeds on
arrival. With ``target_velocity_key`` (the command's velocity, e.g. ``follow_operator_pose``'s
estimate) each goal goes to the smoother with its velocity, so a smooth hand motion is followed
without the smoother braking at every command (velocity feed-forward). The box pose it judges
arrival by is the session's own estimate (the pose the grasp implies at the set points), never
the simulator's.

Task metrics (summary, over every activation of the node in the run): ``<name>.force_n``, the
squeeze force's mean, std, min, max and RMS error to the desired force [N];
``<name>.force_n_per_arm``, per palm (``left``, ``right``) its force along the squeeze line:
mean, std, max and ``overshoot`` (max - f_d) [N] (the pushing side's is the larger);
``<name>.box_error_m``, the distance of the box (its pose implied by the grasp at the set point)
from the desired pose as read (the operator's command, before this leaf's smoother) as rms,
mean, max and final [m].
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from ambidex.session import ControllerHandle, HoldObject, Resume, SetGains, SetGoals
from behaviours.control.common import DlsLeaf, PoseKey, pose_from_value
from behaviours.key_reader import MISSING, KeyReader
from behaviours.registry import bb_read, register_leaf
from skills.control.grasp import palm_midpoint_frame
from skills.control.orientation import matrix_from_rotation_vector, pose_distance
from skills.control.tracking import SmoothingLimits
from skills.metrics import force_error_stats, tracking_rmse

_PALM_KEYS = (("squeeze_force_left_n", "left"), ("squeeze_force_right_n", "right"))
"""The snapshot's detail keys of each palm's squeeze force, and the palm."""


class MoveHeldObjectParams(BaseModel):
    """Parameters of ``move_held_object``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group holding the box")
    target_key: str = bb_read("/operator/box_pose", "desired box pose (4x4) [m]; '' for fixed")
    target_velocity_key: str = bb_read(
        "", "the desired pose's linear velocity (3,) [m/s], world axes, fed forward; '' = none"
    )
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
    box_position_gain_per_s: float = Field(
        8.0, gt=0, le=50, description="K of the box task's position rows while moving [1/s]"
    )
    box_orientation_gain_per_s: float = Field(
        8.0, gt=0, le=50, description="K of the box task's orientation rows while moving [1/s]"
    )
    smoothing: SmoothingLimits = Field(
        default_factory=lambda: SmoothingLimits(
            max_speed_m_s=0.1,
            max_acceleration_m_s2=0.3,
            max_jerk_m_s3=3.0,
            max_angular_speed_rad_s=0.4,
            max_angular_acceleration_rad_s2=1.2,
            max_angular_jerk_rad_s3=30.0,
        ),
        description="limits of the smoother in front of the box goal (slow: a squeezed box)",
    )
    timeout_s: float = Field(60.0, gt=0, description="fail when not arrived after this long [s]")
    session_in: str = bb_read("/ctl/grasp", "the squeezing session to continue [-]")


@register_leaf("move_held_object", MoveHeldObjectParams, category="control")
class MoveHeldObject(DlsLeaf):
    """Move the squeezed box to the desired pose (operator stream or fixed), squeeze running."""

    params: MoveHeldObjectParams

    def __init__(self, name: str, params: MoveHeldObjectParams) -> None:
        super().__init__(name, params)
        for key in (params.target_key, params.box_pose_key, params.target_velocity_key):
            if key:
                self._bb.register_key(key, access=py_trees.common.Access.READ)
        self._why = ""
        self._target = PoseKey(self._bb, params.target_key, name) if params.target_key else None
        self._velocity_key = (
            KeyReader(self._bb, params.target_velocity_key)
            if params.target_velocity_key and params.target_key
            else None
        )
        self._velocity_value: Any = MISSING
        self._velocity_checked: np.ndarray | None = None
        self._fixed: np.ndarray | None = None
        self._goal_sent: tuple[np.ndarray | None, np.ndarray | None, SetGoals | None] = (
            None,
            None,
            None,
        )
        """The last goal, velocity and command sent, kept when the arrays are read-only."""
        self._signal_names = (f"{name}.box_target_m", f"{name}.box_m", f"{name}.force_n")
        # over the whole run (every activation of this node): squeeze force and tracking error
        self._forces_n: list[float] = []
        self._desired_n: list[float] = []
        self._errors_m: list[float] = []
        self._palm_forces_n: dict[str, list[float]] = {"left": [], "right": []}

    def _fixed_goal(self) -> np.ndarray | None:
        """The fixed desired pose (read-only, built once: the parameters do not change)."""
        p = self.params
        if p.target_key or p.target_xyz_m is None:
            return None
        if self._fixed is None:
            T = np.eye(4)
            T[:3, :3] = matrix_from_rotation_vector(np.array(p.target_rotvec_rad))
            T[:3, 3] = p.target_xyz_m
            T.setflags(write=False)
            self._fixed = T
        return self._fixed

    def _goal(self) -> np.ndarray | None:
        if self._target is not None:
            T = self._target.read()
            if T is not None:
                return T
        return self._fixed_goal()

    def _grasp(self, handle: ControllerHandle) -> bool:
        """Fix the grasp (when not held yet), resume the squeeze, set the box task's gains."""
        p = self.params
        st = handle.status()
        if st.held_object_pose is None:
            key = p.box_pose_key
            T_box = (
                pose_from_value(self._bb.get(key), self.name, key)
                if key and self._bb.exists(key)
                else None
            )
            if T_box is None:
                if not st.setpoints:
                    self._why = "the squeezing session has not stepped yet"
                    return False
                T_box = palm_midpoint_frame(st.setpoints[0][:3, 3], st.setpoints[1][:3, 3])
            if not self.send(handle, HoldObject(T_box)):
                return False
        return self.send(handle, Resume()) and self.send(
            handle, SetGains(p.box_position_gain_per_s, p.box_orientation_gain_per_s)
        )

    def _velocity(self) -> np.ndarray | None:
        """The desired pose's velocity from ``target_velocity_key`` [m/s], or None (checked
        once per read-only array written, as :class:`~behaviours.control.common.PoseKey`)."""
        if self._velocity_key is None:
            return None
        value = self._velocity_key.value()
        if value is MISSING:
            return None
        if value is self._velocity_value:
            return self._velocity_checked
        v = np.asarray(value, dtype=float)
        if v.shape != (3,) or not np.isfinite(v).all():
            raise BehaviourError(
                f"{self.name}: '{self._velocity_key.key}' must hold a finite linear velocity "
                f"(3,) [m/s], got {value!r}"
            )
        if isinstance(value, np.ndarray) and not value.flags.writeable:
            self._velocity_value, self._velocity_checked = value, v
        return v

    def _send_goal(self, handle: ControllerHandle, goal: np.ndarray) -> bool:
        """Send the goal (every tick: the session's smoother takes an unchanged goal as no
        change). An unchanged goal and velocity (the same read-only arrays) is sent as the
        same command object, which is frozen."""
        v = self._velocity()
        sent_goal, sent_v, command = self._goal_sent
        if command is None or sent_goal is not goal or sent_v is not v:
            s = self.params.smoothing
            command = SetGoals(
                (goal,),
                linear=s.linear,
                angular=s.angular,
                velocities_m_s=None if v is None else (v,),
            )
            if not goal.flags.writeable and (v is None or not v.flags.writeable):
                self._goal_sent = (goal, v, command)
        return self.send(handle, command)

    def initialise(self) -> None:
        """Fix the grasp on the handed-over squeeze and send the first goal."""
        self._session = None
        self._why = ""
        self.start_clock()
        handle, self._why = self.handed_squeeze()
        if handle is None:
            return
        if not self._grasp(handle):
            self._why = self._why or self.feedback_message
            return
        self._session = handle
        goal = self._goal()
        if goal is not None and not self._send_goal(handle, goal):
            self._why, self._session = self.feedback_message, None

    def update(self) -> Status:
        """Retarget from the key; succeed on arrival when asked to; fail without a grasp."""
        p = self.params
        if self._session is None:
            self.feedback_message = (
                f"no squeeze is holding an object on arm '{self.arm.name}': {self._why}"
            )
            return Status.FAILURE
        goal = self._goal()
        if goal is None:
            self.feedback_message = f"waiting for a desired pose on '{p.target_key}'"
            return Status.RUNNING
        if not self._send_goal(self._session, goal):
            return Status.FAILURE
        st, _ = self.stepped_status()
        if st is None:
            return Status.FAILURE  # the session stopped: the feedback names why
        T_o = st.held_object_pose
        if T_o is None:  # the grasp was fixed after the latest servo step
            self.feedback_message = "grasp fixed: waiting for the first servo step"
            return Status.RUNNING
        e_p, e_o = pose_distance(T_o, goal)
        f = math.nan if st.squeeze_force_n is None else st.squeeze_force_n
        signal = self.ctx.metrics.signal
        target_name, box_name, force_name = self._signal_names
        signal(target_name, goal[:3, 3].tolist())
        signal(box_name, T_o[:3, 3].tolist())
        signal(force_name, None if math.isnan(f) else f)
        if not math.isnan(f):
            self._forces_n.append(f)
            detail = st.detail
            self._desired_n.append(detail["squeeze_force_target_n"])
            for palm_key, forces in _PALM_KEYS:
                palm = detail.get(palm_key)
                if palm is not None:
                    self._palm_forces_n[forces].append(palm)
        self._errors_m.append(e_p)
        arrive = p.until_reached or not p.target_key
        if (
            arrive
            and st.finished
            and e_p <= p.position_tolerance_m
            and e_o <= p.orientation_tolerance_rad
        ):
            self.feedback_later("box at goal: {:.1f} mm, {:.1f} deg", e_p * 1000, math.degrees(e_o))
            return Status.SUCCESS
        if arrive and self.elapsed_s() > p.timeout_s:
            self.feedback_later("timeout: box {:.1f} mm from its goal", e_p * 1000)
            return Status.FAILURE
        self.feedback_later(
            "moving box: {:.1f} mm, {:.1f} deg, squeeze {:.1f} N", e_p * 1000, math.degrees(e_o), f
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
            f_d = float(np.max(self._desired_n))
            per_arm = {
                side: {
                    "mean": float(np.mean(v)),
                    "std": float(np.std(v)),
                    "max": float(np.max(v)),
                    "overshoot": float(np.max(v)) - f_d,
                }
                for side, v in self._palm_forces_n.items()
                if v
            }
            metrics.report(f"{self.name}.force_n_per_arm", per_arm)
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
        """Stop the box where it is, squeeze frozen (the session stays, the smoother stops)."""
        if self._ctx is not None:
            self._report()
        self.freeze()
