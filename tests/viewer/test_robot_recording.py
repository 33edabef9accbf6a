"""robot.json / robot.jsonl: joints as measured, links by pinocchio, true objects, MuJoCo qpos.

One in-process run of ``panda_move_to_pose`` on ``dual_panda`` (1 s of sim time, the left arm
moving) is recorded; a tick hook takes the world's own view of each tick (the arms' states,
``world.frame_pose``, MuJoCo's body poses, the ground truth, qpos) to compare the recording with.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import socket
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ambidex.errors import DriverError
from drivers.mujoco.world import MujocoWorld
from drivers.scenes import build_world
from executive import foxglove_cli
from executive.cli import main as ambidex
from executive.loader import load_tree
from executive.recorder import Recorder
from executive.robot_recording import TRUTH_HEARTBEAT_S, RobotRecording, read_robot_lines
from executive.robot_state import RobotSampler
from executive.runner import Runner, RunOptions

# files written and read back, no wall-clock assertion: runs on the xdist workers
pytestmark = pytest.mark.untimed

REPO = Path(__file__).resolve().parents[2]
TREE = REPO / "trees" / "examples" / "panda_move_to_pose.yaml"
RATE_HZ = 50.0
RUN_S = 1.0


@dataclass
class Seen:
    """The world's own view of every tick (after the tick, when the recording samples)."""

    t: list[float] = field(default_factory=list)
    q: list[dict[str, np.ndarray]] = field(default_factory=list)
    links_pin: list[dict[str, np.ndarray]] = field(default_factory=list)
    links_mj: list[dict[str, np.ndarray]] = field(default_factory=list)
    box: list[np.ndarray] = field(default_factory=list)
    qpos: list[np.ndarray] = field(default_factory=list)


@dataclass
class Recorded:
    run_dir: Path
    header: dict[str, Any]
    lines: list[dict[str, Any]]
    seen: Seen
    urdf: str


LINKS = ("left_panda_link3", "left_panda_link7", "right_panda_link5")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    run_dir = tmp_path_factory.mktemp("robot") / "run"
    seen = Seen()
    options = RunOptions(max_time_s=RUN_S, seed=1, robot_rate_hz=RATE_HZ)
    with build_world("dual_panda", 1, {}) as world, Recorder(run_dir) as recorder:
        assert isinstance(world, MujocoWorld)
        runner = Runner(load_tree(TREE), world, (), options, recorder)

        def look(r: Runner) -> None:
            seen.t.append(r.now_s)
            seen.q.append({a: arm.state().q.copy() for a, arm in world.robot.arms.items()})
            seen.links_pin.append({n: world.frame_pose(n) for n in LINKS})
            mj = {}
            for n in LINKS:
                bid = world.model.body(n).id
                mj[n] = np.concatenate([world.data.xpos[bid], world.data.xquat[bid]])
            seen.links_mj.append(mj)
            seen.box.append(world.object_pose("box"))
            seen.qpos.append(world.data.qpos.copy())

        runner.tick_hooks.append(look)
        with contextlib.ExitStack() as stack:  # run.mcap and camera images too
            flags = argparse.Namespace(mcap=True, foxglove=False, image_rate=2.0)
            foxglove_cli.attach(flags, runner, recorder, stack)
            runner.run()
        urdf = world.description.urdf
    header = json.loads((run_dir / "robot.json").read_text(encoding="utf-8"))
    return Recorded(run_dir, header, list(read_robot_lines(run_dir)), seen, urdf)


def _at(seen: Seen, t: float) -> int:
    k = int(np.argmin(np.abs(np.array(seen.t) - t)))
    assert abs(seen.t[k] - t) < 1e-9, f"no tick at t = {t}"
    return k


def _same_rotation(q_wxyz: np.ndarray, other_wxyz: np.ndarray, atol: float) -> bool:
    return bool(min(np.abs(q_wxyz - other_wxyz).max(), np.abs(q_wxyz + other_wxyz).max()) < atol)


