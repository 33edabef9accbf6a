"""``servo_to_target`` places the palms from the measured box width, never from a guess.

On the real torso scene with a randomised box (seed 1: 0.3135 m between the grasp faces, not the
nominal 0.30 m), the leaf's defaults read the localiser's measured grasp poses; with one grasp
face occluded the width is unmeasured and the leaf refuses to close in, naming the face. A
misconfigured ``move_to_pose`` frame role is a setup error.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from ambidex.errors import BehaviourError
from behaviours.control.move_to_pose import MoveToPose, MoveToPoseParams
from behaviours.control.servo_to_target import ServoToTarget, ServoToTargetParams
from behaviours.perception.localise_box_tags import LocaliseBoxTags, LocaliseBoxTagsParams
from behaviours.registry import blackboard_keys
from drivers.scenes import build_world
from tests.behaviours.control.harness import Harness, torso_world


@pytest.fixture(autouse=True)
def clean_blackboard() -> Iterator[None]:
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def _localised(faults: dict | None = None) -> tuple[Harness, LocaliseBoxTags]:
    options: dict = {} if faults is None else {"faults": faults}
    world = build_world("torso_dual_arm", 1, options)
    world.advance(0.01)
    h = Harness(world)
    loc = LocaliseBoxTags("localise", LocaliseBoxTagsParams())
    h.setup(loc)
    assert h.run([loc], 0.05, until=lambda s: s[0] is not Status.RUNNING) == [Status.SUCCESS]
    return h, loc


def test_servo_defaults_to_the_measured_grasp_poses_and_targets_the_true_faces() -> None:
    h, _ = _localised()
    servo = ServoToTarget("servo", ServoToTargetParams(standoff_m=0.05))
    h.setup(servo)
    h.run([servo], 0.05)
    assert servo.status is Status.RUNNING, servo.feedback_message
    assert "measured grasp poses '/box/grasp_poses'" in servo.feedback_message
    assert servo._session is not None
    targets = servo._session.status().setpoints  # no squeeze: the set points are the targets
    palms = py_trees.blackboard.Blackboard.get("/box/grasp_poses")
    width_m = abs(float(palms["left"][1, 3] - palms["right"][1, 3]))
    assert width_m > 0.31  # seed 1's box is wider than the nominal 0.30 m
    gap_m = abs(float(targets[0][1, 3] - targets[1][1, 3]))
    assert gap_m == pytest.approx(width_m + 2 * 0.05, abs=0.002)
    servo.stop(Status.INVALID)
    h.world.close()


def test_servo_refuses_to_close_in_when_a_grasp_face_is_unseen_and_names_it() -> None:
    h, _ = _localised({"occluders": [{"object": "box", "face": "+y", "start_s": 0.0}]})
    assert py_trees.blackboard.Blackboard.get("/box/unseen_grasp_faces") == ("+y",)
    arm = h.world.robot.arms["both"]
    before = [arm.frame_pose(f)[:3, 3] for f in ("left_gripper", "right_gripper")]
    servo = ServoToTarget("servo", ServoToTargetParams(standoff_m=0.002, unmeasured_grace_s=0.2))
    h.setup(servo)
    statuses = h.run([servo], 2.0, until=lambda s: s[0] is not Status.RUNNING)
    assert statuses == [Status.FAILURE]
    assert "'+y'" in servo.feedback_message and "not measured" in servo.feedback_message
    assert 0.2 <= h.world.now_s() <= 0.4
    after = [arm.frame_pose(f)[:3, 3] for f in ("left_gripper", "right_gripper")]
    for p0, p1 in zip(before, after, strict=True):
        assert np.linalg.norm(p1 - p0) < 0.002  # no session opened: the arms did not move
    h.world.close()


def test_servo_waits_for_grasp_poses_and_uses_nominal_extents_only_when_told_to() -> None:
    world = torso_world()
    h = Harness(world)
    py_trees.blackboard.Blackboard.set("/box/pose", world.object_pose("box"))
    waiting = ServoToTarget("waiting", ServoToTargetParams(timeout_s=0.1))
    nominal = ServoToTarget("nominal", ServoToTargetParams(grasp_poses_key=""))
    h.setup(waiting, nominal)
    h.run([waiting], 0.05)
    assert waiting.status is Status.RUNNING
    assert "no grasp poses on '/box/grasp_poses'" in waiting.feedback_message
    assert h.run([waiting], 0.2, until=lambda s: s[0] is not Status.RUNNING) == [Status.FAILURE]
    h.run([nominal], 0.05)
    assert nominal.status is Status.RUNNING
    assert "nominal box_extents_m" in nominal.feedback_message
    nominal.stop(Status.INVALID)
    world.close()


def test_move_to_pose_with_an_unknown_frame_role_fails_at_setup_naming_the_roles() -> None:
    world = torso_world()
    h = Harness(world)
    leaf = MoveToPose("reach", MoveToPoseParams(frame_role="gripper"))
    with pytest.raises(BehaviourError, match=r"no 'gripper' frame.*gripper_left"):
        h.setup(leaf)
    world.close()


def test_servo_reads_the_localisers_keys_by_default_and_none_of_them_with_nominal_extents() -> None:
    reads, _ = blackboard_keys(ServoToTargetParams())
    _, writes = blackboard_keys(LocaliseBoxTagsParams())
    assert {"/box/grasp_poses", "/box/unseen_grasp_faces"} <= set(reads) <= set(writes)
    assert blackboard_keys(ServoToTargetParams(grasp_poses_key=""))[0] == ["/box/pose"]


def _read_only(T: np.ndarray) -> np.ndarray:
    T = np.array(T, dtype=float)
    T.setflags(write=False)
    return T


def test_servo_retargets_on_every_new_estimate_and_on_an_estimate_changed_in_place() -> None:
    world = torso_world()
    h = Harness(world)
    bb = py_trees.blackboard.Blackboard
    T_box = _read_only(world.object_pose("box"))
    y = T_box[:3, 1]

    def palms(width_m: float) -> dict[str, np.ndarray]:
        out = {}
        for arm, side in (("left", 1.0), ("right", -1.0)):
            T = T_box.copy()
            T[:3, 3] += side * 0.5 * width_m * y
            out[arm] = _read_only(T)
        return out

    bb.set("/box/pose", T_box)
    bb.set("/box/grasp_poses", palms(0.30))
    servo = ServoToTarget("servo", ServoToTargetParams(standoff_m=0.05, keep_in_view=None))
    h.setup(servo)

    def targets() -> np.ndarray:
        h.run([servo], 0.01)
        assert servo.status is Status.RUNNING, servo.feedback_message
        assert servo._session is not None
        return np.array([T[:3, 3] for T in servo._session.status().setpoints])

    before = targets()
    assert np.allclose(targets(), before, atol=1e-12)  # same estimate: same origins
    shifted = T_box.copy()
    shifted[0, 3] += 0.01
    bb.set("/box/pose", _read_only(shifted))  # a new estimate (the localiser's way)
    assert np.allclose(targets() - before, [[0.01, 0, 0]] * 2, atol=1e-9)
    bb.set("/box/grasp_poses", palms(0.34))  # a wider measured width
    wide = targets()
    assert np.linalg.norm(wide[0] - wide[1]) == pytest.approx(0.34 + 2 * 0.05, abs=1e-9)
    writable = np.array(shifted)
    bb.set("/box/pose", writable)
    assert np.allclose(targets(), wide, atol=1e-12)
    writable[0, 3] += 0.01  # changed in place: read again
    assert np.allclose(targets() - wide, [[0.01, 0, 0]] * 2, atol=1e-9)
    servo.stop(Status.INVALID)
    world.close()
