"""Perception off the tick: snapshots show the state when taken; leaves run until the job is due."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours.context import LeafContext
from behaviours.perception.camera_warm import WARM_JOB
from behaviours.perception.estimate_box_cloud import EstimateBoxCloud, EstimateBoxCloudParams
from behaviours.perception.localise_box_tags import LocaliseBoxTags, LocaliseBoxTagsParams
from drivers.interfaces import RGBDFrame
from drivers.scenes import build_world
from executive.bus import EventBus
from executive.jobs import JobService
from executive.metrics import RunMetrics

PERIOD_S = 0.01


@pytest.fixture(autouse=True)
def clean_blackboard() -> Iterator[None]:
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def _context(world: Any, jobs: Any = None) -> LeafContext:
    bus = EventBus(mirror_blackboard=False)
    metrics = RunMetrics(clock=bus.now_s)
    if jobs is None:
        return LeafContext(world=world, events=bus, metrics=metrics)
    return LeafContext(world=world, events=bus, metrics=metrics, jobs=jobs)


def test_a_snapshot_renders_the_state_when_it_was_taken_not_when_it_is_drawn() -> None:
    plate = {"object": "box", "face": "+y", "start_s": 0.05}
    with build_world("torso_dual_arm", seed=1, options={"faults": {"occluders": [plate]}}) as w:
        camera = w.robot.cameras["left_wrist"]
        w.advance(0.01)
        snapshot = camera.snapshot(depth=True)
        now = camera.capture(depth=True)
        w.advance(0.1)  # the plate now covers the +y face
        later = snapshot.render()
        covered = camera.capture(depth=True)
    assert later.stamp_s == now.stamp_s == pytest.approx(0.01)
    assert np.array_equal(later.rgb, now.rgb)
    assert later.depth_m is not None and now.depth_m is not None
    assert np.array_equal(later.depth_m, now.depth_m)
    assert np.array_equal(later.T_world_camera, now.T_world_camera)
    assert np.mean(covered.rgb != now.rgb) > 0.01  # the plate is in today's image


def test_a_snapshot_rendered_in_another_thread_is_the_same_image() -> None:
    with build_world("dual_panda", seed=1, options={"randomize": False}) as w:
        snapshot = w.robot.cameras["scene"].snapshot(depth=True)
        here = snapshot.render()
        out: list[RGBDFrame] = []
        worker = threading.Thread(target=lambda: out.append(snapshot.render()))
        worker.start()
        worker.join(timeout=60)
    assert out, "the worker did not render"
    assert np.array_equal(out[0].rgb, here.rgb)
    assert out[0].depth_m is not None and here.depth_m is not None
    assert np.array_equal(out[0].depth_m, here.depth_m)


def test_estimate_box_cloud_runs_until_its_latency_has_passed_then_writes_the_estimate() -> None:
    params = EstimateBoxCloudParams(latency_s=0.025)
    with build_world("dual_panda", seed=1, options={"randomize": False}) as w:
        inline = EstimateBoxCloud("inline", params)
        inline.setup(context=_context(w))
        inline.tick_once()
        assert inline.status == Status.SUCCESS, inline.feedback_message
        T_inline = py_trees.blackboard.Blackboard.get("/box/pose").copy()
        py_trees.blackboard.Blackboard.clear()

        jobs = JobService(realtime=False)
        leaf = EstimateBoxCloud("off_tick", params)
        leaf.setup(context=_context(w, jobs))
        statuses = []
        for k in range(1, 6):
            leaf.tick_once()
            statuses.append(leaf.status)
            jobs.advance_to(k * PERIOD_S)
        jobs.close()
    assert statuses[:4] == [Status.RUNNING, Status.RUNNING, Status.RUNNING, Status.SUCCESS]
    # the same scene at the same time; each capture draws its own depth noise
    T = py_trees.blackboard.Blackboard.get("/box/pose")
    assert np.linalg.norm(T[:3, 3] - T_inline[:3, 3]) <= 0.003


def test_continuous_tag_localisation_keeps_one_job_in_flight_at_the_camera_rate() -> None:
    params = LocaliseBoxTagsParams(cameras=("left_wrist",), continuous=True, period_s=0.03)
    submits: list[float] = []

    class CountingJobs(JobService):
        def submit(self, name: str, fn: Any, *args: Any, latency_s: float | None = None) -> Any:
            if name != WARM_JOB:  # the camera warm-up at setup is not a capture
                submits.append(self.now_s())
            return super().submit(name, fn, *args, latency_s=latency_s)

    with build_world("torso_dual_arm", seed=1, options={"randomize": False}) as w:
        jobs = CountingJobs(realtime=False)
        ctx = _context(w, jobs)
        leaf = LocaliseBoxTags("localise", params)
        leaf.setup(context=ctx)
        for k in range(1, 10):
            ctx.events.now_s = jobs.now_s  # type: ignore[method-assign]
            leaf.tick_once()
            assert leaf.status == Status.RUNNING, leaf.feedback_message
            jobs.advance_to(k * PERIOD_S)
        jobs.close()
    assert submits == pytest.approx([0.0, 0.03, 0.06])
    assert "box at" in leaf.feedback_message