def _quat_wxyz(T: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    q = pin.Quaternion(T[:3, :3])
    return np.array([q.w, q.x, q.y, q.z])


def test_the_header_names_every_arm_its_joints_the_urdf_links_and_objects(
    recorded: Recorded,
) -> None:
    h = recorded.header
    assert h["version"] == 1 and h["rate_hz"] == RATE_HZ
    assert set(h["arms"]) == {"left", "right", "both"}
    assert h["arms"]["left"]["joints"] == [f"left_panda_joint{i}" for i in range(1, 8)]
    assert h["arms"]["right"]["base_pose"][:3] == pytest.approx([0.0, -0.65, 0.333])
    assert h["arms"]["left"]["urdf"] == "robot.urdf"
    assert (recorded.run_dir / "robot.urdf").read_text(encoding="utf-8") == recorded.urdf
    assert "left/left_panda_link7" in h["links"] and "right/right_panda_link1" in h["links"]
    assert h["link_parents"]["left/left_panda_link2"] == "left/left_panda_link1"
    box = h["objects"]["box"]  # 0.405 x 0.42 x 0.31 m +- 0.01 (drivers/mujoco/scenes.py)
    assert box["shape"] == "box"
    assert box["size"] == pytest.approx([0.405, 0.42, 0.31], abs=0.011)
    assert len(h["mujoco"]["qpos_names"]) == len(recorded.lines[0]["qpos"])
    assert "box_free[qw]" in h["mujoco"]["qpos_names"]  # the box's free joint


def test_robot_jsonl_samples_every_second_tick_at_50_hz_from_the_first(recorded: Recorded) -> None:
    t = [line["t"] for line in recorded.lines]
    assert t == pytest.approx(list(np.arange(0.0, RUN_S + 1e-9, 1.0 / RATE_HZ)))


def test_joint_positions_are_the_arms_measurements(recorded: Recorded) -> None:
    moved = 0.0
    for line in recorded.lines:
        k = _at(recorded.seen, line["t"])
        for arm, q in recorded.seen.q[k].items():
            np.testing.assert_allclose(line["q"][arm], q, atol=1e-5)
        moved = max(
            moved, float(np.abs(np.array(line["q"]["left"]) - recorded.lines[0]["q"]["left"]).max())
        )
    assert moved > 0.05, "the left arm should have moved (else this test shows nothing)"


def test_link_poses_are_the_kinematics_of_the_measured_joints_and_match_mujoco(
    recorded: Recorded,
) -> None:
    travelled = 0.0
    for line in recorded.lines:
        k = _at(recorded.seen, line["t"])
        for arm_link, name in (("left", LINKS[0]), ("left", LINKS[1]), ("right", LINKS[2])):
            pose = np.array(line["links"][f"{arm_link}/{name}"])
            T = recorded.seen.links_pin[k][name]
            np.testing.assert_allclose(pose[:3], T[:3, 3], atol=2e-5)
            assert _same_rotation(pose[3:], _quat_wxyz(T), 2e-5)
            mj = recorded.seen.links_mj[k][name]  # the simulator's own body pose
            np.testing.assert_allclose(pose[:3], mj[:3], atol=1e-3)
            assert _same_rotation(pose[3:], mj[3:], 2e-3)
        first = np.array(recorded.lines[0]["links"][f"left/{LINKS[1]}"][:3])
        travelled = max(
            travelled,
            float(np.linalg.norm(np.array(line["links"][f"left/{LINKS[1]}"][:3]) - first)),
        )
    assert travelled > 0.02, "the left hand should have moved by more than 2 cm"


def test_objects_are_the_ground_truth_also_as_truth_signals(recorded: Recorded) -> None:
    for line in recorded.lines:
        k = _at(recorded.seen, line["t"])
        T = recorded.seen.box[k]
        pose = np.array(line["objects"]["box"])
        np.testing.assert_allclose(pose[:3], T[:3, 3], atol=1e-5)
        assert _same_rotation(pose[3:], _quat_wxyz(T), 2e-5)
    signals = [
        json.loads(s)
        for s in (recorded.run_dir / "signals.jsonl").read_text(encoding="utf-8").splitlines()
    ]
    by_axis = {
        a: [(s["t"], s["value"]) for s in signals if s["name"] == f"truth/box/{a}"] for a in "xyz"
    }
    z = by_axis["z"]
    assert z[0][0] == 0.0 and len(z) == len(by_axis["x"]) == len(by_axis["y"])
    gaps = np.diff([t for t, _ in z] + [RUN_S])
    assert gaps.max() <= TRUTH_HEARTBEAT_S + 1e-9  # >= 10 Hz while the box rests
    for t, value in z:
        k = _at(recorded.seen, t)
        assert value == pytest.approx(recorded.seen.box[k][2, 3], abs=1e-9)


def test_qpos_is_the_mujoco_state_vector(recorded: Recorded) -> None:
    for line in recorded.lines:
        k = _at(recorded.seen, line["t"])
        np.testing.assert_allclose(line["qpos"], recorded.seen.qpos[k], atol=1e-5)


def test_every_line_is_flushed_as_written_and_the_files_are_the_recording_s(
    recorded: Recorded,
) -> None:
    run_json = json.loads((recorded.run_dir / "run.json").read_text(encoding="utf-8"))
    assert {"robot.json", "robot.jsonl", "robot.urdf"} <= set(run_json["recording_files"])
    assert run_json["robot_rate_hz"] == RATE_HZ
    assert (recorded.run_dir / "robot.jsonl").read_text(encoding="utf-8").endswith("}\n")


def test_recording_the_robot_mcap_and_images_changes_nothing_in_the_run(
    recorded: Recorded, tmp_path: Path
) -> None:
    options = RunOptions(max_time_s=RUN_S, seed=1, robot_rate_hz=None)
    with build_world("dual_panda", 1, {}) as world, Recorder(tmp_path / "bare") as recorder:
        Runner(load_tree(TREE), world, (), options, recorder).run()
    assert not (tmp_path / "bare" / "robot.jsonl").exists()
    for name in ("ticks.jsonl", "events.jsonl", "blackboard.jsonl"):
        bare = (tmp_path / "bare" / name).read_text(encoding="utf-8")
        assert (recorded.run_dir / name).read_text(encoding="utf-8") == bare, name
    signals = (recorded.run_dir / "signals.jsonl").read_text(encoding="utf-8").splitlines()
    others = [line for line in signals if '"name":"truth/' not in line]
    assert others == (tmp_path / "bare" / "signals.jsonl").read_text(encoding="utf-8").splitlines()
    assert (recorded.run_dir / "run.mcap").stat().st_size > 10_000  # written beside, with images


def test_a_rate_above_the_tick_rate_samples_every_tick_and_a_bad_rate_is_refused(
    tmp_path: Path,
) -> None:
    with build_world("dual_panda", 1, {}) as world:
        recording = RobotRecording(world, tmp_path, rate_hz=500.0)
        recording.start()
        sampled = [recording.tick(k, k * 0.01) is not None for k in range(5)]
        recording.close()
        assert sampled == [True] * 5
        with pytest.raises(Exception, match="--robot-rate"):
            RobotRecording(world, tmp_path, rate_hz=0.0)
    code = ambidex(["run", str(TREE), "--robot-rate", "0", "--record", str(tmp_path / "r")])
    assert code == 2 and not (tmp_path / "r").exists()


def test_a_run_without_a_world_writes_no_robot_files(tmp_path: Path) -> None:
    tree = load_tree(REPO / "trees" / "examples" / "hello.yaml", ["wait_s=0.05"])
    with Recorder(tmp_path / "run") as recorder:
        Runner(tree, None, (), RunOptions(max_time_s=1.0), recorder).run()
    assert (tmp_path / "run" / "run.json").is_file()
    assert not (tmp_path / "run" / "robot.json").exists()


class _NoTruth:
    """A world whose ground truth raises "not available" (a real robot's), else the MuJoCo one."""

    def __init__(self, world: MujocoWorld) -> None:
        self._world = world

    @property
    def ground_truth(self) -> None:
        raise DriverError("ground truth is not available on a real robot")

    def __getattr__(self, name: str) -> Any:
        return getattr(self._world, name)


def test_a_world_without_ground_truth_records_arms_and_links_only(tmp_path: Path) -> None:
    from executive.metrics import RunMetrics

    with build_world("dual_panda", 1, {}) as world:
        assert isinstance(world, MujocoWorld)
        metrics = RunMetrics()
        recording = RobotRecording(_NoTruth(world), tmp_path, 50.0, metrics)  # type: ignore[arg-type]
        recording.start()
        for k in range(4):
            recording.tick(k, k * 0.01)
        recording.close()
    lines = read_robot_lines(tmp_path)
    assert len(lines) == 2 and all(line["objects"] == {} for line in lines)
    assert len(lines[0]["links"]) == len(recording.header["links"]) > 10
    assert json.loads((tmp_path / "robot.json").read_text())["objects"] == {}
    assert metrics.samples() == []  # no truth/... signals


def test_lines_are_written_as_json_dumps_writes_the_record_also_when_it_falls_back(
    tmp_path: Path,
) -> None:
    """The compiled line writer (``executive/rounded_json.py``) gives the bytes of
    ``dumps(_line(sample))``: on a real sample, with values below 1e-4 and negative zeros, and
    (through the fallback) with a NaN or a value too large for it."""
    import dataclasses

    from executive.recorder import dumps

    with build_world("dual_panda", 1, {}) as world:
        recording = RobotRecording(world, tmp_path, 50.0)
        world.advance(0.05)
        sample = recording.sampler.sample(0.05)
        qpos = sample.qpos
        assert qpos is not None
        small = qpos.copy()
        small[:4] = (3e-5, -7e-5, -0.0, 1e-7)
        nan, huge = qpos.copy(), qpos.copy()
        nan[2], huge[3] = np.nan, 3e9
        for q in (qpos, small, nan, huge):
            s = dataclasses.replace(sample, qpos=q)
            assert recording._text(s) == dumps(recording._line(s))
        assert '"nonfinite":["qpos[2]"]' in recording._text(dataclasses.replace(sample, qpos=nan))
        recording.close()


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def test_the_sampler_reads_a_zenoh_remote_world_through_the_same_interfaces() -> None:
    import zenoh

    from drivers.zenoh.liveliness import apply_lease
    from drivers.zenoh.remote_world import connect_world
    from drivers.zenoh.world_server import WorldServer

    endpoint = _free_endpoint()
    listen = zenoh.Config()
    listen.insert_json5("listen/endpoints", json.dumps([endpoint]))
    listen.insert_json5("scouting/multicast/enabled", "false")
    with (
        build_world("dual_panda", 1, {}) as local,
        zenoh.open(apply_lease(listen)) as session,
        WorldServer(local, "v3robot", session, scene="dual_panda", seed=1),
    ):
        remote = connect_world("v3robot", [endpoint], timeout_s=10.0)
        try:
            remote.robot.arms["left"].command_position(
                remote.robot.arms["left"].home + np.array([0.3, 0, 0, 0, 0, 0, 0])
            )
            for _ in range(20):
                remote.keepalive()
                remote.advance(0.01)
            sample = RobotSampler(remote).sample(remote.now_s())
            sampler_local = RobotSampler(local)
            expected = sampler_local.sample(local.now_s())
        finally:
            remote.close()
    assert sample.qpos is None  # not a MuJoCo world here
    if sample.objects.size:  # a world that serves its ground truth
        np.testing.assert_allclose(sample.objects, expected.objects, atol=1e-9)
    np.testing.assert_allclose(sample.q["left"], expected.q["left"], atol=1e-9)
    assert abs(sample.q["left"][0] - local.robot.arms["left"].home[0]) > 0.05
    np.testing.assert_allclose(sample.links, expected.links, atol=1e-9)
