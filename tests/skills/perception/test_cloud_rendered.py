"""Box and grasp estimates on MuJoCo depth renders (with depth noise and dropout)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import mujoco
import numpy as np
import pytest

from drivers.interfaces import RGBDFrame
from drivers.mujoco.camera import RendererPool
from skills.perception.cloud_box import (
    PREMISES,
    CloudBoxEstimate,
    CloudBoxEstimator,
    CloudBoxParams,
)
from skills.perception.grasp_points import GraspPointParams, GraspPointRanker
from tests.skills.perception.render_scene import (
    SimCamera,
    add_camera,
    base_spec,
    body_pose,
    compile_scene,
    place_mocap_body,
)

TABLE_Z = 0.75
EXTENTS = np.array([0.405, 0.42, 0.31])
APPROACH = {"left": np.array([0.0, -1.0, 0.0]), "right": np.array([0.0, 1.0, 0.0])}
CAN_RADIUS, CAN_HALF_HEIGHT = 0.033, 0.06
CAN_EYE = np.array([-0.1, -0.45, 1.3])


class Scene(NamedTuple):
    """A compiled scene with one movable (mocap) object and the renderer its cameras share."""

    model: mujoco.MjModel
    data: mujoco.MjData
    pool: RendererPool


def scene_with(add_object: str) -> Iterator[Scene]:
    """Table, one mocap object (``box`` or ``can``) and the camera that looks at it."""
    spec = base_spec(TABLE_Z)
    body = spec.worldbody.add_body(name=add_object, mocap=True)
    if add_object == "box":
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX, size=(EXTENTS / 2).tolist(), rgba=[0.8, 0.6, 0.4, 1]
        )
        add_camera(spec, "scene", np.array([-0.7, 0.0, 1.6]), np.array([0.45, 0.0, 0.8]))
    else:
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[CAN_RADIUS, CAN_HALF_HEIGHT, 0],
            rgba=[0.7, 0.1, 0.1, 1],
        )
        add_camera(spec, "scene", CAN_EYE, np.array([0.5, 0.0, 0.8]))
    model, data = compile_scene(spec)
    pool = RendererPool(model)
    yield Scene(model, data, pool)
    pool.close()


@pytest.fixture(scope="module")
def box_scene() -> Iterator[Scene]:
    yield from scene_with("box")


@pytest.fixture(scope="module")
def can_scene() -> Iterator[Scene]:
    yield from scene_with("can")


def yaw_quat(yaw: float) -> list[float]:
    return [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]


def render_box(scene: Scene, seed: int) -> tuple[np.ndarray, RGBDFrame]:
    """The box at a random pose on the table, seen by a camera behind two (absent) arms."""
    rng = np.random.default_rng(seed)
    pos = [rng.uniform(0.35, 0.6), rng.uniform(-0.15, 0.15), TABLE_Z + EXTENTS[2] / 2]
    place_mocap_body(scene.model, scene.data, "box", pos, yaw_quat(rng.uniform(-np.pi, np.pi)))
    cam = SimCamera(
        scene.model,
        scene.data,
        "scene",
        depth_noise_m=0.002,
        dropout=0.01,
        seed=seed,
        pool=scene.pool,
    )
    return body_pose(scene.model, scene.data, "box"), cam.capture()


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_box_centroid_and_extents_within_1_cm_at_random_poses(box_scene: Scene, seed: int) -> None:
    T_true, frame = render_box(box_scene, seed)
    params = CloudBoxParams(workspace_lower_m=(-0.5, -1.0, 0.5), workspace_upper_m=(1.5, 1.0, 1.5))
    est = CloudBoxEstimator(params).estimate(
        frame.depth_m, frame.intrinsics.K, frame.T_world_camera, APPROACH
    )
    assert isinstance(est, CloudBoxEstimate), est
    assert np.linalg.norm(est.centroid_world - T_true[:3, 3]) <= 0.01
    R_true = T_true[:3, :3]
    matched = np.abs(R_true.T @ est.T_world_box[:3, :3]) @ est.extents_m
    assert np.all(np.abs(matched - EXTENTS) <= 0.01), matched
    assert est.premises == PREMISES
    # Contacts: on the two faces whose normals best face each arm (ground truth).
    k = int(np.argmax(np.abs(R_true.T @ np.array([0.0, 1.0, 0.0]))))
    for arm, direction in APPROACH.items():
        c = est.contacts[arm]
        n_true = R_true[:, k] * (-np.sign(R_true[:, k] @ direction))
        face_centre = T_true[:3, 3] + n_true * EXTENTS[k] / 2
        assert np.linalg.norm(c.point_world - face_centre) <= 0.015
        assert c.normal_world @ -n_true > np.cos(np.deg2rad(3))


def test_empty_table_gives_a_message_not_a_box() -> None:
    spec = base_spec(TABLE_Z)
    add_camera(spec, "scene", np.array([-0.7, 0.0, 1.6]), np.array([0.45, 0.0, 0.8]))
    model, data = compile_scene(spec)
    cam = SimCamera(model, data, "scene", depth_noise_m=0.002, seed=0)
    frame = cam.capture()
    cam.close()
    params = CloudBoxParams(workspace_lower_m=(-0.5, -1.0, 0.5), workspace_upper_m=(1.5, 1.0, 1.5))
    est = CloudBoxEstimator(params).estimate(
        frame.depth_m, frame.intrinsics.K, frame.T_world_camera, APPROACH
    )
    assert not isinstance(est, CloudBoxEstimate)
    assert "no object" in est.message


CAN_POSES = {
    "standing": (0.0, CAN_HALF_HEIGHT),
    "lying": (np.pi / 2, CAN_RADIUS),
    "diagonal": (np.pi / 4, CAN_HALF_HEIGHT * np.cos(np.pi / 4) + CAN_RADIUS * np.sin(np.pi / 4)),
}


@pytest.mark.parametrize("pose", list(CAN_POSES))
@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_can_grasp_pair_near_the_cutting_plane_and_antipodal(
    can_scene: Scene, pose: str, yaw: float
) -> None:
    tilt, z = CAN_POSES[pose]
    q = np.zeros(4)
    mujoco.mju_mulQuat(
        q, np.array(yaw_quat(yaw)), np.array([np.cos(tilt / 2), np.sin(tilt / 2), 0, 0])
    )
    model, data = can_scene.model, can_scene.data
    place_mocap_body(model, data, "can", [0.5, 0.0, TABLE_Z + z], q)
    cam = SimCamera(
        model, data, "scene", depth_noise_m=0.001, dropout=0.01, seed=1, pool=can_scene.pool
    )
    frame = cam.capture()
    eye = CAN_EYE
    params = GraspPointParams(workspace_lower_m=(0.0, -0.5, 0.5), workspace_upper_m=(1.0, 0.5, 1.2))
    res = GraspPointRanker(params).rank(frame.depth_m, frame.intrinsics.K, frame.T_world_camera)
    assert len(res.objects) == 1, res.message
    g = res.objects[0]
    T_true = body_pose(model, data, "can")
    axis, centre = T_true[:3, 2], T_true[:3, 3]
    pair = g.pair
    for p in (pair.thumb_m, pair.fingers_m):
        assert abs((p - centre) @ axis) <= 0.02  # within 2 cm of the true cutting plane
    # Antipodal within 10 degrees (the estimate's contact normals and line).
    assert np.rad2deg(pair.terms.antipodal * np.pi / 2) <= 10.0
    line = (pair.fingers_m - pair.thumb_m) / np.linalg.norm(pair.fingers_m - pair.thumb_m)
    assert np.rad2deg(np.arcsin(abs(line @ axis))) <= 10.0  # fingers close across the axis

    def radial(p: np.ndarray) -> np.ndarray:
        r = (p - centre) - axis * ((p - centre) @ axis)
        return r / np.linalg.norm(r)

    # True surface normals: on opposite sides of the axis (one view sees about ±75 degrees).
    gt_angle = np.rad2deg(np.arccos(np.clip(radial(pair.thumb_m) @ -radial(pair.fingers_m), -1, 1)))
    assert gt_angle <= 60.0
    # Hand pose: palm towards the object, pre-grasp 10 cm back along the approach.
    z_hand = g.T_world_grasp[:3, 2]
    assert z_hand @ (g.T_world_grasp[:3, 3] - eye) > 0
    assert np.allclose(g.T_world_grasp[:3, 3] - g.T_world_pregrasp[:3, 3], 0.10 * z_hand)
    assert abs(g.T_world_grasp[:3, 1] @ axis) < np.sin(np.deg2rad(10))
