"""Robot files (``drivers/robots/<name>.yaml``): a robot's joint groups, frames, sensors, drives.

A robot file names everything a tree refers to (arms / joint groups, grippers, cameras, F/T
sensors) and how the robot is commanded (servo rate, command mode, the drive that realises
commands, limits, dead time). It is parsed and validated once; errors name the file and the key::

    drivers/robots/torso_dual_arm.yaml: groups.left.joints: field required

Joint limits come from the robot description (URDF ``<limit>``); ``limits`` in the file may tighten
them per joint. Frame names refer to the description's named frames (MuJoCo sites).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ambidex.errors import ConfigError
from ambidex.servo import CommandMode

ROBOTS_DIR = Path(__file__).resolve().parent / "robots"
"""Where the shipped robot files live."""

_ROLE = re.compile(r"^(gripper|tip|camera|ft)(_[a-z0-9_]+)?$")

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class GroupSpec(_Model):
    """A joint group commanded as one arm."""

    joints: list[str] = Field(min_length=1, description="joint names, base to tip")
    frames: dict[str, str] = Field(
        default_factory=dict,
        description="frame name by role: gripper, tip, camera, ft (optionally suffixed, e.g. "
        "gripper_left for a group spanning two arms)",
    )

    @field_validator("frames")
    @classmethod
    def _roles(cls, v: dict[str, str]) -> dict[str, str]:
        for role in v:
            if not _ROLE.match(role):
                raise ValueError(
                    f"unknown frame role {role!r}; roles are gripper, tip, camera, ft "
                    "(optionally with a suffix such as _left)"
                )
        return v


class DriveSpec(_Model):
    """How joint commands reach the simulated joints."""

    kind: Literal["industrial", "impedance", "position"] = Field(
        description="industrial: position corrections through a trajectory generator with dead "
        "time and first-order lag (system A); impedance: torque-controlled joints, position and "
        "velocity commands through a joint impedance (system B); position: stiff joint position "
        "servo (system C)"
    )
    dead_time_s: float = Field(default=0.0, ge=0.0, le=0.5, description="command dead time [s]")
    lag_time_constant_s: float = Field(
        default=0.0, ge=0.0, le=1.0, description="first-order lag of the trajectory generator [s]"
    )
    stiffness: float = Field(
        gt=0.0,
        description="position servo stiffness [N m/rad] (MuJoCo actuator kp; for impedance: the "
        "joint impedance stiffness of the wrist joints is scaled by stiffness_scale)",
    )
    damping: float = Field(ge=0.0, description="position servo damping [N m s/rad]")
    stiffness_scale: list[float] | None = Field(
        default=None, description="per-joint factor on stiffness and damping (robot joint order)"
    )
    armature: float = Field(
        default=0.0,
        ge=0.0,
        description="reflected rotor inertia added to every driven joint [kg m^2]",
    )


class GripperSpec(_Model):
    """A gripper or hand."""

    kind: Literal["rigid", "hand"] = Field(
        description="rigid: fixed fingers (open/close have no effect); hand: position-servoed "
        "finger joints"
    )
    bodies: list[str] = Field(
        min_length=1, description="bodies whose contacts count as finger contact"
    )
    joints: list[str] = Field(default_factory=list, description="finger joints (kind hand)")
    open: list[float] = Field(default_factory=list, description="open configuration [rad]")
    closed: list[float] = Field(default_factory=list, description="closed configuration [rad]")
    stiffness: float = Field(default=2.0, gt=0.0, description="finger servo stiffness [N m/rad]")
    damping: float = Field(default=0.05, ge=0.0, description="finger servo damping [N m s/rad]")
    max_torque_nm: float = Field(default=0.7, gt=0.0, description="finger joint torque limit [N m]")
    armature: float = Field(
        default=0.001, ge=0.0, description="reflected rotor inertia of each finger joint [kg m^2]"
    )


class CameraSpec(_Model):
    """An RGB-D camera, mounted on a frame of the robot or fixed in the scene."""

    frame: str | None = Field(
        default=None,
        description="optical frame name (x right, y down, z forward) for a mounted camera",
    )
    position_m: Vec3 | None = Field(
        default=None, description="fixed camera position in the world [m]"
    )
    look_at_m: Vec3 | None = Field(default=None, description="point a fixed camera looks at [m]")
    width_px: int = Field(default=640, gt=0, le=4096, description="image width [px]")
    height_px: int = Field(default=480, gt=0, le=4096, description="image height [px]")
    fovy_deg: float = Field(
        default=60.0, gt=1.0, lt=170.0, description="vertical field of view [deg]"
    )
    far_m: float = Field(
        default=5.0,
        gt=0.0,
        description="depth range [m]: farther (and background) pixels read 0 (invalid)",
    )


class FtSensorSpec(_Model):
    """A wrist force/torque sensor: the wrench between the frame's body and its parent body."""

    frame: str = Field(description="sensor frame (site on the first body beyond the sensor)")


