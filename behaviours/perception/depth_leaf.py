"""Base of the one-shot depth-image leaves: a camera snapshot, the pipeline off the tick.

On its first tick the leaf takes a camera snapshot (microseconds) and submits the pipeline to
the run's job queue (``LeafContext.jobs``): rendering the snapshot and estimating run in a
worker while the leaf returns RUNNING. On the tick the job is done (simulated time: exactly
``latency_s`` after the submit; wall time: when computed) the leaf writes the estimate and
succeeds, or fails with the pipeline's reason. See docs/architecture.md, "Work off the tick".
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any, Generic, NamedTuple, TypeVar

import numpy as np
import py_trees
from py_trees.common import Status

from ambidex.errors import BehaviourError, DriverError
from behaviours.context import JobQueue, MetricsSink, PendingJob, context_from_kwargs
from behaviours.perception.camera_warm import warm_cameras
from drivers.interfaces import Camera, FrameSnapshot, RGBDFrame
from skills.perception import cloud_kernels

R = TypeVar("R")


class DepthCapture(NamedTuple):
    """One capture that has a depth image.

    Attributes:
        depth_m: depth along the optical axis [m], shape (H, W); 0 where invalid.
        frame: the whole capture (intrinsics, ``T_world_camera``, stamp).
    """

    depth_m: np.ndarray
    frame: RGBDFrame


def read_only_copy(a: np.ndarray) -> np.ndarray:
    """A copy of ``a`` that cannot be written (blackboard values are shared by reference)."""
    out = np.array(a, copy=True)
    out.setflags(write=False)
    return out


class DepthImageLeaf(py_trees.behaviour.Behaviour, Generic[R]):
    """A leaf that estimates something from one depth image, off the tick.

    Subclasses implement :meth:`estimate` (runs in a worker: reads only the capture and the
    leaf's parameters) and :meth:`publish` (on the tick: writes the blackboard, returns the
    status). Nothing moves, so ``terminate`` has nothing to stop; a job still running when the
    leaf is halted is left to finish and its result dropped.

    Args:
        name: leaf name.
        camera: name of the RGB-D camera, looked up on the robot in ``setup``.
        write_keys: blackboard keys the leaf writes (absolute).
        pipeline: the job's name (its default latency: ``tags``, ``cloud_box``, ``grasp_points``).
        latency_s: simulated latency of the estimate [s]; None: the pipeline's benchmark median.
    """

    backends: tuple[str, ...] = ()
    """Modules the pipeline imports on first use (open3d: about 1 s of CPU), imported at setup
    so that the first job does not compute them inside the run's tick loop."""

    def __init__(
        self,
        name: str,
        camera: str,
        write_keys: Sequence[str],
        pipeline: str,
        latency_s: float | None,
    ) -> None:
        super().__init__(name)
        self._camera_name = camera
        self._pipeline = pipeline
        self._latency_s = latency_s
        self._camera: Camera | None = None
        self._jobs: JobQueue | None = None
        self._metrics: MetricsSink | None = None
        self._job: PendingJob[R] | None = None
        self._bb = self.attach_blackboard_client(name=name)
        for key in write_keys:
            self._bb.register_key(key, access=py_trees.common.Access.WRITE)

    def setup(self, **kwargs: Any) -> None:
        """Take the camera, the job queue and the metrics sink; import the backends, load the
        cloud kernels and warm the camera's renderer on the job worker (``camera_warm``)."""
        for module in self.backends:
            importlib.import_module(module)
        cloud_kernels.warm_up()  # the cloud's compiled products, loaded here and not in the job
        ctx = context_from_kwargs(kwargs, self.name)
        self._camera = ctx.camera(self._camera_name, self.name)
        self._jobs = ctx.jobs
        self._metrics = ctx.metrics
        warm_cameras(ctx.jobs, [self._camera])

    def initialise(self) -> None:
        """Nothing to start: the snapshot is taken on the first tick."""
        self._job = None

    def update(self) -> Status:
        """Submit the pipeline on the first tick; publish its result on the tick it is done."""
        if self._job is None:
            if self._camera is None or self._jobs is None:
                raise BehaviourError(f"{self.name}: ticked before setup()", node=self.name)
            snapshot = self._camera.snapshot(depth=True)
            self._job = self._jobs.submit(
                self._pipeline, self._run, snapshot, latency_s=self._latency_s
            )
        if not self._job.done():
            self.feedback_message = f"camera '{self._camera_name}': {self._pipeline} running"
            return Status.RUNNING
        job, self._job = self._job, None
        try:
            result = job.result()
        except DriverError as e:  # the camera could not render (e.g. its render process died)
            self.feedback_message = f"camera '{self._camera_name}': {e}"
            return Status.FAILURE
        return self.publish(result)

    def _run(self, snapshot: FrameSnapshot) -> R:
        """Render the snapshot and estimate (in a worker)."""
        frame = snapshot.render()
        if frame.depth_m is None:
            raise BehaviourError(
                f"{self.name}: camera '{self._camera_name}' gives no depth image",
                node=self.name,
            )
        return self.estimate(DepthCapture(frame.depth_m, frame))

    def estimate(self, capture: DepthCapture) -> R:
        """The pipeline on one capture (in a worker; must not touch the blackboard)."""
        raise NotImplementedError

    def publish(self, result: R) -> Status:
        """Write the estimate and return SUCCESS, or FAILURE with the reason (on the tick)."""
        raise NotImplementedError

    def terminate(self, new_status: Status) -> None:
        """Drop a job still running (nothing moves here)."""
        self._job = None
