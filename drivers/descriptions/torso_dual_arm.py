"""Hand-written URDF of a 15-DoF dual-arm torso approximating the Yaskawa Motoman SDA10.

THIS IS AN APPROXIMATION written for ambidex (system A), not a manufacturer description: the
kinematic structure (one torso yaw joint, two 7-DoF S-L-E-U-R-B-T arms), the joint ranges and
speeds follow the SDA10's data sheet; link lengths, masses and inertias are round numbers of the
right size (0.74 m from S to the wrist centre), and the links are simple cylinders. Each arm ends
in a wrist force/torque sensor (the ``arm_<side>_palm`` body hangs on it, so MuJoCo's force
sensor between ``arm_<side>_link_7_t`` and the palm is the wrist sensor) and a palm carrying three
rigid fingers held in their collinear pose, with a flat rubber pad across the fingertips that
squeezes the box. A wrist camera per arm sits on the palm, looking past the fingers.

Link frames: every joint's child link frame sits at the joint with the joint axis along its z
(S, E, R, T: along the arm) or y (L, U, B: bending). At q = 0 the arms point straight out
sideways (left along +y, right along -y) from shoulders 1.20 m above the floor.

Named frames (FrameSpec, == MuJoCo sites) per side ``s`` in {left, right}:
``s_gripper`` (centre of the fingertip pad surface, z along the approach direction, x along the
finger line), ``s_ft`` (wrist sensor origin, z along the arm), ``s_wrist_camera`` (optical frame:
x right, y down, z forward; 10 cm off the arm axis on the palm, tilted 6 deg toward the axis,
image down along the finger line so that at home the image is upright).

Home pose (:data:`Q_HOME`): torso straight, the grippers 0.70 m apart at (0.50, +-0.35, 1.00) m,
facing each other (approach along -+y), finger lines vertical; the two arms are mirror images.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.descriptions import Description
from skills.kinematics.model import FrameSpec

NAME = "torso_dual_arm"

TORSO_JOINT = "torso_joint_b1"
SIDES: tuple[str, str] = ("left", "right")

PEDESTAL_HEIGHT_M = 0.90
"""Height of the torso yaw axis origin above the floor [m]."""
SHOULDER_OFFSET_M = (0.0, 0.22, 0.30)
"""Left shoulder (joint S) in the torso link frame [m]; the right one is mirrored in y."""
PALM_THICKNESS_M = 0.03
FINGER_LENGTH_M = 0.07
PAD_THICKNESS_M = 0.01
FT_THICKNESS_M = 0.035
"""Wrist F/T sensor body between flange and palm [m]."""
CAMERA_OFFSET_M = 0.10
"""Wrist camera offset from the arm axis, perpendicular to the finger line [m]."""
CAMERA_TILT_RAD = np.deg2rad(6.0)
"""Wrist camera tilt toward the arm axis [rad]."""


@dataclass(frozen=True)
class _Joint:
    suffix: str
    axis: str  # "z" (along the arm) or "y" (bending)
    offset_m: float  # distance along the arm from the previous joint
    lower_deg: float
    upper_deg: float
    velocity_deg_s: float
    effort_nm: float
    link_mass_kg: float
    link_length_m: float  # cylinder length of the child link, along its z
    link_radius_m: float


# SDA10 data sheet ranges and speeds; S to B (wrist centre) is 0.74 m, S to the pad 0.93 m.
_ARM: tuple[_Joint, ...] = (
    _Joint("1_s", "z", 0.00, -180, 180, 170, 200, 3.5, 0.10, 0.065),
    _Joint("2_l", "y", 0.10, -110, 110, 170, 200, 3.0, 0.17, 0.060),
    _Joint("3_e", "z", 0.17, -170, 170, 170, 120, 2.5, 0.17, 0.055),
    _Joint("4_u", "y", 0.17, -135, 135, 170, 120, 2.0, 0.16, 0.050),
    _Joint("5_r", "z", 0.16, -180, 180, 200, 60, 1.5, 0.14, 0.045),
    _Joint("6_b", "y", 0.14, -110, 110, 200, 60, 1.0, 0.05, 0.040),
    _Joint("7_t", "z", 0.05, -180, 180, 400, 30, 0.3, 0.02, 0.040),
)
ARM_JOINT_SUFFIXES: tuple[str, ...] = tuple(j.suffix for j in _ARM)
"""Joint name suffixes of one arm, shoulder to wrist (S, L, E, U, R, B, T)."""


def arm_joint(side: str, suffix: str) -> str:
    """Joint name of one arm joint, e.g. ``arm_left_joint_4_u``."""
    return f"arm_{side}_joint_{suffix}"


_TORSO_LIMITS_DEG = (-170.0, 170.0)
_TORSO_VELOCITY_DEG_S = 130.0
_TORSO_EFFORT_NM = 400.0
_DAMPING = 2.0
"""Joint viscous damping [N m s/rad] (drive-train friction of the emulated robot)."""

_FT_MASS_KG = 0.3
_PALM_MASS_KG = 0.9
"""Palm + three fingers + pad (everything beyond the wrist sensor) [kg]."""


def _fmt(v: np.ndarray | tuple[float, ...] | list[float]) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _cylinder_inertial(mass: float, length: float, radius: float) -> str:
    ixx = mass * (3 * radius**2 + length**2) / 12
    izz = mass * radius**2 / 2
    return (
        f'<inertial><origin xyz="0 0 {length / 2:.9g}"/><mass value="{mass:.9g}"/>'
        f'<inertia ixx="{ixx:.9g}" iyy="{ixx:.9g}" izz="{izz:.9g}" ixy="0" ixz="0" iyz="0"/>'
        f"</inertial>"
    )


def _box_inertial(mass: float, size: tuple[float, float, float], center_z: float) -> str:
    x, y, z = size
    return (
        f'<inertial><origin xyz="0 0 {center_z:.9g}"/><mass value="{mass:.9g}"/>'
        f'<inertia ixx="{mass * (y * y + z * z) / 12:.9g}" iyy="{mass * (x * x + z * z) / 12:.9g}"'
        f' izz="{mass * (x * x + y * y) / 12:.9g}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def _cylinder_collision(length: float, radius: float) -> str:
    return (
        f'<collision><origin xyz="0 0 {length / 2:.9g}"/>'
        f'<geometry><cylinder length="{length:.9g}" radius="{radius:.9g}"/></geometry></collision>'
    )


def _box_collision(size: tuple[float, float, float], center: tuple[float, float, float]) -> str:
    return (
        f'<collision><origin xyz="{_fmt(center)}"/>'
        f'<geometry><box size="{_fmt(size)}"/></geometry></collision>'
    )


def _revolute(
    name: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    rpy: tuple[float, float, float],
    axis: str,
    lower: float,
    upper: float,
    velocity: float,
    effort: float,
) -> str:
    axis_xyz = {"y": "0 1 0", "z": "0 0 1"}[axis]
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/><axis xyz="{axis_xyz}"/>'
        f'<limit lower="{lower:.9g}" upper="{upper:.9g}" velocity="{velocity:.9g}"'
        f' effort="{effort:.9g}"/><dynamics damping="{_DAMPING:.9g}"/></joint>'
    )


def _fixed(name: str, parent: str, child: str, xyz: tuple[float, float, float]) -> str:
    return (
        f'<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{_fmt(xyz)}"/></joint>'
    )


def joint_names() -> tuple[str, ...]:
    """All 15 joints: torso, then the left arm S..T, then the right arm S..T."""
    arms = [arm_joint(side, suffix) for side in SIDES for suffix in ARM_JOINT_SUFFIXES]
    return (TORSO_JOINT, *arms)


def _arm(side: str) -> list[str]:
    sign = 1.0 if side == "left" else -1.0
    parts: list[str] = []
    parent = "torso_link"
    x, y, z = SHOULDER_OFFSET_M
    # The arm's "along" axis (link z) points out sideways: rotate the torso frame about x.
    xyz: tuple[float, float, float] = (x, sign * y, z)
    rpy: tuple[float, float, float] = (-sign * np.pi / 2, 0.0, 0.0)
    for j in _ARM:
        link = f"arm_{side}_link_{j.suffix}"
        if j.suffix != "1_s":
            xyz, rpy = (0.0, 0.0, j.offset_m), (0.0, 0.0, 0.0)
        parts.append(
            _revolute(
                arm_joint(side, j.suffix),
                parent,
                link,
                xyz,
                rpy,
                j.axis,
                np.deg2rad(j.lower_deg),
                np.deg2rad(j.upper_deg),
                np.deg2rad(j.velocity_deg_s),
                j.effort_nm,
            )
        )
        parts.append(
            f'<link name="{link}">'
            + _cylinder_inertial(j.link_mass_kg, j.link_length_m, j.link_radius_m)
            + _cylinder_collision(j.link_length_m, j.link_radius_m)
            + "</link>"
        )
        parent = link
    ft = f"arm_{side}_ft_link"
    palm = f"arm_{side}_palm"
    flange = _ARM[-1].link_length_m
    parts.append(_fixed(f"arm_{side}_ft_mount", parent, ft, (0.0, 0.0, flange)))
    parts.append(
        f'<link name="{ft}">'
        + _cylinder_inertial(_FT_MASS_KG, FT_THICKNESS_M, 0.04)
        + _cylinder_collision(FT_THICKNESS_M, 0.04)
        + "</link>"
    )
    # The palm hangs on the sensor: its origin is the sensor's measuring plane.
    parts.append(_fixed(f"arm_{side}_palm_mount", ft, palm, (0.0, 0.0, FT_THICKNESS_M)))
    finger_z = PALM_THICKNESS_M + FINGER_LENGTH_M / 2
    pad_z = PALM_THICKNESS_M + FINGER_LENGTH_M + PAD_THICKNESS_M / 2
    palm_geoms = _box_collision((0.12, 0.09, PALM_THICKNESS_M), (0.0, 0.0, PALM_THICKNESS_M / 2))
    for fx in (-0.04, 0.0, 0.04):  # three fingers in a line along palm x (collinear pose)
        palm_geoms += _box_collision((0.022, 0.022, FINGER_LENGTH_M), (fx, 0.0, finger_z))
    palm_geoms += _box_collision((0.11, 0.05, PAD_THICKNESS_M), (0.0, 0.0, pad_z))
    parts.append(
        f'<link name="{palm}">'
        + _box_inertial(_PALM_MASS_KG, (0.12, 0.09, 0.08), 0.04)
        + palm_geoms
        + "</link>"
    )
    return parts


def urdf_text() -> str:
    """The URDF document of the whole robot (root link ``world``, ``base_link`` fixed on it)."""
    lo, hi = np.deg2rad(_TORSO_LIMITS_DEG)
    parts = [
        f'<robot name="{NAME}">',
        '<link name="world"/>',
        _fixed("base_link_world_joint", "world", "base_link", (0.0, 0.0, 0.0)),
        '<link name="base_link">'
        + _cylinder_inertial(60.0, PEDESTAL_HEIGHT_M, 0.18)
        + _cylinder_collision(PEDESTAL_HEIGHT_M - 0.02, 0.18)
        + "</link>",
        _revolute(
            TORSO_JOINT,
            "base_link",
            "torso_link",
            (0.0, 0.0, PEDESTAL_HEIGHT_M),
            (0.0, 0.0, 0.0),
            "z",
            lo,
            hi,
            np.deg2rad(_TORSO_VELOCITY_DEG_S),
            _TORSO_EFFORT_NM,
        ),
        '<link name="torso_link">'
        + _box_inertial(25.0, (0.25, 0.30, 0.40), 0.20)
        + _box_collision((0.25, 0.30, 0.40), (0.0, 0.0, 0.20))
        + "</link>",
    ]
    for side in SIDES:
        parts += _arm(side)
    parts.append("</robot>")
    return "\n".join(parts)


def _T(R: np.ndarray, p: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def frames() -> tuple[FrameSpec, ...]:
    """The named frames: gripper, F/T sensor and wrist camera of each arm."""
    out: list[FrameSpec] = []
    pad_surface = PALM_THICKNESS_M + FINGER_LENGTH_M + PAD_THICKNESS_M
    c, s = np.cos(CAMERA_TILT_RAD), np.sin(CAMERA_TILT_RAD)
    z_opt = np.array([0.0, s, c])  # along palm z, tilted toward the arm axis (+y)
    for side in SIDES:
        palm = f"arm_{side}_palm"
        out.append(FrameSpec(f"{side}_gripper", palm, _T(np.eye(3), (0.0, 0.0, pad_surface))))
        out.append(FrameSpec(f"{side}_ft", palm, np.eye(4)))
        # Image "down" along the finger line, toward the floor at home (the right palm is
        # turned half a turn about its z there, so its finger line points the other way).
        y_opt = np.array([-1.0, 0.0, 0.0]) if side == "left" else np.array([1.0, 0.0, 0.0])
        R_cam = np.column_stack([np.cross(y_opt, z_opt), y_opt, z_opt])
        out.append(
            FrameSpec(
                f"{side}_wrist_camera",
                palm,
                _T(R_cam, (0.0, -CAMERA_OFFSET_M, PALM_THICKNESS_M)),
            )
        )
    return tuple(out)


Q_HOME_LEFT = (0.293, 0.7844, 0.224, 0.7843, -0.1576, 1.5853, -1.1202)
"""Left arm home (S..T) [rad]; see the module docstring."""
Q_HOME_RIGHT = (-0.293, 0.7844, -0.224, 0.7843, 0.1576, 1.5853, -2.0214)
"""Right arm home (S..T) [rad]: the left one mirrored, T turned half a turn (finger line down)."""


def torso_dual_arm() -> Description:
    """System A: the SDA10-like torso with two arms, F/T sensors, palms and wrist cameras."""
    arms = {
        "torso": (TORSO_JOINT,),
        **{side: tuple(arm_joint(side, x) for x in ARM_JOINT_SUFFIXES) for side in SIDES},
    }
    q_home = {TORSO_JOINT: 0.0}
    q_home |= dict(zip(arms["left"], Q_HOME_LEFT, strict=True))
    q_home |= dict(zip(arms["right"], Q_HOME_RIGHT, strict=True))
    return Description(
        name=NAME,
        urdf=urdf_text(),
        frames=frames(),
        mesh_dirs=(),
        arms=arms,
        hands={},
        q_home=q_home,
        notes=__doc__ or "",
    )