class JointLimitOverride(_Model):
    """Tightened limits of one joint (any field left out keeps the description's value)."""

    q_min: float | None = Field(default=None, description="lower position limit [rad]")
    q_max: float | None = Field(default=None, description="upper position limit [rad]")
    dq_max: float | None = Field(default=None, gt=0.0, description="velocity limit [rad/s]")
    tau_max: float | None = Field(default=None, gt=0.0, description="torque limit [N m]")


class RobotFile(_Model):
    """A parsed and validated robot file."""

    name: str = Field(description="robot name")
    description: str = Field(description="robot description builder, a key of the scene module")
    servo_rate_hz: float = Field(gt=0.0, le=10000.0, description="servo loop rate [Hz]")
    physics_dt_s: float = Field(gt=0.0, le=0.01, description="physics time step [s]")
    command_mode: CommandMode = Field(description="native command mode of the joints")
    drive: DriveSpec
    gravity_compensation: bool = Field(
        default=True,
        description="the drive compensates the robot's own gravity (as industrial "
        "controllers and the Franka do)",
    )
    groups: dict[str, GroupSpec] = Field(min_length=1, description="arms / joint groups by name")
    home: dict[str, float] = Field(
        default_factory=dict, description="home position per joint [rad]; default: description's"
    )
    ft_sensors: dict[str, FtSensorSpec] = Field(default_factory=dict)
    grippers: dict[str, GripperSpec] = Field(default_factory=dict)
    cameras: dict[str, CameraSpec] = Field(default_factory=dict)
    limits: dict[str, JointLimitOverride] = Field(default_factory=dict)

    @property
    def servo_dt_s(self) -> float:
        """Servo period [s]."""
        return 1.0 / self.servo_rate_hz

    @property
    def substeps(self) -> int:
        """Physics steps per servo period."""
        return round(self.servo_dt_s / self.physics_dt_s)


def _check_cross_refs(robot: RobotFile) -> list[str]:
    problems: list[str] = []
    ratio = robot.servo_dt_s / robot.physics_dt_s
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        problems.append(
            f"physics_dt_s: {robot.physics_dt_s} must divide the servo period "
            f"{robot.servo_dt_s} s a whole number of times"
        )
    sensors = set(robot.ft_sensors)
    for name, cam in robot.cameras.items():
        if (cam.frame is None) == (cam.position_m is None):
            problems.append(f"cameras.{name}: give either frame or position_m (and look_at_m)")
        if cam.position_m is not None and cam.look_at_m is None:
            problems.append(f"cameras.{name}.look_at_m: required with position_m")
    for name, grip in robot.grippers.items():
        if grip.kind == "hand" and not (len(grip.joints) == len(grip.open) == len(grip.closed) > 0):
            problems.append(
                f"grippers.{name}: a hand needs joints, open and closed of equal length"
            )
    for name, group in robot.groups.items():
        for role, frame in group.frames.items():
            if role.startswith("ft") and frame not in {s.frame for s in robot.ft_sensors.values()}:
                problems.append(
                    f"groups.{name}.frames.{role}: {frame!r} is no ft_sensors frame; "
                    f"sensors are {sorted(sensors)}"
                )
    if robot.drive.stiffness_scale is not None:
        n = len({j for g in robot.groups.values() for j in g.joints})
        if len(robot.drive.stiffness_scale) != n:
            problems.append(
                f"drive.stiffness_scale: {len(robot.drive.stiffness_scale)} values for {n} joints"
            )
    return problems


def parse_robot_file(data: Mapping[str, Any], source: str) -> RobotFile:
    """Validate robot-file data.

    Args:
        data: the parsed YAML mapping.
        source: the file name to put in error messages.

    Raises:
        ConfigError: one line per problem, each ``SOURCE: KEY.PATH: MESSAGE``.
    """
    try:
        robot = RobotFile.model_validate(data)
    except ValidationError as e:
        lines = [
            f"{source}: {'.'.join(str(p) for p in err['loc']) or '(top level)'}: {err['msg']}"
            for err in e.errors()
        ]
        raise ConfigError("\n".join(lines)) from e
    problems = _check_cross_refs(robot)
    if problems:
        raise ConfigError("\n".join(f"{source}: {p}" for p in problems))
    return robot


def load_robot_file(name_or_path: str | Path) -> RobotFile:
    """Load a robot file by robot name (from :data:`ROBOTS_DIR`) or by path.

    Raises:
        ConfigError: missing file, bad YAML, or invalid content (the message names file and key).
    """
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        path = ROBOTS_DIR / f"{name_or_path}.yaml"
    try:
        text = path.read_text()
    except OSError as e:
        known = sorted(p.stem for p in ROBOTS_DIR.glob("*.yaml"))
        raise ConfigError(f"robot file {path} cannot be read ({e}); known robots: {known}") from e
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from e
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: (top level): expected a mapping, got {type(data).__name__}")
    return parse_robot_file(data, str(path))
