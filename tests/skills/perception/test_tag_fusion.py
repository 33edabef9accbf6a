"""Fusing per-camera tag estimates: opposite faces measure the box between them."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ambidex.errors import SkillError
from skills.perception.tag_fusion import fuse_box_estimates, mean_rotation
from skills.perception.tag_layout import T_box_face, default_box_layout
from skills.perception.tags import BoxTagEstimate

LAYOUT = default_box_layout((0.20, 0.30, 0.20))
TRUE_EXTENTS = np.array([0.21, 0.315, 0.19])


def true_box() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", 0.15).as_matrix()
    T[:3, 3] = [0.5, 0.02, 1.0]
    return T


def seen_from(camera: str, face: str, tilt_rad: float = 0.0) -> BoxTagEstimate:
    """What a camera that localises ``face`` reports, knowing only the nominal box.

    ``tilt_rad`` turns the face about its x axis: opposite faces have opposite x axes, so equal
    tilts on both are opposite errors that the fusion averages away.
    """
    T_world_face = true_box() @ T_box_face(TRUE_EXTENTS, face)  # type: ignore[arg-type]
    T_world_face[:3, :3] = T_world_face[:3, :3] @ Rotation.from_rotvec([tilt_rad, 0, 0]).as_matrix()
    nominal = np.asarray(LAYOUT.extents_m)
    T_world_box = T_world_face @ np.linalg.inv(T_box_face(nominal, face))  # type: ignore[arg-type]
    return BoxTagEstimate(
        camera,
        0.0,
        T_world_box,
        np.eye(4),
        {},
        {},
        5,
        (),
        0.3,
        (face,),  # type: ignore[arg-type]
    )


def test_one_camera_misplaces_the_centre_by_the_size_error_but_not_its_face() -> None:
    fused = fuse_box_estimates([seen_from("left_wrist", "+y")], LAYOUT)
    err = fused.T_world_box[:3, 3] - true_box()[:3, 3]
    assert np.isclose(np.linalg.norm(err), (TRUE_EXTENTS[1] - 0.30) / 2)
    palm_true = true_box() @ T_box_face(TRUE_EXTENTS, "+y")
    assert np.allclose(fused.T_world_palm["+y"][:3, 3], palm_true[:3, 3])
    assert fused.faces_seen == ("+y",)


def test_two_cameras_on_opposite_faces_measure_the_centre_and_the_width() -> None:
    fused = fuse_box_estimates(
        [seen_from("left_wrist", "+y", 0.004), seen_from("right_wrist", "-y", 0.004)], LAYOUT
    )
    assert np.allclose(fused.T_world_box[:3, 3], true_box()[:3, 3], atol=1e-6)
    assert np.isclose(fused.extents_m[1], TRUE_EXTENTS[1], atol=1e-4)
    assert np.allclose(fused.extents_m[[0, 2]], [0.20, 0.20])
    assert Rotation.from_matrix(fused.T_world_box[:3, :3].T @ true_box()[:3, :3]).magnitude() < 1e-3
    for face in ("+y", "-y"):
        face_true = true_box() @ T_box_face(TRUE_EXTENTS, face)  # type: ignore[arg-type]
        assert np.allclose(fused.T_world_palm[face][:3, 3], face_true[:3, 3], atol=1e-6)
    assert fused.cameras == ("left_wrist", "right_wrist") and fused.votes == 10


def test_mean_rotation_of_two_rotations_is_half_way() -> None:
    a = Rotation.from_rotvec([0, 0, 0.2]).as_matrix()
    b = Rotation.from_rotvec([0, 0, 0.4]).as_matrix()
    mid = Rotation.from_matrix(mean_rotation([a, b])).as_rotvec()
    assert np.allclose(mid, [0, 0, 0.3])
    with pytest.raises(SkillError):
        fuse_box_estimates([], LAYOUT)
