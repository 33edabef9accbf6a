"""The render process: images identical to the in-thread path, stopped with the world, and a
dead or hung child surfaces as a DriverError (a failing perception leaf), never a hang."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from ambidex.errors import DriverError
from behaviours.context import LeafContext
from behaviours.perception.estimate_box_cloud import EstimateBoxCloud, EstimateBoxCloudParams
from drivers.mujoco.camera import RendererPool
from drivers.mujoco.render_process import RenderProcess
from drivers.mujoco.world import MujocoWorld
from drivers.scenes import build_world
from executive.bus import EventBus
from executive.jobs import JobService
from executive.metrics import RunMetrics


def _alive(pid: int) -> bool:
    """Whether a process with ``pid`` exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _world(scene: str = "torso_dual_arm", **options: Any) -> MujocoWorld:
    """A world drawing in its render process unless ``render="thread"`` is given."""
    world = build_world(scene, seed=1, options={"render": "process", **options})
    assert isinstance(world, MujocoWorld)
    return world


@pytest.fixture(autouse=True)
def clean_blackboard() -> Iterator[None]:
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


@pytest.mark.parametrize("scene", ["torso_dual_arm", "dual_panda", "arm_hand"])
def test_the_render_process_draws_bit_identical_images_to_the_thread(scene: str) -> None:
    noisy = {"faults": {"noise": {"depth_std_m": 0.002}}}
    with _world(scene, **noisy) as w:
        w.advance(0.05)
        thread_pool = RendererPool(w.model, mode="thread")
        try:
            assert w.renderers.mode == "process"
            for name, cam in w.robot.cameras.items():
                snap = cam.snapshot(depth=True)
                frame = snap.render()
                spec = cam.intrinsics
                rgb_t, z_t = thread_pool.draw(
                    w.model.camera(name).id,
                    spec.width_px,
                    spec.height_px,
                    True,
                    snap.qpos,
                    snap.mocap_pos,
                    snap.mocap_quat,
                    snap.geom_rgba,
                )
                rgb_p, z_p = w.renderers.draw(
                    w.model.camera(name).id,
                    spec.width_px,
                    spec.height_px,
                    True,
                    snap.qpos,
                    snap.mocap_pos,
                    snap.mocap_quat,
                    snap.geom_rgba,
                )
                assert np.array_equal(rgb_p, rgb_t), name
                assert z_p is not None and z_t is not None
                assert np.array_equal(z_p, z_t), name
                assert frame.depth_m is not None
                assert np.mean(frame.depth_m > 0) > 0.2, name  # a real scene, not a blank
                assert frame.rgb.std() > 5.0, name
        finally:
            thread_pool.close()


def test_a_thread_world_and_a_process_world_give_the_same_frames() -> None:
    with _world(render="thread") as a, _world() as b:
        for name in a.robot.cameras:
            fa = a.robot.cameras[name].capture(depth=True)
            fb = b.robot.cameras[name].capture(depth=True)
            assert np.array_equal(fa.rgb, fb.rgb)
            assert fa.depth_m is not None and fb.depth_m is not None
            assert np.array_equal(fa.depth_m, fb.depth_m)
        assert a.renderers.process is None


def test_the_process_starts_on_the_first_capture_and_stops_with_the_world() -> None:
    w = _world()
    process = w.renderers.process
    assert process is not None and process.pid is None  # lazily: nothing before a capture
    w.robot.cameras["left_wrist"].capture(depth=False)
    pid = process.pid
    assert pid is not None and _alive(pid)
    w.close()
    assert not _alive(pid)
    assert process.pid is None
    with pytest.raises(DriverError, match="after the world was closed"):
        w.robot.cameras["left_wrist"].capture()


def test_warming_the_cameras_starts_the_process_and_leaves_the_images_unchanged() -> None:
    """``warm_cameras`` (a served real-time world, before serving) builds the child and its
    renderers; it draws nothing from the cameras' noise, so every later frame is the one an
    unwarmed world gives (arm_hand's wrist camera has a depth error model)."""
    noisy = {"faults": {"noise": {"depth_std_m": 0.002}}}
    with _world("arm_hand", **noisy) as warmed, _world("arm_hand", **noisy) as cold:
        process = warmed.renderers.process
        assert process is not None and process.pid is None
        warmed.warm_cameras()
        assert process.pid is not None and _alive(process.pid)
        for _ in range(2):
            for name in warmed.robot.cameras:
                a = warmed.robot.cameras[name].capture(depth=True)
                b = cold.robot.cameras[name].capture(depth=True)
                assert np.array_equal(a.rgb, b.rgb)
                assert a.depth_m is not None and b.depth_m is not None
                assert np.array_equal(a.depth_m, b.depth_m)
            warmed.advance(0.02)
            cold.advance(0.02)


def test_no_render_process_outlives_a_world_left_by_an_exception() -> None:
    pid = None
    with pytest.raises(RuntimeError, match="boom"), _world() as w:
        w.robot.cameras["right_wrist"].capture()
        assert w.renderers.process is not None
        pid = w.renderers.process.pid
        raise RuntimeError("boom")
    assert pid is not None and not _alive(pid)


def test_a_killed_render_process_is_a_driver_error_naming_it_not_a_hang() -> None:
    with _world() as w:
        cam = w.robot.cameras["left_wrist"]
        cam.capture()
        assert w.renderers.process is not None and w.renderers.process.pid is not None
        os.kill(w.renderers.process.pid, signal.SIGKILL)
        t0 = time.monotonic()
        with pytest.raises(DriverError, match="render process died"):
            cam.capture()
        assert time.monotonic() - t0 < 5.0
        with pytest.raises(DriverError, match="unavailable"):  # later captures fail at once
            cam.capture()


def test_a_hung_render_process_times_out_with_a_driver_error() -> None:
    with _world() as w:
        process = RenderProcess(w.model, timeout_s=0.5)
        try:
            snap = w.robot.cameras["left_wrist"].snapshot()
            args = (0, 64, 48, True, snap.qpos, snap.mocap_pos, snap.mocap_quat, snap.geom_rgba)
            process.render(*args)
            assert process.pid is not None
            pid = process.pid
            os.kill(pid, signal.SIGSTOP)
            t0 = time.monotonic()
            with pytest.raises(DriverError, match=r"did not answer .* within 0\.5 s"):
                process.render(*args)
            assert time.monotonic() - t0 < 3.0
        finally:
            process.close()
        assert not _alive(pid)


def test_a_dead_render_process_fails_the_perception_leaf_with_the_reason() -> None:
    with _world("dual_panda", randomize=False) as w:
        w.robot.cameras["scene"].capture(depth=False)  # starts the process
        assert w.renderers.process is not None and w.renderers.process.pid is not None
        os.kill(w.renderers.process.pid, signal.SIGKILL)
        bus = EventBus(mirror_blackboard=False)
        jobs = JobService(realtime=False)
        ctx = LeafContext(world=w, events=bus, metrics=RunMetrics(clock=bus.now_s), jobs=jobs)
        leaf = EstimateBoxCloud("cloud", EstimateBoxCloudParams(latency_s=0.01))
        leaf.setup(context=ctx)
        try:
            leaf.tick_once()
            assert leaf.status == Status.RUNNING
            jobs.advance_to(0.01)
            leaf.tick_once()
        finally:
            jobs.close()
        assert leaf.status == Status.FAILURE
        assert "render process died" in leaf.feedback_message
        assert "camera 'scene'" in leaf.feedback_message
