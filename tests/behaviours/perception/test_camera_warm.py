"""Warming a leaf's cameras at setup: one job per image size, drawn on the job worker, and the
later images (their noise included) are the ones an unwarmed world gives."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from behaviours.context import InlineJobs
from behaviours.perception.camera_warm import WARM_JOB, warm_cameras
from drivers.scenes import build_world
from executive.jobs import Job, JobService


class CountingJobs(InlineJobs):
    """Inline jobs that remember what was submitted."""

    def __init__(self) -> None:
        self.submitted: list[tuple[str, float | None, Any]] = []

    def submit(
        self, name: str, fn: Callable[..., Any], *args: Any, latency_s: float | None = None
    ) -> Any:
        job = super().submit(name, fn, *args, latency_s=latency_s)
        self.submitted.append((name, latency_s, job.result()))
        return job


def test_warming_draws_once_per_image_size_and_leaves_later_noisy_images_unchanged() -> None:
    noisy = {"faults": {"noise": {"depth_std_m": 0.002}}, "render": "thread"}
    warmed = build_world("torso_dual_arm", seed=3, options=noisy)
    cold = build_world("torso_dual_arm", seed=3, options=noisy)
    try:
        jobs = CountingJobs()
        cameras = list(warmed.robot.cameras.values())
        assert len(cameras) == 2  # both wrist cameras are 640 x 480: one frame warms both
        warm_cameras(jobs, cameras)
        assert jobs.submitted == [(WARM_JOB, 0.0, 1)]
        for name in warmed.robot.cameras:
            a = warmed.robot.cameras[name].capture(depth=True)
            b = cold.robot.cameras[name].capture(depth=True)
            assert np.array_equal(a.rgb, b.rgb)
            assert a.depth_m is not None and b.depth_m is not None
            assert np.array_equal(a.depth_m, b.depth_m)
    finally:
        warmed.close()
        cold.close()


def test_with_the_runs_job_service_setup_returns_once_the_frame_is_drawn() -> None:
    world = build_world("dual_panda", seed=1, options={"render": "thread"})
    jobs = JobService(realtime=False)
    try:
        job = warm_cameras(jobs, list(world.robot.cameras.values()))
        assert isinstance(job, Job)
        assert job.wait(0.0)  # computed before setup goes on: not in the first ticks
        jobs.advance_to(0.0)
        assert job.done() and job.result() == 1
    finally:
        jobs.close()
        world.close()
