"""A region of interest of a MuJoCo camera: the full image's pixels inside (to the rasteriser's
rounding on edges), 0 outside, the same from the thread and the process, refused with depth."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import DriverError
from drivers.interfaces import RegionSnapshot
from drivers.mujoco.world import MujocoWorld
from drivers.scenes import build_world

REGION = (150, 60, 470, 400)
"""A rectangle of the 640 x 480 wrist image that holds the box's tags at the start of A."""


def _world(render: str) -> MujocoWorld:
    world = build_world("torso_dual_arm", seed=1, options={"render": render})
    assert isinstance(world, MujocoWorld)
    return world


def test_a_region_shows_the_full_images_pixels_inside_and_black_outside() -> None:
    with _world("thread") as w:
        cam = w.robot.cameras["left_wrist"]
        snap = cam.snapshot(depth=False)
        assert isinstance(snap, RegionSnapshot)
        full = snap.render().rgb
        part = snap.render_region(REGION)
        u0, v0, u1, v1 = REGION
        inside_full, inside = full[v0:v1, u0:u1], part.rgb[v0:v1, u0:u1]
        assert inside_full.std() > 20.0  # tags in view, not a blank wall
        differ = np.any(inside_full != inside, axis=2)
        assert differ.mean() < 1e-3  # only geometry edges round differently
        outside = part.rgb.copy()
        outside[v0:v1, u0:u1] = 0
        assert not outside.any()
        assert part.depth_m is None
        assert np.array_equal(part.T_world_camera, snap.render().T_world_camera)


def test_the_render_process_draws_the_same_region_as_the_thread() -> None:
    with _world("thread") as a, _world("process") as b:
        fa = a.robot.cameras["right_wrist"].snapshot(depth=False)
        fb = b.robot.cameras["right_wrist"].snapshot(depth=False)
        assert isinstance(fa, RegionSnapshot) and isinstance(fb, RegionSnapshot)
        assert np.array_equal(fa.render_region(REGION).rgb, fb.render_region(REGION).rgb)


def test_a_region_is_refused_with_depth_or_outside_the_image() -> None:
    with _world("thread") as w:
        cam = w.robot.cameras["left_wrist"]
        with pytest.raises(DriverError, match="colour only"):
            cam.snapshot(depth=True).render_region(REGION)
        with pytest.raises(DriverError, match="not inside the 640x480 image"):
            cam.snapshot(depth=False).render_region((600, 0, 700, 100))
