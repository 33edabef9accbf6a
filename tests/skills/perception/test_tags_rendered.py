"""Tag localisation on MuJoCo renders of a tagged box (``drivers.mujoco.tag_box``).

The renders have image noise; poses are compared with the simulator's ground truth.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from drivers.mujoco.camera import RendererPool
from drivers.mujoco.tag_box import add_tagged_box
from skills.perception.tag_detector import TagDetector
from skills.perception.tag_layout import (
    BoxTagLayout,
    TagPlacement,
    default_box_layout,
    tag_object_points,
)
from skills.perception.tag_pose import project_points
from skills.perception.tags import BoxTagEstimate, BoxTagLocaliser, TagsNotFound
from tests.skills.perception.render_scene import (
    SimCamera,
    add_camera,
    base_spec,
    body_pose,
    compile_scene,
    rotation_angle_rad,
)

EXTENTS = (0.405, 0.42, 0.31)
SYSTEM_A_BOX = (0.20, 0.30, 0.20)
TABLE_Z = 0.75


def face_centre(extents: tuple[float, float, float] = EXTENTS) -> np.ndarray:
    """The +y face centre of a box resting on the table at the origin."""
    return np.array([0.0, extents[1] / 2, TABLE_Z + extents[2] / 2])


def eye_at(
    distance_m: float, azimuth_rad: float, elevation_rad: float, extents=EXTENTS
) -> np.ndarray:
    """A camera position ``distance_m`` from the +y face centre."""
    return face_centre(extents) + distance_m * np.array(
        [
            np.sin(azimuth_rad) * np.cos(elevation_rad),
            np.cos(azimuth_rad) * np.cos(elevation_rad),
            np.sin(elevation_rad),
        ]
    )


VIEWS = {
    "0.5m_frontal": (0.5, 0.1, 0.15),
    "0.75m_left": (0.75, -0.5, 0.3),
    "1.0m_right": (1.0, 0.6, 0.4),
    "1.0m_frontal": (1.0, 0.05, 0.1),
}


def localise(
    layout: BoxTagLayout,
    cameras: dict[str, np.ndarray],
    yaw_rad: float = 0.0,
    occluder: bool = False,
) -> tuple[dict[str, BoxTagEstimate | TagsNotFound], np.ndarray]:
    """Render the box from each camera (looking at its +y face) and localise it."""
    ext = layout.extents_m
    box_centre = np.array([0.0, 0.0, TABLE_Z + ext[2] / 2])
    spec = base_spec(TABLE_Z)
    quat = [np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)]
    add_tagged_box(spec, "box", layout, 2.0, pos=box_centre.tolist(), quat=quat)
    if occluder:
        spec.worldbody.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.12, 0.005, 0.12],
            pos=(face_centre(ext) + np.array([0.0, 0.15, 0.02])).tolist(),
            rgba=[0.2, 0.5, 0.2, 1.0],
        )
    for name, eye in cameras.items():
        add_camera(spec, name, eye, face_centre(ext))
    model, data = compile_scene(spec)
    loc = BoxTagLocaliser(layout)
    detector = TagDetector()
    pool = RendererPool(model)
    out: dict[str, BoxTagEstimate | TagsNotFound] = {}
    for k, name in enumerate(cameras):
        frame = SimCamera(model, data, name, rgb_noise=4.0, seed=k, pool=pool).capture(depth=False)
        out[name] = loc.localise(
            detector.detect(frame.rgb),
            frame.intrinsics.K,
            frame.intrinsics.dist,
            frame.T_world_camera,
            name,
        )
    pool.close()
    return out, body_pose(model, data, "box")


def test_decal_tag_corners_render_where_t_box_tag_puts_them() -> None:
    """add_tagged_box: every detected corner within 1 px of its projected model corner."""
    layout = default_box_layout(SYSTEM_A_BOX)
    spec = base_spec(TABLE_Z)
    centre = [0.0, 0.0, TABLE_Z + SYSTEM_A_BOX[2] / 2]
    add_tagged_box(spec, "box", layout, 1.0, pos=centre, quat=[0.995, 0.0, 0.0, 0.0998])
    add_camera(spec, "cam", eye_at(0.6, 0.3, 0.3, SYSTEM_A_BOX), face_centre(SYSTEM_A_BOX))
    model, data = compile_scene(spec)
    cam = SimCamera(model, data, "cam")
    frame = cam.capture(depth=False)
    cam.close()
    T_camera_box = np.linalg.inv(frame.T_world_camera) @ body_pose(model, data, "box")
    found = TagDetector().detect(frame.rgb)
    assert [d.tag_id for d in found] == layout.tag_ids("+y")
    for d in found:
        T_bt = layout.T_box_tag(d.tag_id)
        corners = tag_object_points(layout.tag(d.tag_id).size_m)
        uv = project_points(corners, T_camera_box @ T_bt, frame.intrinsics.K, frame.intrinsics.dist)
        assert np.abs(d.corners_px - uv).max() < 1.0, d.tag_id


@pytest.mark.parametrize("extents", [EXTENTS, SYSTEM_A_BOX])
def test_rendered_tags_give_the_box_within_5_mm_and_2_degrees_at_half_to_one_metre(
    extents: tuple[float, float, float],
) -> None:
    """Also checks the decals of add_tagged_box: tags render where T_box_tag puts them."""
    results, T_true = localise(
        default_box_layout(extents),
        {k: eye_at(*v, extents=extents) for k, v in VIEWS.items()},
        yaw_rad=0.15,
    )
    for name, est in results.items():
        assert isinstance(est, BoxTagEstimate), (name, est)
        pos_err = np.linalg.norm(est.T_world_box[:3, 3] - T_true[:3, 3])
        ang_err = rotation_angle_rad(est.T_world_box[:3, :3], T_true[:3, :3])
        assert pos_err <= 0.005, (name, pos_err)
        assert np.rad2deg(ang_err) <= 2.0, (name, np.rad2deg(ang_err))
        assert est.votes >= 3


def test_vote_recovers_the_box_when_the_small_target_tags_own_pose_flips() -> None:
    """A 3.5 cm target tag at 0.9 m: in some views its best IPPE solution is the mirrored one."""
    base = default_box_layout(EXTENTS)
    layout = BoxTagLayout(
        base.extents_m,
        tuple(
            TagPlacement(t.tag_id, t.face, t.center_on_face_m, 0.035, t.role)
            if t.role == "target"
            else t
            for t in base.tags
        ),
    )
    views = {
        f"v{k}": eye_at(0.9, az, el)
        for k, (az, el) in enumerate([(a, e) for a in (-0.2, 0.0, 0.2) for e in (0.3, 0.45)])
    }
    results, T_true = localise(layout, views)
    flipped = 0
    for name, est in results.items():
        assert isinstance(est, BoxTagEstimate), (name, est)
        assert np.linalg.norm(est.T_world_box[:3, 3] - T_true[:3, 3]) <= 0.005
        assert np.rad2deg(rotation_angle_rad(est.T_world_box[:3, :3], T_true[:3, :3])) <= 2.0
        if est.face_votes[0].target_flipped:
            flipped += 1
            T_target_true = T_true @ layout.T_box_tag(0)
            assert (
                rotation_angle_rad(est.T_world_target["+y"][:3, :3], T_target_true[:3, :3]) < 0.035
            )
    assert flipped >= 1


def test_occluded_tags_give_a_message_naming_the_camera_not_a_pose() -> None:
    results, _ = localise(
        default_box_layout(EXTENTS), {"wrist": eye_at(0.8, 0.1, 0.2)}, occluder=True
    )
    est = results["wrist"]
    assert isinstance(est, TagsNotFound)
    assert "'wrist'" in est.message and "[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]" in est.message


@pytest.mark.parametrize("yaw", [np.pi])
def test_box_turned_round_is_found_from_its_other_grasp_face(yaw: float) -> None:
    results, T_true = localise(default_box_layout(EXTENTS), {"c": eye_at(0.8, 0.2, 0.3)}, yaw)
    est = results["c"]
    assert isinstance(est, BoxTagEstimate)
    assert est.face_votes[0].face == "-y"
    assert np.linalg.norm(est.T_world_box[:3, 3] - T_true[:3, 3]) <= 0.005
