"""Robot files: the shipped ones validate; errors name the file and the key."""

from __future__ import annotations

import pytest

from ambidex.errors import ConfigError
from drivers.robot_file import ROBOTS_DIR, load_robot_file, parse_robot_file


@pytest.mark.parametrize("name", ["torso_dual_arm", "dual_panda", "arm_hand"])
def test_shipped_robot_files_validate(name: str) -> None:
    robot = load_robot_file(name)
    assert robot.name == name
    assert robot.substeps >= 1


def test_torso_robot_file_declares_the_15_dof_both_group() -> None:
    robot = load_robot_file("torso_dual_arm")
    assert len(robot.groups["both"].joints) == 15
    assert robot.groups["both"].joints[0] == "torso_joint_b1"
    assert robot.drive.dead_time_s == pytest.approx(0.12)
    assert robot.servo_rate_hz == 500.0


def _minimal() -> dict:
    return {
        "name": "r",
        "description": "torso_dual_arm",
        "servo_rate_hz": 500.0,
        "physics_dt_s": 0.001,
        "command_mode": "position",
        "drive": {"kind": "position", "stiffness": 100.0, "damping": 1.0},
        "groups": {"arm": {"joints": ["j1"]}},
    }


def test_missing_key_error_names_file_and_key() -> None:
    data = _minimal()
    del data["groups"]["arm"]["joints"]
    with pytest.raises(ConfigError, match=r"robots/x.yaml: groups.arm.joints: Field required"):
        parse_robot_file(data, "robots/x.yaml")


def test_unknown_frame_role_is_rejected_with_the_valid_roles() -> None:
    data = _minimal()
    data["groups"]["arm"]["frames"] = {"grip": "f"}
    with pytest.raises(ConfigError, match=r"groups.arm.frames.*roles are gripper, tip, camera, ft"):
        parse_robot_file(data, "x.yaml")


def test_physics_step_must_divide_the_servo_period() -> None:
    data = _minimal()
    data["physics_dt_s"] = 0.0015
    with pytest.raises(ConfigError, match=r"x.yaml: physics_dt_s"):
        parse_robot_file(data, "x.yaml")


def test_unknown_key_is_rejected() -> None:
    data = _minimal()
    data["servo_hz"] = 1
    with pytest.raises(ConfigError, match=r"x.yaml: servo_hz: Extra inputs are not permitted"):
        parse_robot_file(data, "x.yaml")


def test_unknown_robot_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match=r"known robots: .*torso_dual_arm"):
        load_robot_file("no_such_robot")
    assert (ROBOTS_DIR / "torso_dual_arm.yaml").is_file()
