"""Perception leaves on the simulated scenes: estimates on the blackboard, FAILURE with reasons."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import py_trees
import pytest
from py_trees.common import Status
from pydantic import ValidationError

from ambidex.errors import BehaviourError
from behaviours.context import LeafContext
from behaviours.perception.estimate_box_cloud import EstimateBoxCloud, EstimateBoxCloudParams
from behaviours.perception.localise_box_tags import LocaliseBoxTags, LocaliseBoxTagsParams
from behaviours.perception.rank_grasp_points import RankGraspPoints, RankGraspPointsParams
from drivers.interfaces import World
from drivers.scenes import build_world
from executive.bus import EventBus
from executive.metrics import RunMetrics


@pytest.fixture(autouse=True)
def clean_blackboard() -> Iterator[None]:
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def world_of(scene: str, **options: Any) -> World:
    return build_world(scene, seed=1, options={"randomize": False, **options})


def context(world: World) -> tuple[LeafContext, EventBus, RunMetrics]:
    bus = EventBus(mirror_blackboard=False)
    metrics = RunMetrics(clock=bus.now_s)
    return LeafContext(world=world, events=bus, metrics=metrics), bus, metrics


def bb(key: str) -> Any:
    return py_trees.blackboard.Blackboard.get(key)


def localise_once(world: World, params: LocaliseBoxTagsParams) -> LocaliseBoxTags:
    """A localiser ticked once on the world 10 ms in (the occluders are placed by then)."""
    world.advance(0.01)
    ctx, bus, _ = context(world)
    bus.deliver(world.now_s())
    leaf = LocaliseBoxTags("localise", params)
    leaf.setup(context=ctx)
    leaf.tick_once()
    return leaf


def angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    return float(np.rad2deg(np.arccos(np.clip((np.trace(R_a.T @ R_b) - 1) / 2, -1.0, 1.0))))


def test_localise_box_tags_writes_the_box_and_one_palm_target_per_arm() -> None:
    world = world_of("torso_dual_arm")
    ctx, _, metrics = context(world)
    leaf = LocaliseBoxTags("localise", LocaliseBoxTagsParams(cameras=("left_wrist",)))
    leaf.setup(context=ctx)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS, leaf.feedback_message
    T_true = world.object_pose("box")
    T = bb("/box/pose")
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) <= 0.005
    assert angle_deg(T[:3, :3], T_true[:3, :3]) <= 2.0
    palms = bb("/box/grasp_poses")
    assert set(palms) == {"left", "right"} and palms["left"][1, 3] > palms["right"][1, 3]
    assert np.isclose(np.linalg.norm(palms["left"][:3, 3] - palms["right"][:3, 3]), 0.30, atol=0.01)
    assert metrics.samples("localise.votes")[-1].value >= 3
    world.close()


@pytest.mark.parametrize("seed", [1, 2])
def test_two_wrist_cameras_fix_the_box_centre_of_a_randomised_box(seed: int) -> None:
    """One camera places the box centre by the nominal size; the two opposite faces measure it."""
    world = build_world("torso_dual_arm", seed=seed)
    ctx, _, _ = context(world)
    leaf = LocaliseBoxTags("localise", LocaliseBoxTagsParams())
    leaf.setup(context=ctx)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS, leaf.feedback_message
    assert "['+y', '-y']" in leaf.feedback_message
    T_true = world.object_pose("box")
    assert np.linalg.norm(bb("/box/pose")[:3, 3] - T_true[:3, 3]) <= 0.002
    assert angle_deg(bb("/box/pose")[:3, :3], T_true[:3, :3]) <= 0.5
    assert bb("/box/unseen_grasp_faces") == ()
    world.close()


def test_localise_box_tags_reports_an_occluded_grasp_face_as_unseen_with_a_nominal_width() -> None:
    plate = {"object": "box", "face": "+y", "start_s": 0.0}
    world = build_world("torso_dual_arm", seed=1, options={"faults": {"occluders": [plate]}})
    leaf = localise_once(world, LocaliseBoxTagsParams())
    assert leaf.status == Status.SUCCESS, leaf.feedback_message
    assert bb("/box/unseen_grasp_faces") == ("+y",)
    assert "['+y'] unseen" in leaf.feedback_message and "not measured" in leaf.feedback_message
    palms = bb("/box/grasp_poses")
    assert np.isclose(abs(palms["left"][1, 3] - palms["right"][1, 3]), 0.30, atol=0.002)
    world.close()


def test_localise_box_tags_fails_naming_the_cameras_when_the_faces_are_covered() -> None:
    plates = [
        {"object": "box", "face": face, "size_m": 0.22, "distance_m": 0.02} for face in ("+y", "-y")
    ]
    world = world_of("torso_dual_arm", faults={"occluders": plates})
    leaf = localise_once(world, LocaliseBoxTagsParams())
    assert leaf.status == Status.FAILURE
    for camera in ("'left_wrist'", "'right_wrist'"):
        assert camera in leaf.feedback_message
    assert "[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]" in leaf.feedback_message
    assert not py_trees.blackboard.Blackboard.exists("/box/pose")
    world.close()


def test_localise_box_tags_still_finds_the_box_when_only_the_target_tag_is_covered() -> None:
    plate = {"object": "box", "face": "+y", "size_m": 0.05, "distance_m": 0.01}
    world = world_of("torso_dual_arm", faults={"occluders": [plate]})
    world.advance(0.01)
    ctx, bus, _ = context(world)
    bus.deliver(world.now_s())
    leaf = LocaliseBoxTags("localise", LocaliseBoxTagsParams(cameras=("left_wrist",)))
    leaf.setup(context=ctx)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS, leaf.feedback_message
    assert "from 4 tags" in leaf.feedback_message
    assert np.linalg.norm(bb("/box/pose")[:3, 3] - world.object_pose("box")[:3, 3]) <= 0.005
    world.close()


def test_continuous_localisation_refreshes_at_the_camera_rate_and_fails_when_lost() -> None:
    dropout = {"sensor": "left_wrist", "start_s": 0.2}
    world = world_of("torso_dual_arm", faults={"dropouts": [dropout]})
    ctx, bus, metrics = context(world)
    params = LocaliseBoxTagsParams(
        cameras=("left_wrist",), continuous=True, period_s=0.05, lost_after_s=0.2
    )
    leaf = LocaliseBoxTags("servo_tags", params)
    leaf.setup(context=ctx)
    statuses = []
    for _ in range(50):
        bus.deliver(world.now_s())
        leaf.tick_once()
        statuses.append(leaf.status)
        if leaf.status != Status.RUNNING:
            break
        world.advance(0.01)
    assert statuses[-1] == Status.FAILURE and "left_wrist" in leaf.feedback_message
    assert 0.34 <= world.now_s() <= 0.41  # last estimate at 0.15 s, lost after 0.2 s
    assert len(metrics.samples("servo_tags.votes")) == 4  # t = 0, 0.05, 0.10, 0.15 s
    world.close()


def test_estimate_box_cloud_writes_pose_extents_and_contacts_in_the_world() -> None:
    world = world_of("dual_panda")
    ctx, _, metrics = context(world)
    leaf = EstimateBoxCloud("box_cloud", EstimateBoxCloudParams())
    leaf.setup(context=ctx)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS, leaf.feedback_message
    T_true = world.object_pose("box")
    T, ext = bb("/box/pose"), bb("/box/extents")
    assert not T.flags.writeable and not ext.flags.writeable  # shared by reference
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) <= 0.01
    matched = np.abs(T_true[:3, :3].T @ T[:3, :3]) @ ext
    assert np.all(np.abs(matched - [0.405, 0.42, 0.31]) <= 0.01), matched
    contacts = bb("/box/contacts")
    assert contacts["left"].point_world[1] > T_true[1, 3] + 0.19
    assert contacts["right"].point_world[1] < T_true[1, 3] - 0.19
    assert contacts["left"].normal_world[1] < -0.95
    assert "cloud" in metrics.metrics["box_cloud.stages_ms"]
    world.close()


def test_estimate_box_cloud_fails_with_the_reason_when_the_camera_is_dark() -> None:
    world = world_of("dual_panda", faults={"dropouts": [{"sensor": "scene", "start_s": 0.0}]})
    ctx, _, _ = context(world)
    leaf = EstimateBoxCloud("box_cloud", EstimateBoxCloudParams())
    leaf.setup(context=ctx)
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert "camera 'scene'" in leaf.feedback_message and "points" in leaf.feedback_message
    world.close()


def test_rank_grasp_points_writes_a_grasp_on_a_table_object_and_the_pregrasp_10_cm_back() -> None:
    world = world_of("arm_hand")
    ctx, _, metrics = context(world)
    leaf = RankGraspPoints("grasps", RankGraspPointsParams())
    leaf.setup(context=ctx)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS, leaf.feedback_message
    T, T_pre, obj = bb("/grasp/pose"), bb("/grasp/pregrasp_pose"), bb("/grasp/object")
    assert np.allclose(T[:3, 3] - T_pre[:3, 3], 0.10 * T[:3, 2])
    nearest = min(
        np.linalg.norm(obj.centroid_m[:2] - world.object_pose(n)[:2, 3])
        for n in ("can", "box_a", "box_b")
    )
    assert nearest <= 0.03
    assert metrics.metrics["grasps.objects"] == 3
    assert obj.pair.terms.antipodal * 90.0 <= 10.0
    world.close()


def test_leaves_build_without_a_world_and_reject_an_inverted_workspace() -> None:
    for leaf in (
        LocaliseBoxTags("a", LocaliseBoxTagsParams()),
        EstimateBoxCloud("b", EstimateBoxCloudParams()),
        RankGraspPoints("c", RankGraspPointsParams()),
    ):
        assert leaf.status == Status.INVALID
    with pytest.raises(ValidationError, match="must be below"):
        EstimateBoxCloudParams(workspace_lower_m=(1.0, 0.0, 0.0), workspace_upper_m=(0.5, 1, 1))
    with pytest.raises(BehaviourError, match="no camera 'nope'"):
        LocaliseBoxTags("a", LocaliseBoxTagsParams(cameras=("nope",))).setup(
            context=context(world_of("torso_dual_arm"))[0]
        )


def test_localise_box_tags_rejects_a_non_positive_box_edge_when_the_tree_loads() -> None:
    with pytest.raises(ValidationError, match=r"box edge lengths must be in \(0, 2\] m"):
        LocaliseBoxTagsParams(box_extents_m=(0.2, 0.0, 0.2))
