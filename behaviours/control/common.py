"""Shared pieces of the moving leaves: parameter blocks, arm frames, controller construction.

Not a leaf module (it registers nothing): the leaves in this package build their controllers
from the world's robot model through these helpers, so every leaf reads frames, sensors and
potentials the same way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from ambidex.servo import ServoController
from behaviours.context import LeafContext
from behaviours.control.context_leaf import ContextLeaf
from behaviours.registry import bb_read
from drivers.interfaces import Arm, World
from skills.control.alignment import minimal_rotation
from skills.control.dls import DlsParams, SqueezeSetup, TaskSpaceDls
from skills.control.hybrid import HybridForceImpedance, HybridParams
from skills.control.orientation import PoseDistance
from skills.control.potentials import JointLimitPotential, Potential, VirtualWall
from skills.control.squeeze import GeneralizedDamperSqueeze
from skills.control.tracking import PlannedTargets, SmoothedTargets
from skills.kinematics.model import RobotModel


class WallSpec(BaseModel):
    """A virtual wall: a point on it and the normal pointing into the allowed side."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    centre_m: tuple[float, float, float] = Field(..., description="a point on the wall [m]")
    inward_normal: tuple[float, float, float] = Field(
        ..., description="normal towards the allowed side (normalised) [1]"
    )


class DlsLeafParams(BaseModel):
    """Parameters shared by the leaves that drive system A's task-space DLS (Kruse et al.)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group (both grippers: 'both')")
    position_gain_per_s: float = Field(2.0, gt=0, le=50, description="K, position rows [1/s]")
    orientation_gain_per_s: float = Field(
        2.0, gt=0, le=50, description="K, quaternion-vector rows [1/s]"
    )
    damping: float = Field(1e-3, ge=0, le=1, description="beta of the DLS inverse [m^2]")
    max_position_error_m: float = Field(
        0.05, gt=0, le=1, description="clamp on each gripper's position error [m]"
    )
    max_joint_speed_rad_s: float = Field(
        0.5, gt=0, le=5, description="clamp on each joint rate [rad/s]"
    )
    joint_margin_rad: float = Field(
        0.1, ge=0, le=1, description="band inside each joint limit where the penalty acts [rad]"
    )
    gamma_q: float = Field(10.0, ge=0, description="weight of the joint-limit potential [1/s]")
    walls: tuple[WallSpec, ...] = Field((), description="virtual walls for every gripper")
    wall_margin_m: float = Field(
        0.03, ge=0, le=0.5, description="distance inside a wall where its penalty starts [m]"
    )
    gamma_p: float = Field(20.0, ge=0, description="weight of the wall potentials [1/s]")
    timeout_s: float = Field(30.0, gt=0, description="fail when not done after this long [s]")

    def dls_params(self) -> DlsParams:
        """The skill's parameter record."""
        return DlsParams(
            position_gain_per_s=self.position_gain_per_s,
            orientation_gain_per_s=self.orientation_gain_per_s,
            damping=self.damping,
            max_position_error_m=self.max_position_error_m,
            max_joint_speed_rad_s=self.max_joint_speed_rad_s,
        )


