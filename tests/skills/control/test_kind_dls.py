"""The ``dls`` controller kind on the torso model, without a simulator (ideal position servo)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ambidex.errors import SkillError
from ambidex.servo import CommandMode, ServoInput, SessionContext
from ambidex.session import (
    FollowPlan,
    Freeze,
    HoldObject,
    Lifecycle,
    ReleaseObject,
    Resume,
    ServoStatus,
    SessionState,
    SetForce,
    SetGoals,
    SetJointGoal,
    SetTargets,
    SetViewTarget,
)
from skills.control.kinds import build_session
from skills.control.kinds.dls import DlsSession, DlsSessionParams
from skills.control.squeeze import SqueezeParams
from skills.kinematics.model import RobotModel

FRAMES = {
    "gripper_left": "left_gripper",
    "gripper_right": "right_gripper",
    "camera_left": "left_wrist_camera",
    "camera_right": "right_wrist_camera",
    "ft_left": "left_ft",
    "ft_right": "right_ft",
}
DT_S = 0.002


def _ctx(model: RobotModel, q: np.ndarray) -> SessionContext:
    names = tuple(model.joint_names)
    return SessionContext(
        arm="both",
        joint_names=names,
        frames=FRAMES,
        ft_sensors={"left_ft": "left_ft", "right_ft": "right_ft"},
        model=model,
        q_full=q.copy(),
        q_min=np.asarray(model.q_min),
        q_max=np.asarray(model.q_max),
        dq_max=np.full(len(names), 1.0),
        dt_s=DT_S,
        supported_modes=frozenset({CommandMode.POSITION}),
    )


class IdealServo:
    """Joints that follow the position command exactly; an optional spring between the palms
    gives both F/T sensors a compressive force along the line between them."""

    def __init__(self, model: RobotModel, q: np.ndarray, gap_m: float | None = None) -> None:
        self.model, self.q, self.t = model, q.copy(), 0.0
        self.gap_m = gap_m
        self.stiffness_n_m = 2000.0
        self.drop: set[str] = set()

    def wrenches(self) -> dict[str, np.ndarray]:
        if self.gap_m is None:
            return {}
        p_l = self.model.frame_pose(self.q, "left_ft")[:3, 3]
        p_r = self.model.frame_pose(self.q, "right_ft")[:3, 3]
        d = p_r - p_l
        dist = float(np.linalg.norm(d))
        f = max(0.0, self.stiffness_n_m * (self.gap_m - dist))
        n = d / dist
        out = {"left_ft": np.r_[-f * n, 0, 0, 0], "right_ft": np.r_[f * n, 0, 0, 0]}
        return {k: v for k, v in out.items() if k not in self.drop}

    def run(self, session: DlsSession, steps: int) -> ServoStatus:
        names = tuple(self.model.joint_names)
        z = np.zeros_like(self.q)
        for _ in range(steps):
            inp = ServoInput(self.t, DT_S, names, self.q.copy(), z, z, z, self.wrenches())
            self.q = session.step(inp)
            self.t += DT_S
        return session.snapshot("s1", "both", SessionState.RUNNING, Lifecycle.ACTIVE)


def _session(model: RobotModel, q: np.ndarray, **params: object) -> DlsSession:
    s = build_session(_ctx(model, q), "dls", DlsSessionParams.model_validate(params))
    assert isinstance(s, DlsSession)
    return s


def test_a_new_session_holds_the_grippers_where_they_are(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    session = _session(torso_model, torso_home)
    st = IdealServo(torso_model, torso_home).run(session, 50)
    assert st.kind == "dls" and st.stepped
    assert max(st.position_error_m) < 1e-9 and max(st.orientation_error_rad) < 1e-6
    assert st.squeeze_force_n is None and st.forces_n == {} and st.held_object_pose is None
    assert len(st.frame_poses) == 2 and not st.frame_poses[0].flags.writeable


def test_set_targets_drives_both_grippers_and_the_snapshot_reports_the_error(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    session = _session(torso_model, torso_home)
    servo = IdealServo(torso_model, torso_home)
    targets = [torso_model.frame_pose(torso_home, f) for f in ("left_gripper", "right_gripper")]
    for T in targets:
        T[2, 3] += 0.03
    session.apply(SetTargets(tuple(targets)))
    first = servo.run(session, 1)
    assert first.position_error_m[0] == pytest.approx(0.03, abs=1e-6)
    st = servo.run(session, 1500)  # 3 s at K = 2 / s
    assert max(st.position_error_m) < 0.001
    np.testing.assert_allclose(st.setpoints[0], targets[0])
    assert not st.finished  # no smoother, no plan


def test_the_squeeze_regulates_the_force_and_freeze_stops_its_integrator(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    p_l = torso_model.frame_pose(torso_home, "left_ft")[:3, 3]
    p_r = torso_model.frame_pose(torso_home, "right_ft")[:3, 3]
    gap = float(np.linalg.norm(p_r - p_l)) - 0.001  # touching, 2 N
    session = _session(torso_model, torso_home, squeeze={"force_n": 10.0, "gain_m_per_n_s": 1e-4})
    servo = IdealServo(torso_model, torso_home, gap)
    st = servo.run(session, 8000)
    assert st.squeeze_force_n == pytest.approx(10.0, abs=0.5)
    assert st.detail["squeeze_force_target_n"] == 10.0
    assert set(st.forces_n) == {"left_ft", "right_ft"}
    assert st.forces_n["left_ft"] == pytest.approx(st.squeeze_force_n, abs=1e-6)
    session.apply(SetForce(20.0))
    session.apply(Freeze())
    frozen = servo.run(session, 500)
    assert frozen.detail["squeeze_frozen"] == 1.0
    assert frozen.squeeze_offset_m == pytest.approx(st.squeeze_offset_m, abs=1e-12)
    session.apply(Resume())
    assert servo.run(session, 8000).squeeze_force_n == pytest.approx(20.0, abs=0.5)
    session.apply(SetForce(0.0, enabled=False))  # stop squeezing: offset back to zero
    assert servo.run(session, 1).squeeze_offset_m == 0.0


def test_the_snapshots_force_magnitudes_are_numpys_norm_of_the_force_to_the_bit(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    """``forces_n`` is summed on floats; it must equal ``sqrt(w[:3] @ w[:3])`` (numpy's dot, as
    the recordings were written) bit for bit, over forces of every scale."""
    session = _session(torso_model, torso_home, squeeze={})
    names = tuple(torso_model.joint_names)
    z = np.zeros_like(torso_home)
    rng = np.random.default_rng(5)
    for _ in range(400):
        wrenches = {
            n: rng.normal(size=6) * 10.0 ** rng.uniform(-4, 4) for n in ("left_ft", "right_ft")
        }
        session.step(ServoInput(0.0, DT_S, names, torso_home.copy(), z, z, z, wrenches))
        for st in (
            session.monitor_snapshot("s1", "both"),
            session.snapshot("s1", "both", SessionState.RUNNING, Lifecycle.ACTIVE),
        ):
            for n, w in wrenches.items():
                assert st.forces_n[n] == math.sqrt(float(w[:3] @ w[:3]))


def test_a_missing_sensor_makes_the_squeeze_force_unobservable_and_names_the_sensor(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    session = _session(torso_model, torso_home, squeeze={})
    servo = IdealServo(torso_model, torso_home, 0.1)
    servo.drop = {"right_ft"}
    st = servo.run(session, 5)
    assert st.squeeze_force_n is None
    assert st.missing_sensors == ("right_ft",)
    assert st.forces_n["right_ft"] is None and st.forces_n["left_ft"] is not None


def test_a_held_object_follows_its_smoothed_goal_and_the_snapshot_reports_its_pose(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    session = _session(torso_model, torso_home, dls={"position_gain_per_s": 8.0})
    servo = IdealServo(torso_model, torso_home)
    servo.run(session, 1)
    T_l, T_r = (torso_model.frame_pose(torso_home, f) for f in ("left_gripper", "right_gripper"))
    T_box = np.eye(4)
    T_box[:3, 3] = 0.5 * (T_l[:3, 3] + T_r[:3, 3])
    session.apply(HoldObject(T_box))
    goal = T_box.copy()
    goal[2, 3] += 0.05
    session.apply(SetGoals((goal,), linear=(0.1, 0.3, 3.0)))
    mid = servo.run(session, 100)
    assert not mid.finished
    assert mid.object_target is not None and T_box[2, 3] < mid.object_target[2, 3] < goal[2, 3]
    st = servo.run(session, 2000)
    assert st.finished
    assert st.held_object_pose is not None
    assert np.linalg.norm(st.held_object_pose[:3, 3] - goal[:3, 3]) < 0.001
    session.apply(Freeze())  # the smoother stops; the object target is where the box is
    after = servo.run(session, 10)
    assert not after.finished and after.object_target is not None
    np.testing.assert_allclose(after.object_target[:3, 3], st.held_object_pose[:3, 3], atol=1e-3)
    session.apply(ReleaseObject())
    assert servo.run(session, 1).held_object_pose is None


def test_a_sampled_plan_is_followed_to_its_end(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    session = _session(torso_model, torso_home)
    servo = IdealServo(torso_model, torso_home)
    starts = [torso_model.frame_pose(torso_home, f) for f in ("left_gripper", "right_gripper")]
    ends = [T.copy() for T in starts]
    ends[0][0, 3] += 0.02
    stamps = np.linspace(0.0, 1.0, 11)
    poses = np.array(
        [[(1 - s) * a + s * b for a, b in zip(starts, ends, strict=True)] for s in stamps]
    )
    session.apply(FollowPlan(stamps, poses))
    assert not servo.run(session, 250).finished
    st = servo.run(session, 1000)
    assert st.finished and max(st.position_error_m) < 0.001


def test_keep_in_view_takes_a_view_target_and_foreign_commands_are_refused(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    session = _session(torso_model, torso_home, keep_in_view={"gamma": 1.0})
    session.apply(SetViewTarget(np.array([0.6, 0.0, 1.0])))
    with pytest.raises(SkillError, match="3-vector"):
        session.apply(SetViewTarget(np.array([0.6, math.nan, 1.0])))
    with pytest.raises(SkillError, match="dls: does not take SetJointGoal"):
        session.apply(SetJointGoal(torso_home))
    with pytest.raises(SkillError, match="needs a squeeze"):
        session.apply(SetForce(5.0))
    with pytest.raises(SkillError, match="need 2 goals"):
        session.apply(SetGoals((np.eye(4),)))


def test_the_kind_validates_a_mapping_of_nested_skill_parameters(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    ctx = _ctx(torso_model, torso_home)
    s = build_session(ctx, "dls", {"squeeze": {"force_n": 12.0}})
    assert isinstance(s, DlsSession) and s.controller.squeeze is not None
    assert s.controller.squeeze.params == SqueezeParams(force_n=12.0)
    with pytest.raises(SkillError, match="force_n"):
        build_session(ctx, "dls", {"squeeze": {"force_n": -1.0}})
    one_arm = SessionContext(
        **{**ctx.__dict__, "frames": {"gripper": "left_gripper", "ft": "left_ft"}}
    )
    with pytest.raises(SkillError, match="two grippers and two F/T sensors"):
        build_session(one_arm, "dls", {"squeeze": {}})
