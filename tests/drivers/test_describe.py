"""``drivers.describe``: the scene records carry the real drivers' names, sizes and options."""

from __future__ import annotations

import pytest

from ambidex.errors import ConfigError
from drivers.describe import SceneInfo, describe_scene, scene_summaries
from drivers.mujoco.faults import FaultOptions
from drivers.mujoco.scenes import SceneOptions
from drivers.scenes import build_world, scene_names


@pytest.fixture(scope="module")
def torso() -> SceneInfo:
    return describe_scene("torso_dual_arm")


@pytest.fixture(scope="module")
def panda() -> SceneInfo:
    return describe_scene("dual_panda")


def test_summaries_name_every_registered_scene_with_its_docstring_line() -> None:
    summaries = scene_summaries()
    assert list(summaries) == scene_names()
    assert summaries["torso_dual_arm"].startswith("System A:")
    assert all("\n" not in s for s in summaries.values())


def test_torso_groups_match_the_built_robot(torso: SceneInfo) -> None:
    arms = {a.name: a for a in torso.arms}
    assert set(arms) == {"torso", "left", "right", "both"}
    with build_world("torso_dual_arm", 0) as world:
        for name, arm in world.robot.arms.items():
            assert arms[name].joints == tuple(arm.joint_names)
            assert arms[name].servo_rate_hz == arm.servo_rate_hz
    assert len(arms["both"].joints) == 15
    assert arms["both"].joints[0] == "torso_joint_b1"
    assert arms["left"].mode == "position"
    assert arms["left"].servo_rate_hz == 500.0
    assert arms["left"].frames == {
        "gripper": "left_gripper",
        "camera": "left_wrist_camera",
        "ft": "left_ft",
    }


def test_torso_cameras_sensors_grippers_and_nominal_box(torso: SceneInfo) -> None:
    cams = {c.name: c for c in torso.cameras}
    assert (cams["left_wrist"].width_px, cams["left_wrist"].height_px) == (640, 480)
    assert cams["left_wrist"].frame == "left_wrist_camera"
    assert [s.name for s in torso.ft_sensors] == ["left_ft", "right_ft"]
    assert {(g.name, g.kind) for g in torso.grippers} == {("left", "rigid"), ("right", "rigid")}
    (box,) = torso.objects
    assert (box.name, box.shape) == ("box", "box")
    assert box.size_m == pytest.approx((0.20, 0.30, 0.20))


def test_panda_is_torque_commanded_with_a_fixed_scene_camera(panda: SceneInfo) -> None:
    arms = {a.name: a for a in panda.arms}
    assert len(arms["both"].joints) == 14
    assert {a.mode for a in panda.arms} == {"torque"}
    assert arms["left"].servo_rate_hz == 1000.0
    (cam,) = panda.cameras
    assert (cam.name, cam.frame) == ("scene", None)
    assert panda.ft_sensors == ()
    assert panda.objects[0].size_m == pytest.approx((0.405, 0.42, 0.31))


def test_options_follow_the_option_models_with_units(torso: SceneInfo) -> None:
    keys = {o.key: o for o in torso.options}
    assert set(SceneOptions.model_fields) <= set(keys)
    assert keys["faults"].default == {}
    assert keys["dead_time_s"].unit == "s"
    assert keys["faults.noise.force_std_n"].unit == "N"
    assert keys["faults.latency_s"].default == 0.0
    assert keys["faults.dropouts[].sensor"].required
    assert keys["faults.slip.friction_scale"].default == 0.1
    assert keys["hanging_mass_arm"].default == "left"
    assert torso.fault_kinds == tuple(FaultOptions.model_fields)
    assert "stuck_joints" in torso.fault_kinds


def test_unknown_scene_raises_a_config_error_listing_the_known_ones() -> None:
    with pytest.raises(ConfigError, match=r"known scenes: .*torso_dual_arm"):
        describe_scene("torso_dual")
