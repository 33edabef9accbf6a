"""Turn a robot description plus its robot file into a MuJoCo spec ready for a scene's objects.

:func:`robot_spec` loads the URDF (``drivers.mujoco.urdf_loader``) and adds what the robot file
says: physics step and integrator, gravity compensation on every robot body (routed through the
actuators so measured joint torques include it), one actuator per driven joint (a position servo
or a torque motor), finger servos, force/torque sensor pairs and mounted cameras. Collision bits:
robot geoms do not collide with each other (self-collision off, as on the real robots' controllers
that do not check it), but collide with everything else.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from ambidex.errors import ConfigError
from ambidex.servo import CommandMode
from drivers.descriptions import Description
from drivers.mujoco.camera import MJCAM_FROM_OPTICAL
from drivers.mujoco.urdf_loader import description_to_mjspec
from drivers.robot_file import CameraSpec, RobotFile

ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1
"""Robot geoms: collide with world geoms, not with each other."""
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 3
"""Objects, table, floor: collide with the robot and each other."""
STAT_EXTENT_M = 2.0
"""Model extent; the cameras' near plane is 0.01 of it (2 cm), the far plane 5x it (10 m)."""


def actuator_name(joint: str) -> str:
    """Name of the actuator driving ``joint``."""
    return f"{joint}_drive"


def driven_joints(robot: RobotFile) -> tuple[str, ...]:
    """Every joint of the robot file's groups, in order of first appearance."""
    seen: dict[str, None] = {}
    for group in robot.groups.values():
        seen.update(dict.fromkeys(group.joints))
    return tuple(seen)


class JointGains(NamedTuple):
    """Servo gains per driven joint, in ``driven_joints`` order.

    Attributes:
        stiffness: [N m/rad], shape (n,).
        damping: [N m s/rad], shape (n,).
    """

    stiffness: np.ndarray
    damping: np.ndarray


def joint_gains(robot: RobotFile) -> JointGains:
    """Servo stiffness [N m/rad] and damping [N m s/rad] per driven joint."""
    n = len(driven_joints(robot))
    scale = (
        np.ones(n) if robot.drive.stiffness_scale is None else np.array(robot.drive.stiffness_scale)
    )
    return JointGains(robot.drive.stiffness * scale, robot.drive.damping * scale)


def _quat(R: np.ndarray) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q.tolist()


def look_at(
    position_m: Sequence[float] | np.ndarray, target_m: Sequence[float] | np.ndarray
) -> np.ndarray:
    """``T_world_optical`` of a camera at ``position_m`` looking at ``target_m``, up = z."""
    p = np.asarray(position_m, dtype=float)
    z = np.asarray(target_m, dtype=float) - p
    if np.linalg.norm(z) < 1e-9:
        raise ConfigError(f"camera at {position_m} cannot look at itself")
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = p
    return T


def add_camera(spec: mujoco.MjSpec, name: str, cam: CameraSpec, description: Description) -> None:
    """Add a MuJoCo camera at a mounted camera's optical frame or at a fixed camera's pose."""
    if cam.frame is not None:
        frame = description.frame(cam.frame)
        body = spec.body(frame.parent)
        T = np.asarray(frame.T_parent_frame)
    else:
        body = spec.worldbody
        T = look_at(cam.position_m or (0, 0, 0), cam.look_at_m or (1, 0, 0))
    body.add_camera(
        name=name,
        pos=T[:3, 3].tolist(),
        quat=_quat(T[:3, :3] @ MJCAM_FROM_OPTICAL),
        fovy=cam.fovy_deg,
    )


def robot_bodies(spec: mujoco.MjSpec) -> list[mujoco.MjsBody]:
    """Every body of the spec except the world (call before objects are added)."""
    return [b for b in spec.bodies if b.name != "world"]


def robot_spec(
    description: Description, robot: RobotFile, limits_tau: dict[str, float]
) -> mujoco.MjSpec:
    """The robot's MuJoCo spec: URDF, physics options, drives, sensors and mounted cameras.

    Args:
        description: the robot description.
        robot: the validated robot file.
        limits_tau: torque limit per driven joint [N m] (the actuators' force range).

    Raises:
        ConfigError: a joint, frame or body named in the robot file is not in the description.
    """
    spec = description_to_mjspec(description)
    # The URDF parser already dropped the URDF's visuals; keep the scene's visual-only geoms
    # (tag decals, fault occluders), which the compiler would otherwise discard.
    spec.compiler.discardvisual = False
    spec.option.timestep = robot.physics_dt_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.visual.quality.offsamples = 0
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.stat.extent = STAT_EXTENT_M
    spec.visual.map.znear = 0.01
    spec.visual.map.zfar = 5.0
    for body in robot_bodies(spec):
        if robot.gravity_compensation:
            body.gravcomp = 1.0
        for geom in body.geoms:
            geom.contype, geom.conaffinity = ROBOT_CONTYPE, ROBOT_CONAFFINITY
    kp, kv = joint_gains(robot)
    for k, name in enumerate(driven_joints(robot)):
        joint = spec.joint(name)
        if joint is None:
            raise ConfigError(f"robot file {robot.name}: joint {name!r} is not in the description")
        joint.armature = robot.drive.armature
        joint.actgravcomp = robot.gravity_compensation
        tau = limits_tau[name]
        act = spec.add_actuator(name=actuator_name(name), target=name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        if robot.drive.kind == "impedance" or robot.command_mode == CommandMode.TORQUE:
            act.set_to_motor()
        else:
            act.set_to_position(kp=float(kp[k]), kv=float(kv[k]))
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-tau, tau]
    for gname, grip in robot.grippers.items():
        for j in grip.joints:
            joint = spec.joint(j)
            if joint is None:
                raise ConfigError(f"robot file {robot.name}: grippers.{gname}: unknown joint {j!r}")
            joint.actgravcomp = robot.gravity_compensation
            joint.armature = grip.armature
            act = spec.add_actuator(name=actuator_name(j), target=j)
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.set_to_position(kp=grip.stiffness, kv=grip.damping)
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-grip.max_torque_nm, grip.max_torque_nm]
    for sname, sensor in robot.ft_sensors.items():
        if spec.site(sensor.frame) is None:
            raise ConfigError(
                f"robot file {robot.name}: ft_sensors.{sname}: unknown frame {sensor.frame!r}"
            )
        for kind, suffix in (
            (mujoco.mjtSensor.mjSENS_FORCE, "force"),
            (mujoco.mjtSensor.mjSENS_TORQUE, "torque"),
        ):
            spec.add_sensor(
                name=f"{sname}_{suffix}",
                type=kind,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                objname=sensor.frame,
            )
    for cname, cam in robot.cameras.items():
        if cam.frame is not None:
            add_camera(spec, cname, cam, description)
    return spec


def add_environment(spec: mujoco.MjSpec) -> None:
    """Floor, lights and a neutral sky (no textures, cheap to render)."""
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[4.0, 4.0, 0.05],
        rgba=[0.55, 0.57, 0.6, 1.0],
        contype=WORLD_CONTYPE,
        conaffinity=WORLD_CONAFFINITY,
    )
    spec.worldbody.add_light(
        name="key", pos=[0.5, 0.0, 3.0], dir=[0.0, 0.0, -1.0], castshadow=False
    )
    spec.worldbody.add_light(
        name="fill", pos=[-1.5, 1.5, 2.5], dir=[0.5, -0.5, -0.7], castshadow=False
    )
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.4, 0.4, 0.4]
