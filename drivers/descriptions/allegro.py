"""Allegro hand from example-robot-data and ``arm_hand`` (system C): a Panda carrying it.

Source: ``example-robot-data/robots/allegro_hand_description/urdf/allegro_right_hand.urdf``
(upstream Wonik Robotics ``allegro_hand_description``, BSD). Right hand, 16 joints: fingers 0
(index, joints 0-3), 1 (middle, 4-7), 2 (ring, 8-11) and the thumb (12-15). Links and joints are
prefixed ``allegro_`` (``allegro_joint_0.0`` ... ``allegro_joint_15.0``).

Changes to the upstream file (so that MuJoCo accepts it and both engines read the same numbers):

- Inertias of ``link_3.0``, ``link_7.0``, ``link_11.0`` and ``link_15.0`` violate the triangle
  inequality of principal moments; :func:`drivers.descriptions.compose.balance_inertias` raises the
  two smaller moments (same principal axes) in the URDF text instead of leaving it to MuJoCo's
  ``balanceinertia``.
- Joint ``<dynamics>``: upstream damping 3-10 N m s/rad and friction 5-12 N m (Gazebo tuning;
  more than the fingers' real torque) are replaced by :data:`FINGER_DAMPING` and no friction.
- The palm's inertial origin is kept as upstream (+4.75 cm along the palm z, although the palm box
  lies at -4.75 cm); it is a known upstream oddity, kept so the hand's mass matches upstream.
- The upstream collision box of thumb link 13 overlaps the palm box over most of joint 12's
  range (up to 1 cm); palm-link 13 contacts are excluded (``Description.collision_excludes``).
- Visual meshes are STL and would be readable, but the loader discards visuals by default; the
  upstream box / sphere collision primitives are what MuJoCo simulates.

Mounting (approximate): ``allegro_palm_link`` sits 9.5 cm beyond the Panda flange (the palm box's
depth, so its wrist face is on the flange), rotated -45 deg about the flange z like the Franka hand
so that at the Panda ready pose the palm normal (+x of the palm) points along world +x.

Frames: ``arm_flange`` (Panda flange), ``hand_palm`` (palm surface centre, z along the palm normal,
x towards the fingers), ``hand_<finger>_tip`` for ``index``, ``middle``, ``ring``, ``thumb`` (at the
centre of each 12 mm fingertip sphere, axes of the tip link) and ``hand_grasp`` (see
:data:`GRASP_IN_PALM`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from drivers.descriptions import Description
from drivers.descriptions.compose import (
    attach,
    balance_inertias,
    example_robot_data_dir,
    on_world,
    parse,
    pose,
    prefix_names,
    set_joint_dynamics,
    to_text,
)
from drivers.descriptions.panda import FLANGE_LINK, PANDA_HOME, PANDA_JOINTS, mesh_dirs, panda_arm
from skills.kinematics.model import FrameSpec

PREFIX = "allegro_"
HAND_JOINTS = tuple(f"{PREFIX}joint_{i}.0" for i in range(16))
"""The 16 hand joints: index 0-3, middle 4-7, ring 8-11, thumb 12-15."""
FINGERTIP_LINKS = {
    "index": f"{PREFIX}link_3.0_tip",
    "middle": f"{PREFIX}link_7.0_tip",
    "ring": f"{PREFIX}link_11.0_tip",
    "thumb": f"{PREFIX}link_15.0_tip",
}
FINGERTIP_RADIUS_M = 0.012
"""Radius of the fingertip collision spheres [m] (upstream)."""
FINGER_DAMPING = 0.1
"""Joint damping of the hand joints [N m s/rad] (replaces the upstream Gazebo values)."""
PALM_LINK = f"{PREFIX}palm_link"
PALM_DEPTH_M = 0.095
"""Palm length along its z from the wrist face to the finger bases [m] (upstream palm box)."""
T_FLANGE_PALM = pose((0.0, 0.0, PALM_DEPTH_M), (0.0, 0.0, -math.pi / 4))
"""Pose of the palm link in the Panda flange (``panda_link8``)."""
T_PALM_SURFACE = np.array(
    [[0.0, 0.0, 1.0, 0.0111], [0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, -0.0475], [0.0, 0.0, 0.0, 1.0]]
)
"""``hand_palm``: the palm box's front face centre (x = +1.11 cm), z = palm normal, x = fingers."""
GRASP_IN_PALM = np.array(
    [[0.0, 0.0, 1.0, 0.08], [0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.02], [0.0, 0.0, 0.0, 1.0]]
)
"""``hand_grasp`` in the palm link: 8 cm along the palm normal from the palm link origin (about 7 cm
in front of the palm face) and 2 cm beyond the finger bases; z along the palm normal (the approach
direction), x towards the fingers. It is roughly where the thumb and the index/middle tips meet
when the fingers are half closed (joints 1-3 at 0.8/0.6/0.4 rad, thumb 1.3/0.5/0.5/0.5 rad), an
approximate precision-grasp centre."""
HAND_OPEN = dict.fromkeys(HAND_JOINTS, 0.0) | {f"{PREFIX}joint_12.0": 0.5}
"""An open hand [rad]: fingers straight, thumb joint 12 at 0.5 rad (lower limit 0.263 rad)."""


def allegro_hand() -> ET.Element:
    """The right Allegro hand, names prefixed ``allegro_``, inertias balanced, dynamics replaced."""
    path = (
        example_robot_data_dir()
        / "robots"
        / "allegro_hand_description"
        / "urdf"
        / "allegro_right_hand.urdf"
    )
    hand = prefix_names(parse(path.read_text()), PREFIX)
    balance_inertias(hand)
    set_joint_dynamics(hand, HAND_JOINTS, damping=FINGER_DAMPING, friction=0.0)
    return hand


def hand_frames() -> tuple[FrameSpec, ...]:
    """Palm, grasp and fingertip frames of the hand."""
    return (
        FrameSpec("hand_palm", PALM_LINK, T_PALM_SURFACE),
        FrameSpec("hand_grasp", PALM_LINK, GRASP_IN_PALM),
        *(
            FrameSpec(f"hand_{finger}_tip", link, np.eye(4))
            for finger, link in FINGERTIP_LINKS.items()
        ),
    )


def arm_hand() -> Description:
    """System C: a Panda (base at the world origin) carrying the right Allegro hand."""
    arm = panda_arm("")
    attach(arm, allegro_hand(), FLANGE_LINK, T_FLANGE_PALM, "allegro_mount_joint")
    robot = on_world("arm_hand", [(arm, np.eye(4))])
    q_home = dict(zip(PANDA_JOINTS, PANDA_HOME, strict=True))
    q_home["allegro_joint_12.0"] = 0.5
    q_home |= {j: q for j, q in HAND_OPEN.items() if j not in q_home}
    return Description(
        name="arm_hand",
        urdf=to_text(robot),
        frames=(FrameSpec("arm_flange", FLANGE_LINK, np.eye(4)), *hand_frames()),
        mesh_dirs=mesh_dirs(),
        arms={"arm": PANDA_JOINTS},
        hands={"hand": HAND_JOINTS},
        q_home=q_home,
        notes=__doc__ or "",
        collision_excludes=((PALM_LINK, f"{PREFIX}link_13.0"),),
    )
