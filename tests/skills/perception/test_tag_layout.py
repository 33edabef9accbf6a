"""Tag placements on a box: frames, the OpenCV corner order, the face texture."""

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.perception.tag_detector import TagDetector, TagDetectorParams
from skills.perception.tag_layout import (
    BoxTagLayout,
    TagPlacement,
    default_box_layout,
    face_rotation,
    face_texture,
    tag_image,
    tag_object_points,
)

EXTENTS = (0.405, 0.42, 0.31)


@pytest.mark.parametrize("face", ["+x", "-x", "+y", "-y", "+z", "-z"])
def test_face_frames_are_right_handed_with_z_along_the_outward_normal(face: str) -> None:
    R = face_rotation(face)  # type: ignore[arg-type]
    assert np.allclose(R.T @ R, np.eye(3))
    assert np.isclose(np.linalg.det(R), 1.0)
    axis = "xyz".index(face[1])
    assert R[axis, 2] == (1.0 if face[0] == "+" else -1.0)


def test_default_layout_puts_a_target_and_four_supports_on_each_grasp_face() -> None:
    layout = default_box_layout(EXTENTS)
    assert layout.faces() == ["+y", "-y"]
    for face in ("+y", "-y"):
        roles = sorted(layout.tag(i).role for i in layout.tag_ids(face))  # type: ignore[arg-type]
        assert roles == ["support"] * 4 + ["target"]
        target = layout.T_box_tag(layout.target(face).tag_id)  # type: ignore[arg-type]
        sign = 1.0 if face[0] == "+" else -1.0
        assert np.allclose(target[:3, 3], [0.0, sign * EXTENTS[1] / 2, 0.0])
        assert np.allclose(target[:3, 2], [0.0, sign, 0.0])


def test_every_tag_corner_lies_on_its_face() -> None:
    layout = default_box_layout(EXTENTS)
    half = np.asarray(EXTENTS) / 2
    for t in layout.tags:
        T = layout.T_box_tag(t.tag_id)
        corners = tag_object_points(t.size_m) @ T[:3, :3].T + T[:3, 3]
        assert np.allclose(np.abs(corners[:, 1]), half[1])
        assert np.all(np.abs(corners) <= half + 1e-12)


def test_tags_that_do_not_fit_on_the_face_are_rejected() -> None:
    with pytest.raises(SkillError, match="does not fit"):
        BoxTagLayout(EXTENTS, (TagPlacement(0, "+y", (0.19, 0.0), 0.05, "target"),))
    with pytest.raises(SkillError, match="unique"):
        BoxTagLayout(
            EXTENTS,
            (
                TagPlacement(0, "+y", (0.0, 0.0), 0.05, "target"),
                TagPlacement(0, "-y", (0.0, 0.0), 0.05, "target"),
            ),
        )


def test_tag_image_has_a_black_border_and_rejects_unknown_ids() -> None:
    img = tag_image(3, 80)
    assert img.shape == (80, 80)
    assert img[:10].max() == 0 and img[:, -10:].max() == 0
    with pytest.raises(SkillError, match="36h11"):
        tag_image(5000, 80)


def test_face_texture_corners_follow_the_opencv_object_point_order() -> None:
    """Detected corner k of each tag sits at the texture pixel of object point k."""
    layout = default_box_layout(EXTENTS)
    px_per_m = 1000.0
    img = face_texture(layout, "+y", px_per_m)
    w, h = img.shape[1] / px_per_m, img.shape[0] / px_per_m
    found = TagDetector(TagDetectorParams(edge_refine=False)).detect(img)
    assert [d.tag_id for d in found] == layout.tag_ids("+y")
    for d in found:
        t = layout.tag(d.tag_id)
        obj = tag_object_points(t.size_m)[:, :2] + np.asarray(t.center_on_face_m)
        expected = np.column_stack([(obj[:, 0] + w / 2), (h / 2 - obj[:, 1])]) * px_per_m - 0.5
        assert np.abs(d.corners_px - expected).max() < 1.5
