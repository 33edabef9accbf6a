"""Box localisation from synthetic projected tags: the vote, the refinement, the failures."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ambidex.errors import SkillError
from skills.perception.tag_detector import TagDetection, TagDetectorParams
from skills.perception.tag_layout import default_box_layout, tag_object_points
from skills.perception.tag_pose import TagPoseCandidates, project_points
from skills.perception.tags import BoxTagEstimate, BoxTagLocaliser, TagsNotFound

LAYOUT = default_box_layout((0.405, 0.42, 0.31))
K = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])
DIST = np.zeros(5)


def pose(rotvec: tuple[float, float, float], t: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = t
    return T


def box_facing_camera(distance_m: float, yaw_rad: float = 0.3) -> np.ndarray:
    """T_camera_box with the box's +y face towards the camera, turned by ``yaw_rad``."""
    # Box +y towards the camera (-z of the optical frame), box +z up (-y of the optical frame).
    R = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])
    T = np.eye(4)
    T[:3, :3] = R @ Rotation.from_euler("z", yaw_rad).as_matrix()
    T[:3, 3] = [0.03, -0.02, distance_m + 0.21]
    return T


def detections(
    T_camera_box: np.ndarray, ids: list[int], noise_px: float, seed: int = 0
) -> list[TagDetection]:
    rng = np.random.default_rng(seed)
    out = []
    for i in ids:
        T_bt = LAYOUT.T_box_tag(i)
        pts = tag_object_points(LAYOUT.tag(i).size_m)
        uv = project_points(pts, T_camera_box @ T_bt, K, DIST)
        out.append(TagDetection(i, uv + rng.normal(0.0, noise_px, uv.shape)))
    return out


def test_synthetic_tags_give_the_box_pose_in_the_world() -> None:
    T_camera_box = box_facing_camera(0.8)
    T_world_camera = pose((0.1, -0.2, 0.3), (0.5, 0.1, 1.2))
    est = BoxTagLocaliser(LAYOUT).localise(
        detections(T_camera_box, LAYOUT.tag_ids("+y"), 0.2), K, DIST, T_world_camera, "wrist"
    )
    assert isinstance(est, BoxTagEstimate)
    T_true = T_world_camera @ T_camera_box
    assert np.linalg.norm(est.T_world_box[:3, 3] - T_true[:3, 3]) < 0.003
    assert Rotation.from_matrix(est.T_world_box[:3, :3].T @ T_true[:3, :3]).magnitude() < 0.01
    assert est.votes == 5 and est.reprojection_px < 0.5


def test_palm_targets_sit_on_the_grasp_faces_pointing_into_the_box() -> None:
    T_camera_box = box_facing_camera(0.8)
    est = BoxTagLocaliser(LAYOUT).localise(
        detections(T_camera_box, LAYOUT.tag_ids("+y"), 0.0), K, DIST, np.eye(4), "wrist"
    )
    assert isinstance(est, BoxTagEstimate)
    for face, sign in (("+y", 1.0), ("-y", -1.0)):
        T_box_palm = np.linalg.inv(est.T_world_box) @ est.T_world_palm[face]
        assert np.allclose(T_box_palm[:3, 3], [0.0, sign * 0.21, 0.0], atol=1e-6)
        assert np.allclose(T_box_palm[:3, 2], [0.0, -sign, 0.0], atol=1e-6)
        assert np.allclose(T_box_palm[:3, 1], [0.0, 0.0, 1.0], atol=1e-6)
    assert set(est.T_world_target) == {"+y"}


def test_vote_picks_the_support_tags_orientation_when_the_target_solution_flips() -> None:
    """The target's best-reprojection solution is the mirrored one; the supports outvote it."""
    T_camera_box = box_facing_camera(0.9)
    loc = BoxTagLocaliser(LAYOUT)
    cands = loc.compute_candidates(detections(T_camera_box, LAYOUT.tag_ids("+y"), 0.0), K, DIST)
    target = cands[0]
    assert len(target.T_camera_tag) == 2
    cands[0] = TagPoseCandidates(0, target.T_camera_tag[::-1], target.reprojection_px[::-1])
    vote, poses = loc.vote_face("+y", cands)
    assert vote.votes == 5 and vote.target_flipped is True
    T_true = T_camera_box @ LAYOUT.T_box_tag(0)
    assert Rotation.from_matrix(poses[0][:3, :3].T @ T_true[:3, :3]).magnitude() < 1e-3
    wrong = Rotation.from_matrix(cands[0].T_camera_tag[0][:3, :3].T @ T_true[:3, :3])
    assert wrong.magnitude() > np.deg2rad(5)


def test_two_tags_in_view_fail_with_the_camera_and_the_expected_tags() -> None:
    est = BoxTagLocaliser(LAYOUT).localise(
        detections(box_facing_camera(0.8), [0, 3], 0.1), K, DIST, np.eye(4), "left_wrist"
    )
    assert isinstance(est, TagsNotFound)
    assert "left_wrist" in est.message and str(LAYOUT.tag_ids()) in est.message
    assert est.seen_ids == (0, 3)


def test_tags_of_other_boxes_are_ignored() -> None:
    found = detections(box_facing_camera(0.8), [0, 1], 0.1)
    found += [dataclasses.replace(found[0], tag_id=42), dataclasses.replace(found[1], tag_id=43)]
    est = BoxTagLocaliser(LAYOUT).localise(found, K, DIST, np.eye(4), "wrist")
    assert isinstance(est, TagsNotFound) and est.seen_ids == (0, 1)


def test_inconsistent_corners_fail_on_the_reprojection_error() -> None:
    found = detections(box_facing_camera(0.8), LAYOUT.tag_ids("+y"), 0.1)
    shifted = [
        dataclasses.replace(d, corners_px=d.corners_px + 6.0 * (k % 2)) for k, d in enumerate(found)
    ]
    est = BoxTagLocaliser(LAYOUT).localise(shifted, K, DIST, np.eye(4), "wrist")
    assert isinstance(est, TagsNotFound)
    assert "reprojects" in est.message or "agree" in est.message


@pytest.mark.parametrize("yaw", [-0.5, 0.0, 0.5])
def test_box_is_within_5_mm_at_1_m_when_turned_against_the_camera(yaw: float) -> None:
    T_camera_box = box_facing_camera(1.0, yaw)
    est = BoxTagLocaliser(LAYOUT).localise(
        detections(T_camera_box, LAYOUT.tag_ids("+y"), 0.2, seed=3), K, DIST, np.eye(4), "c"
    )
    assert isinstance(est, BoxTagEstimate)
    assert np.linalg.norm(est.T_camera_box[:3, 3] - T_camera_box[:3, 3]) < 0.005


def test_detector_params_reject_too_few_edge_samples_and_a_zero_perimeter() -> None:
    with pytest.raises(SkillError, match=r"edge_samples must be at least 3.*got 2"):
        TagDetectorParams(edge_samples=2)
    with pytest.raises(SkillError, match=r"\(0, 4\], got 0.0"):
        TagDetectorParams(min_marker_perimeter_rate=0.0)
