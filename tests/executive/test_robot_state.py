"""The robot sampler's compiled paths against their references, on one sample of a world.

Links: the compiled kinematics (``skills.kinematics.link_poses``) against pinocchio's, the path
a model with other joints takes. Objects: MuJoCo's body poses converted in one call against the
ground truth's ``T_world_object`` through the same conversion (bit for bit) and through
pinocchio's ``SE3ToXYZQUAT``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from drivers.scenes import build_world
from executive.robot_state import RobotSampler

WXYZ = [0, 1, 2, 6, 3, 4, 5]


def test_compiled_links_and_objects_equal_the_pinocchio_and_ground_truth_paths() -> None:
    with build_world("dual_panda", 1, {}) as world:
        arm = world.robot.arms["left"]
        arm.command_position(arm.home + np.array([0.4, -0.3, 0.2, -0.5, 0.3, 0.6, -0.2]))
        for _ in range(10):
            world.keepalive()
            world.advance(0.01)
        sampler = RobotSampler(world)
        assert sampler._packed is not None and sampler._object_bodies is not None
        compiled = sampler.sample(world.now_s())
        sampler._packed, sampler._object_bodies = None, None  # the reference paths
        reference = sampler.sample(world.now_s())
        truth = world.ground_truth
        pinocchio_objects = np.array(
            [pin.SE3ToXYZQUAT(pin.SE3(truth.object_pose(n))) for n in sampler.objects]
        ).reshape(-1, 7)[:, WXYZ]
    assert compiled.links.shape == (len(sampler.link_keys), 7)
    assert float(np.abs(compiled.links - reference.links).max()) <= 1e-12
    assert np.abs(compiled.links[:, 3:]).max() > 0.1  # quaternions, not zeros
    assert np.array_equal(compiled.objects, reference.objects)
    assert np.array_equal(compiled.objects, pinocchio_objects)
    for arm_name, q in compiled.q.items():
        assert np.array_equal(q, reference.q[arm_name])
    assert compiled.qpos is not None and reference.qpos is not None
    assert np.array_equal(compiled.qpos, reference.qpos)
