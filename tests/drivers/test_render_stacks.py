"""The renderers draw built-in cylinders with fewer stacks where no outline depends on them:
the same outlines and depth (to single pixels on an edge), shading within two grey levels; a
model with spheres (geoms, or sites in a drawn group) is drawn as before."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from drivers.mujoco.camera import SHADING_STACKS, ThreadRenderers, draw_snapshot, shading_stacks

W, H = 160, 120


def _scene(extra: str = "", quality: str = "") -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(
        f"""
<mujoco>
  <visual><global offwidth="{W}" offheight="{H}"/><quality offsamples="0" {quality}/></visual>
  <worldbody>
    <light pos="0.3 -0.2 2" dir="0 0 -1"/>
    <camera name="side" pos="0 -1.2 0.5" xyaxes="1 0 0 0 0.4 1" fovy="50"/>
    <geom type="plane" size="0 0 0.1" rgba="0.5 0.6 0.7 1"/>
    <geom type="cylinder" pos="-0.2 0 0.3" size="0.06 0.25" euler="0 50 0" rgba="0.8 0.8 0.8 1"/>
    <geom type="cylinder" pos="0.2 0 0.2" size="0.1 0.15" rgba="0.3 0.7 0.3 1"/>
    <geom type="box" pos="0 0.3 0.1" size="0.1 0.1 0.1" rgba="0.9 0.3 0.2 1"/>
    {extra}
  </worldbody>
</mujoco>"""
    )


def _draw(mine: ThreadRenderers) -> tuple[np.ndarray, np.ndarray]:
    rgb = np.empty((H, W, 3), dtype=np.uint8)
    depth = np.empty((H, W), dtype=np.float32)
    m = mine.model
    draw_snapshot(
        mine, 0, W, H, m.qpos0.copy(), m.body_pos[:0], m.body_quat[:0], m.geom_rgba.copy(), rgb,
        depth,
    )  # fmt: skip
    return rgb, depth


def _draw_with_model_stacks(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """The image with the model's own stacks (what MuJoCo draws by default)."""
    mine = ThreadRenderers(model)
    try:
        mine.model.vis.quality.numstacks = model.vis.quality.numstacks  # before the renderer
        return _draw(mine)
    finally:
        mine.close()


def test_stacks_drop_only_where_no_geom_outline_depends_on_them() -> None:
    assert shading_stacks(_scene()) == SHADING_STACKS < 16  # cylinders, boxes, a plane
    assert shading_stacks(_scene('<geom type="sphere" pos="0 0 1" size="0.1"/>')) == 16
    assert shading_stacks(_scene('<geom type="capsule" pos="0 0 1" size="0.1 0.2"/>')) == 16
    assert shading_stacks(_scene('<site type="sphere" pos="0 0 1" size="0.1"/>')) == 16
    hidden = '<site type="sphere" group="4" pos="0 0 1" size="0.1"/>'  # as the frames' sites
    assert shading_stacks(_scene(hidden)) == SHADING_STACKS
    assert shading_stacks(_scene(quality='numstacks="2"')) == 2  # never more than the model's
    model = _scene()
    mine = ThreadRenderers(model)
    try:
        assert mine.model.vis.quality.numstacks == SHADING_STACKS
        assert model.vis.quality.numstacks == 16  # the world's model is left as it was
    finally:
        mine.close()


def test_cylinders_with_fewer_stacks_keep_their_outline_and_shade_within_a_grey_level() -> None:
    model = _scene()
    mine = ThreadRenderers(model)
    try:
        rgb, depth = _draw(mine)
    finally:
        mine.close()
    ref_rgb, ref_depth = _draw_with_model_stacks(model)
    green = (ref_rgb[..., 1].astype(int) - ref_rgb[..., 0]) > 30  # the upright cylinder
    assert green.mean() > 0.02
    assert not np.array_equal(rgb, ref_rgb)  # fewer stacks were drawn
    # shading within two grey levels; only single pixels on an outline (the same line
    # rasterised from other end points) may flip between a cylinder and what is behind it
    levels = np.abs(rgb.astype(int) - ref_rgb).max(axis=2)
    flipped = levels > 2
    assert flipped.sum() <= 4
    moved = np.abs(depth - ref_depth) > 1e-4  # [m, raw depth]
    assert moved.sum() <= 4
    assert np.array_equal(depth > 0, ref_depth > 0)


@pytest.mark.parametrize("element", ["geom", "site"])  # a site in a drawn group (0-2) too
def test_a_model_with_spheres_is_drawn_exactly_as_before(element: str) -> None:
    model = _scene(f'<{element} type="sphere" pos="0 0 0.5" size="0.1" rgba="0.2 0.2 0.9 1"/>')
    mine = ThreadRenderers(model)
    try:
        rgb, depth = _draw(mine)
    finally:
        mine.close()
    ref_rgb, ref_depth = _draw_with_model_stacks(model)
    assert np.array_equal(rgb, ref_rgb)
    assert depth.tobytes() == ref_depth.tobytes()
