"""Warm a perception leaf's cameras at setup: the job worker draws one throwaway frame.

A simulated camera renders on the thread that calls ``render`` (each thread has its own GL
context, docs/architecture.md "Work off the tick"), and that thread's first image also makes its
renderer: the GL context, the model's meshes and textures, the rasteriser's compiled shaders,
0.2-0.35 CPU-s on 2026-12-17 (A's wrist cameras 0.36, B's and C's scene cameras 0.20 and 0.25).
A leaf's first real job then paid it inside the run's tick loop. ``warm_cameras`` submits, at
setup, one job that renders a colour snapshot per image size on the job worker and waits for
it, so the first real capture finds that worker's renderer made.

The frame is discarded. It is a colour snapshot, which draws nothing from the camera's noise
generators, so every later image (and so the run's recording) is the one it would have been;
its job's result is never read, and an error in it (a camera that cannot render) surfaces
again, as a FAILURE, on the leaf's first real capture.
"""

from __future__ import annotations

from collections.abc import Sequence

from behaviours.context import JobQueue, PendingJob
from drivers.interfaces import Camera, FrameSnapshot

WARM_JOB = "camera_warm"
"""The job's name (it is not a pipeline: its latency is 0, nobody waits for its result)."""


def _draw(snapshots: list[FrameSnapshot]) -> int:
    """Render each snapshot and drop the image (in the job worker); the count drawn."""
    for snapshot in snapshots:
        snapshot.render()
    return len(snapshots)


WARM_TIMEOUT_S = 60.0
"""Longest a setup waits for the warm-up frame (a GL context on a loaded machine) [s]."""


def warm_cameras(jobs: JobQueue, cameras: Sequence[Camera]) -> PendingJob[int]:
    """Draw a colour snapshot of each image size of ``cameras`` on the job worker, and wait for
    it (at most ``WARM_TIMEOUT_S``), so that the warm-up is spent in setup, not in the first
    ticks: the run's job queue (``executive.jobs.Job``) can wait on the wall clock; a queue
    that computes at submit (``InlineJobs``) has drawn it already. Returns the job (its result:
    the frames drawn; nobody needs to read it)."""
    sizes: dict[tuple[int, int], Camera] = {}
    for camera in cameras:
        intr = camera.intrinsics
        sizes.setdefault((intr.width_px, intr.height_px), camera)
    snapshots = [c.snapshot(depth=False) for c in sizes.values()]
    job = jobs.submit(WARM_JOB, _draw, snapshots, latency_s=0.0)
    job.wait(WARM_TIMEOUT_S)  # at setup, never on the tick
    return job
