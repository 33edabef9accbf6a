"""Base of the one-shot depth-image leaves: one camera from setup, one depth capture per tick."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import py_trees
from py_trees.common import Status

from ambidex.errors import BehaviourError
from behaviours.context import MetricsSink, context_from_kwargs
from drivers.interfaces import Camera, RGBDFrame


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


class DepthImageLeaf(py_trees.behaviour.Behaviour):
    """A leaf that captures one depth image per tick and writes what a skill finds in it.

    Subclasses implement ``update`` with :meth:`capture_depth`; nothing moves, so ``terminate``
    has nothing to stop.

    Args:
        name: leaf name.
        camera: name of the RGB-D camera, looked up on the robot in ``setup``.
        write_keys: blackboard keys the leaf writes (absolute).
    """

    def __init__(self, name: str, camera: str, write_keys: Sequence[str]) -> None:
        super().__init__(name)
        self._camera_name = camera
        self._camera: Camera | None = None
        self._metrics: MetricsSink | None = None
        self._bb = self.attach_blackboard_client(name=name)
        for key in write_keys:
            self._bb.register_key(key, access=py_trees.common.Access.WRITE)

    def setup(self, **kwargs: Any) -> None:
        """Take the camera and the metrics sink."""
        ctx = context_from_kwargs(kwargs, self.name)
        self._camera = ctx.camera(self._camera_name, self.name)
        self._metrics = ctx.metrics

    def initialise(self) -> None:
        """Nothing to start: one capture happens on the first tick."""

    def capture_depth(self) -> DepthCapture:
        """Capture one depth image from the camera.

        Raises:
            BehaviourError: ticked before ``setup``, or the camera gives no depth image.
        """
        if self._camera is None:
            raise BehaviourError(f"{self.name}: ticked before setup()")
        frame = self._camera.capture(depth=True)
        if frame.depth_m is None:
            raise BehaviourError(f"{self.name}: camera '{self._camera_name}' gives no depth image")
        return DepthCapture(frame.depth_m, frame)

    def terminate(self, new_status: Status) -> None:
        """Nothing to stop (no arm moves here)."""
