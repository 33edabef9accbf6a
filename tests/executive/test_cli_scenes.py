"""``ambidex scenes`` run in-process: the scene list, one scene's names, JSON, unknown names."""

from __future__ import annotations

import json

import pytest

from executive.cli import EXIT_CONFIG, EXIT_OK, main


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["scenes", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_scenes_without_names_prints_one_line_per_scene(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys)
    assert code == EXIT_OK
    lines = {line.split()[0]: line for line in out.splitlines()}
    assert {"torso_dual_arm", "dual_panda", "arm_hand"} <= set(lines)
    assert "System A:" in lines["torso_dual_arm"]
    assert "System B:" in lines["dual_panda"]


def test_torso_text_names_groups_cameras_objects_and_options(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = run(capsys, "torso_dual_arm")
    assert code == EXIT_OK
    assert "  both: 15 joints, position commands at 500 Hz" in out
    assert "  left_wrist: 640 x 480 px, 55 deg vertical, on frame left_wrist_camera" in out
    assert "  left_ft: frame left_ft" in out
    assert "  box: box 0.2 x 0.3 x 0.2 m" in out
    assert "gripper=left_gripper" in out
    option_keys = [line.split()[0] for line in out.split("scene options")[1].splitlines()[1:-1]]
    assert "faults" in option_keys
    assert "faults.noise.force_std_n" in option_keys
    assert "fault kinds (options faults.KIND): noise, dropouts, latency_s, slip" in out


def test_two_names_as_json_give_a_list_of_records(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "torso_dual_arm", "dual_panda", "--format", "json")
    assert code == EXIT_OK
    torso, panda = json.loads(out)
    both = next(a for a in torso["arms"] if a["name"] == "both")
    assert len(both["joints"]) == 15
    assert {a["mode"] for a in panda["arms"]} == {"torque"}
    assert [c["name"] for c in panda["cameras"]] == ["scene"]
    assert panda["objects"][0]["name"] == "box"
    assert "faults" in {o["key"] for o in panda["options"]}


def test_scene_list_as_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "--format", "json")
    assert code == EXIT_OK
    names = [row["name"] for row in json.loads(out)]
    assert names == sorted(names)
    assert "dual_panda" in names


def test_unknown_scene_exits_2_listing_the_known_ones(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "torso_dual_arm", "dual_pandas")
    assert code == EXIT_CONFIG
    assert out == ""
    assert "unknown scene 'dual_pandas'" in err
    assert "dual_panda" in err.split("known scenes:")[1]
    assert "torso_dual_arm" in err.split("known scenes:")[1]
