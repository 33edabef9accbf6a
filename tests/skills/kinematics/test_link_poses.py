"""The compiled link poses equal pinocchio's: kinematics to 1e-12, quaternions bit for bit.

``skills/kinematics/link_poses.py`` replaces ``pin.framesForwardKinematics`` and one
``pin.SE3ToXYZQUAT`` per link in the robot recording; on random configurations of the three
robots (``torso_dual_arm``, ``dual_panda``, ``arm_hand``) every link's position and quaternion
(pinocchio's sign convention) is pinocchio's to 1e-12, and on the same rotation matrices the
quaternion is pinocchio's exactly.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from drivers.descriptions import Description
from drivers.descriptions.allegro import arm_hand
from drivers.descriptions.panda import dual_panda
from drivers.descriptions.torso_dual_arm import torso_dual_arm
from skills.kinematics.link_poses import (
    frame_poses_wxyz_into,
    pack_frames,
    rotation_poses_wxyz_into,
)
from skills.kinematics.model import RobotModel

WXYZ = [0, 1, 2, 6, 3, 4, 5]
"""pinocchio's ``[x, y, z, qx, qy, qz, qw]`` as ``[x, y, z, qw, qx, qy, qz]``."""


@pytest.mark.parametrize("description", [torso_dual_arm, dual_panda, arm_hand])
def test_link_poses_are_pinocchio_s_on_random_configurations(
    description: Callable[[], Description],
) -> None:
    robot = RobotModel.from_urdf(description().urdf, description().frames)
    pm = robot.pin_model
    data = pm.createData()
    fids = [f for f, frame in enumerate(pm.frames) if frame.type == pin.FrameType.BODY]
    tree = robot.kinematic_tree([pm.frames[f].name for f in fids])
    assert tree is not None, "every joint of the three robots is a 1-DoF one"
    packed = pack_frames(tree)
    lo = np.maximum(robot.q_min, -np.pi)
    hi = np.minimum(robot.q_max, np.pi)
    rng = np.random.default_rng(3)
    out = np.empty((len(fids), 7))
    worst = 0.0
    for _ in range(200):
        q = rng.uniform(lo, hi)
        frame_poses_wxyz_into(q, *packed, out)
        pin.framesForwardKinematics(pm, data, q)
        expected = np.array([pin.SE3ToXYZQUAT(data.oMf[f]) for f in fids])[:, WXYZ]
        worst = max(worst, float(np.abs(out - expected).max()))
    assert worst <= 1e-12, worst


def test_quaternions_of_the_same_matrices_are_pinocchio_s_bit_for_bit() -> None:
    """Every branch of the conversion (positive trace; largest diagonal entry x, y or z,
    where qw takes either sign) on random rotations and on the axis permutations."""
    rng = np.random.default_rng(5)
    rotations = [pin.Quaternion(*(v / np.linalg.norm(v))).toRotationMatrix()
                 for v in rng.normal(size=(4000, 4))]  # fmt: skip
    for perm in ([0, 1, 2], [1, 2, 0], [2, 0, 1]):
        for signs in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]):
            rotations.append(np.eye(3)[perm] * np.array(signs)[:, None])
    rotations = [R for R in rotations if np.linalg.det(R) > 0]
    positions = rng.normal(size=(len(rotations), 3))
    flat = np.array([R.ravel() for R in rotations])
    out = np.empty((len(rotations), 7))
    rows = np.arange(len(rotations), dtype=np.int64)[::-1].copy()
    rotation_poses_wxyz_into(flat, positions, rows, out)
    expected = np.array([pin.SE3ToXYZQUAT(pin.SE3(rotations[r], positions[r])) for r in rows])[
        :, WXYZ
    ]
    assert np.array_equal(out, expected)
    traces = flat[:, 0] + flat[:, 4] + flat[:, 8]
    assert (traces > 0).any() and (traces <= 0).sum() > 1000
