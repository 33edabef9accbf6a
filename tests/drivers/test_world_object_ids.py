"""MujocoWorld.object_pose reads each object's body by the id found at construction."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ambidex.errors import DriverError
from drivers.scenes import build_world


def test_object_pose_is_the_named_bodys_pose_bit_for_bit_after_the_world_moved() -> None:
    with build_world("arm_hand", seed=0) as world:
        world.advance(0.05)  # the objects settle: poses that are not the initial ones
        assert len(world.objects) >= 2
        for name in world.objects:
            bid = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, name)
            T = world.object_pose(name)
            assert T.shape == (4, 4)
            np.testing.assert_array_equal(T[:3, :3], world.data.xmat[bid].reshape(3, 3))
            np.testing.assert_array_equal(T[:3, 3], world.data.xpos[bid])
            np.testing.assert_array_equal(T[3], [0.0, 0.0, 0.0, 1.0])
        # a robot body is not an object, though MuJoCo knows its name
        robot_body = mujoco.mj_id2name(world.model, mujoco.mjtObj.mjOBJ_BODY, 1)
        assert robot_body not in world.objects
        with pytest.raises(DriverError, match="no object"):
            world.object_pose(robot_body)
