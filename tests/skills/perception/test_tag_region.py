"""The tag region of interest: it holds every tag the whole image shows, searching it finds
the same corners, and it gives way to the whole image when it cannot be trusted."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from ambidex.errors import SkillError
from drivers.mujoco.world import MujocoWorld
from drivers.scenes import build_world
from skills.perception.tag_detector import TagDetector
from skills.perception.tag_layout import default_box_layout
from skills.perception.tag_region import TagRegionParams, predict_tag_region, tag_points_by_face

EXTENTS_M = (0.20, 0.30, 0.20)


@pytest.fixture(scope="module")
def world() -> Iterator[MujocoWorld]:
    w = build_world("torso_dual_arm", seed=1, options={"randomize": False, "render": "thread"})
    assert isinstance(w, MujocoWorld)
    yield w
    w.close()


def test_the_region_holds_every_tag_and_searching_it_finds_the_same_corners(
    world: MujocoWorld,
) -> None:
    faces = tag_points_by_face(default_box_layout(EXTENTS_M))
    detector = TagDetector()
    T_world_box = world.object_pose("box")
    for cam in world.robot.cameras.values():
        frame = cam.capture(depth=False)
        whole = detector.detect(frame.rgb)
        assert len(whole) >= 3, cam.name
        region = predict_tag_region(
            T_world_box,
            faces,
            frame.T_world_camera,
            frame.intrinsics.K,
            frame.intrinsics.width_px,
            frame.intrinsics.height_px,
            TagRegionParams(),
        )
        assert region is not None, cam.name
        u0, v0, u1, v1 = region
        assert (u1 - u0) * (v1 - v0) < 0.6 * 640 * 480  # the saving: well under the frame
        corners = np.concatenate([d.corners_px for d in whole])
        assert corners[:, 0].min() > u0 + 20 and corners[:, 0].max() < u1 - 20, cam.name
        assert corners[:, 1].min() > v0 + 20 and corners[:, 1].max() < v1 - 20, cam.name
        part = detector.detect_region(frame.rgb, region)
        assert [d.tag_id for d in part] == [d.tag_id for d in whole]
        for a, b in zip(part, whole, strict=True):
            assert np.abs(a.corners_px - b.corners_px).max() < 0.01, (cam.name, a.tag_id)


K = np.array([[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]])


def camera_at(position: list[float], z_axis: list[float], x_axis: list[float]) -> np.ndarray:
    """``T_world_camera`` of an optical frame at ``position`` looking along ``z_axis``."""
    z, x = np.array(z_axis, dtype=float), np.array(x_axis, dtype=float)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = position
    return T


def test_no_region_when_the_tagged_faces_turn_away_or_the_box_is_behind_the_camera() -> None:
    faces = tag_points_by_face(default_box_layout(EXTENTS_M))  # tags on the +-y faces
    box = np.eye(4)
    p = TagRegionParams(margin_px=10.0, margin_fraction=0.0)
    side = camera_at([0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0])  # sees the +y face
    region = predict_tag_region(box, faces, side, K, 640, 480, p)
    assert region is not None
    # the 3 x 3 tags of the +y face span 0.148 m of a 0.85 m view distance: 87 px + margins
    u0, v0, u1, v1 = region
    assert 100 <= u1 - u0 <= 112 and 100 <= v1 - v0 <= 112
    assert abs((u0 + u1) / 2 - 320) <= 1 and abs((v0 + v1) / 2 - 240) <= 1
    above = camera_at([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0])  # faces edge-on
    assert predict_tag_region(box, faces, above, K, 640, 480, p) is None
    behind = camera_at([0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])  # looks away
    assert predict_tag_region(box, faces, behind, K, 640, 480, p) is None
    near = camera_at([0.0, 0.2, 0.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0])  # 5 cm off the face
    assert predict_tag_region(box, faces, near, K, 640, 480, p) is None  # covers the frame
    off = camera_at([3.0, 1.0, 0.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0])  # box out of view
    assert predict_tag_region(box, faces, off, K, 640, 480, p) is None


def test_bad_region_settings_and_a_region_outside_the_image_are_refused() -> None:
    with pytest.raises(SkillError, match="margins"):
        TagRegionParams(margin_px=-1.0)
    with pytest.raises(SkillError, match="max_area_fraction"):
        TagRegionParams(max_area_fraction=0.0)
    with pytest.raises(SkillError, match="not inside the 640x480 image"):
        TagDetector().detect_region(np.zeros((480, 640, 3), np.uint8), (0, 0, 641, 10))