def pose_from_value(value: Any, who: str, key: str) -> np.ndarray:
    """A 4x4 pose from a blackboard value: an array, or a record with ``T_world_box``."""
    if value is not None and not isinstance(value, np.ndarray | list | tuple):
        value = getattr(value, "T_world_box", getattr(value, "pose", None))
    if value is None:
        raise BehaviourError(f"{who}: blackboard key '{key}' holds no pose")
    T = np.array(value, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise BehaviourError(f"{who}: blackboard key '{key}' is not a 4x4 pose (shape {T.shape})")
    return T


def frames_by_role(arm: Arm, role: str, who: str) -> tuple[str, ...]:
    """The arm's frames of one role: ``(role,)`` or ``(role_left, role_right)``."""
    frames = arm.frames
    if f"{role}_left" in frames and f"{role}_right" in frames:
        return (frames[f"{role}_left"], frames[f"{role}_right"])
    if role in frames:
        return (frames[role],)
    raise BehaviourError(
        f"{who}: arm '{arm.name}' has no '{role}' frame; its frames are {dict(frames)}"
    )


def full_configuration(world: World, model: RobotModel) -> np.ndarray:
    """The model's configuration from every arm's measured joints (neutral where unknown)."""
    q = model.neutral()
    for arm in world.robot.arms.values():
        q[model.joint_index(arm.joint_names)] = arm.state().q
    return q


def installed(arm: Arm) -> object | None:
    """The controller driving exactly this arm now, if the driver tells (None otherwise)."""
    return arm.controller


def installed_dls(arm: Arm) -> TaskSpaceDls | None:
    """The task-space DLS on this arm, directly or behind a target wrapper."""
    ctl = installed(arm)
    if isinstance(ctl, SmoothedTargets | PlannedTargets):
        ctl = ctl.inner
    return ctl if isinstance(ctl, TaskSpaceDls) else None


def potentials_for(
    params: DlsLeafParams, model: RobotModel, grippers: Sequence[str]
) -> list[Potential]:
    """Joint-limit and wall potentials from the leaf parameters."""
    out: list[Potential] = []
    if params.gamma_q > 0:
        out.append(
            JointLimitPotential(model.q_min, model.q_max, params.joint_margin_rad, params.gamma_q)
        )
    for wall in params.walls:
        for frame in grippers:
            out.append(
                VirtualWall(
                    frame,
                    np.array(wall.centre_m),
                    np.array(wall.inward_normal),
                    params.wall_margin_m,
                    params.gamma_p,
                )
            )
    return out


def make_dls(
    world: World,
    arm: Arm,
    params: DlsLeafParams,
    who: str,
    extra_potentials: Sequence[Potential] = (),
    squeeze: GeneralizedDamperSqueeze | None = None,
) -> TaskSpaceDls:
    """A task-space DLS over the arm's grippers with the leaf's potentials (and squeeze)."""
    model = world.robot.model
    grippers = frames_by_role(arm, "gripper", who)
    setup = None
    if squeeze is not None:
        sensors = frames_by_role(arm, "ft", who)
        if len(sensors) != 2:
            raise BehaviourError(f"{who}: a squeeze needs two F/T sensors on arm '{arm.name}'")
        # sensor names are the robot file's; the MuJoCo robot names each after its frame
        setup = SqueezeSetup((sensors[0], sensors[1]), (sensors[0], sensors[1]))
    ctl = TaskSpaceDls(
        model,
        arm.joint_names,
        grippers,
        params.dls_params(),
        potentials=[*potentials_for(params, model, grippers), *extra_potentials],
        squeeze=squeeze,
        squeeze_setup=setup,
    )
    ctl.set_rest_configuration(full_configuration(world, model))
    return ctl


class ArmLeaf(ContextLeaf):
    """Base of the moving leaves: stores parameters; ``setup`` takes the world and the arm."""

    def __init__(self, name: str, params: Any) -> None:
        super().__init__(name, params)
        self._arm: Arm | None = None

    def take_drivers(self, ctx: LeafContext) -> None:
        """Take the arm named by ``params.arm``."""
        self._arm = ctx.arm(self.params.arm, self.name)

    @property
    def world(self) -> World:
        return self.ctx.require_world(self.name)

    @property
    def arm(self) -> Arm:
        if self._arm is None:
            raise BehaviourError(f"{self.name}: ticked before setup()")
        return self._arm

    def install(self, controller: ServoController) -> None:
        """Install on the arm, naming the leaf in a driver error."""
        self.arm.install(controller)

    def arrival(
        self,
        arrived: bool,
        error: PoseDistance,
        timeout_s: float,
        *,
        at: str,
        timeout: str,
        moving: str,
    ) -> Status:
        """SUCCESS when ``arrived``, FAILURE once ``timeout_s`` has run out, else RUNNING; the
        feedback is the phrase for the outcome followed by the pose error (mm, deg)."""
        text = f"{error.position_m * 1000:.1f} mm, {math.degrees(error.angle_rad):.2f} deg"
        if arrived:
            self.feedback_message = f"{at}: {text}"
            return Status.SUCCESS
        if self.elapsed_s() > timeout_s:
            self.feedback_message = f"{timeout}: {text}"
            return Status.FAILURE
        self.feedback_message = f"{moving}: {text}"
        return Status.RUNNING


def installed_hybrid(arm: Arm) -> HybridForceImpedance | None:
    """The hybrid force/impedance controller on this arm, directly or behind a wrapper."""
    ctl = installed(arm)
    if isinstance(ctl, SmoothedTargets | PlannedTargets):
        ctl = ctl.inner
    return ctl if isinstance(ctl, HybridForceImpedance) else None


class HybridLeafParams(BaseModel):
    """Parameters shared by system B's leaves (hybrid force/impedance per arm, paper defaults)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arms: tuple[str, ...] = Field(("left", "right"), min_length=1, description="torque arms")
    contacts_key: str = bb_read(
        "/box/contacts", "contact per arm: {arm: record with point_world, normal_world} [m]"
    )
    tip_offset_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.03),
        description="point of interest in the tip frame (the soft tip's apex: 3 cm) [m]",
    )
    translational_stiffness_n_m: float = Field(600.0, gt=0, description="k_t [N/m]")
    rotational_stiffness_nm_rad: float = Field(20.0, gt=0, description="k_r [N m/rad]")
    force_n: float = Field(10.0, ge=0, le=100, description="f_d along the tip z axis [N]")
    kp: float = Field(1.5, ge=0, description="force P gain [1]")
    ki: float = Field(0.3, ge=0, description="force I gain [1/s]")
    kd: float = Field(0.0, ge=0, description="force D gain [s]")
    delta_imp_m: float = Field(0.01, gt=0, description="stiffness fade distance (rho_imp) [m]")
    delta_frc_m: float = Field(0.05, gt=0, description="force fade distance (rho_frc) [m]")
    gravity_compensation: bool = Field(
        False, description="add g(q) (False where the drive compensates gravity, as here)"
    )
    timeout_s: float = Field(20.0, gt=0, description="fail when not done after this long [s]")

    def hybrid_params(self) -> HybridParams:
        return HybridParams(
            translational_stiffness_n_m=self.translational_stiffness_n_m,
            rotational_stiffness_nm_rad=self.rotational_stiffness_nm_rad,
            force_n=self.force_n,
            kp=self.kp,
            ki=self.ki,
            kd=self.kd,
            delta_imp_m=self.delta_imp_m,
            delta_frc_m=self.delta_frc_m,
            gravity_compensation=self.gravity_compensation,
            tip_offset_m=self.tip_offset_m,
        )


def hybrid_for(world: World, arm: Arm, params: HybridLeafParams, who: str) -> HybridForceImpedance:
    """The installed hybrid controller of the arm, or a new one on its tip frame."""
    current = installed_hybrid(arm)
    if current is not None:
        return current
    if "tip" not in arm.frames:
        raise BehaviourError(f"{who}: arm '{arm.name}' has no 'tip' frame: {dict(arm.frames)}")
    ctl = HybridForceImpedance(
        world.robot.model.reduced(arm.joint_names),
        arm.joint_names,
        arm.frames["tip"],
        params.hybrid_params(),
    )
    ctl.set_force(params.force_n, enabled=False)
    return ctl


def contact_pose(contact: Any, T_tip_now: np.ndarray, who: str) -> np.ndarray:
    """Tip target at a contact: origin on the point, z along the inward normal, the smallest
    turn from the tip's current orientation."""
    try:
        point = np.asarray(contact.point_world, dtype=float)
        normal = np.asarray(contact.normal_world, dtype=float)
    except AttributeError as e:
        raise BehaviourError(f"{who}: contact {contact!r} has no point_world / normal_world") from e
    T = np.eye(4)
    T[:3, :3] = (
        minimal_rotation(T_tip_now[:3, 2], normal / np.linalg.norm(normal)) @ T_tip_now[:3, :3]
    )
    T[:3, 3] = point
    return T


class ArmsLeaf(ContextLeaf):
    """Base of the leaves that drive several arms at once (system B): ``params.arms``."""

    def __init__(self, name: str, params: Any, contacts_key: str = "") -> None:
        super().__init__(name, params)
        self._arms: list[Arm] = []
        self._contacts_key = contacts_key
        self._bb = self.attach_blackboard_client(name=name)
        if contacts_key:
            self._bb.register_key(contacts_key, access=py_trees.common.Access.READ)

    def take_drivers(self, ctx: LeafContext) -> None:
        """Take the arms named by ``params.arms``."""
        self._arms = [ctx.arm(a, self.name) for a in self.params.arms]

    def contacts(self) -> dict[str, Any]:
        """The contact record of every arm from the blackboard.

        Raises:
            BehaviourError: no contacts on the key, or none for one of the arms.
        """
        key = self._contacts_key
        if not key or not self._bb.exists(key):
            raise BehaviourError(f"{self.name}: no contacts on '{key}'")
        contacts = self._bb.get(key)
        missing = [a.name for a in self._arms if a.name not in contacts]
        if missing:
            raise BehaviourError(f"{self.name}: no contact for arms {missing} on '{key}'")
        return dict(contacts)
