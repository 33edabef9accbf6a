"""A long-lived process that renders camera snapshots of one world, off the executive's GIL.

MuJoCo's osmesa rendering holds the GIL for the 5-12 ms of an RGB-D image, so a render in a
worker *thread* stalls the 100 Hz tick (2-98 overruns per realtime demo). The world's cameras
therefore render in one child process, started lazily on the first capture with the ``spawn``
context (not fork: GL contexts and threads do not survive a fork). The child holds its own copy
of the compiled model (pickled: ``mj_saveModel`` under the hood), one ``MjData`` and one
renderer per image size; per image it receives the snapshot's arrays (joint positions, mocap
poses, geom colours: a few kB through a pipe) and writes the colour image (uint8, H x W x 3) and
the raw depth (float32, H x W, metres along the optical axis) into shared memory that the parent
owns, so the 2.1 MB of a 640 x 480 RGB-D frame are never pickled. It runs exactly the calls the
in-thread path runs (``drivers.mujoco.camera.draw_snapshot``), so images are bit-identical.

Lifetime: ``close()`` (the world's) stops the child and frees the shared memory; the child also
exits when its pipe closes (parent gone) and ignores SIGINT so that Ctrl-C is handled by the
parent's context managers. A child that dies or does not answer within ``timeout_s`` surfaces
as a ``DriverError`` naming it (the job's leaf fails), never as a hang.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import threading
import time
from dataclasses import dataclass
from multiprocessing import shared_memory
from typing import Any

import mujoco
import numpy as np

from ambidex.errors import DriverError

START_TIMEOUT_S = 60.0
"""How long the child may take to start (spawn, import mujoco, first GL context) [s]."""

RENDER_TIMEOUT_S = 10.0
"""How long one image may take, GL context creation for a new size included [s]."""

_POLL_S = 0.05
"""How often a waiting parent checks that the child is still alive [s]."""


@dataclass(frozen=True)
class RenderRequest:
    """One image to draw, as it crosses the pipe.

    Attributes:
        camera_id: MuJoCo camera id.
        width_px: image width [px].
        height_px: image height [px].
        depth: also draw the depth image.
        qpos: joint positions of the whole model, shape (nq,).
        mocap_pos: mocap body positions [m], shape (nmocap, 3).
        mocap_quat: mocap orientations (w, x, y, z), shape (nmocap, 4).
        geom_rgba: geom colours, shape (ngeom, 4).
        shm_name: the shared memory block the child writes the images into.
        region_px: draw only this rectangle (u0, v0, u1, v1) [px] of the colour image, or None.
    """

    camera_id: int
    width_px: int
    height_px: int
    depth: bool
    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    geom_rgba: np.ndarray
    shm_name: str
    region_px: tuple[int, int, int, int] | None = None


def image_views(buf: Any, width_px: int, height_px: int) -> tuple[np.ndarray, np.ndarray]:
    """The colour (uint8, H x W x 3) and depth (float32, H x W) images laid out in ``buf``.

    Depth comes first so that it is 4-byte aligned.
    """
    n = width_px * height_px
    depth = np.ndarray((height_px, width_px), dtype=np.float32, buffer=buf, offset=0)
    rgb = np.ndarray((height_px, width_px, 3), dtype=np.uint8, buffer=buf, offset=4 * n)
    return rgb, depth


def block_bytes(width_px: int, height_px: int) -> int:
    """Size of the shared block of one image size [bytes]: float32 depth plus RGB."""
    return 7 * width_px * height_px


def _serve(conn: multiprocessing.connection.Connection) -> None:
    """The child's loop: take the model, then draw each request into its shared block and
    answer ``("ok", None)`` (or ``("error", reason)``); a None request or a closed pipe ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops us (close, pipe closed)
    # osmesa's llvmpipe rasterises in helper threads by default (one per core): on this
    # machine kind a 640 x 480 frame then costs 22 CPU-ms instead of 14.5 with the rasteriser in
    # the calling thread, for bit-identical images, and the helpers compete for the cores with
    # the served world's servo loop (this child serves `ambidex serve`'s cameras; in-process
    # runs render in threads, see executive/cli.py). Read when the first GL context is made; a
    # user's value wins.
    os.environ.setdefault("LP_NUM_THREADS", "0")
    from drivers.mujoco.camera import ThreadRenderers, draw_snapshot

    try:
        model: mujoco.MjModel = conn.recv()
    except EOFError:
        return
    mine = ThreadRenderers(model)
    blocks: dict[str, shared_memory.SharedMemory] = {}
    conn.send(("ready", os.getpid()))
    try:
        while True:
            try:
                req = conn.recv()
            except EOFError:
                return
            if req is None:
                return
            try:
                if req.shm_name not in blocks:
                    # attached, not created: the parent's resource tracker (shared under
                    # spawn) owns the block and the parent unlinks it
                    blocks[req.shm_name] = shared_memory.SharedMemory(name=req.shm_name)
                rgb, depth = image_views(blocks[req.shm_name].buf, req.width_px, req.height_px)
                draw_snapshot(
                    mine,
                    req.camera_id,
                    req.width_px,
                    req.height_px,
                    req.qpos,
                    req.mocap_pos,
                    req.mocap_quat,
                    req.geom_rgba,
                    rgb,
                    depth if req.depth else None,
                    req.region_px,
                )
                del rgb, depth  # no views may outlive the blocks' close below
                conn.send(("ok", None))
            except Exception as e:  # any failure of one image goes back to the parent
                conn.send(("error", f"{type(e).__name__}: {e}"))
    finally:
        mine.close()
        for b in blocks.values():
            b.close()


class RenderProcess:
    """The render child of one world; thread-safe, one image at a time.

    Args:
        model: the world's compiled model (copied into the child when it starts).
        timeout_s: longest wait for one image before the child is declared hung [s].
    """

    def __init__(self, model: mujoco.MjModel, timeout_s: float = RENDER_TIMEOUT_S) -> None:
        self._model = model
        self._timeout_s = timeout_s
        self._lock = threading.Lock()
        self._proc: multiprocessing.process.BaseProcess | None = None
        self._conn: multiprocessing.connection.Connection | None = None
        self._blocks: dict[tuple[int, int], shared_memory.SharedMemory] = {}
        self._closed = False
        self._broken: str | None = None

    @property
    def pid(self) -> int | None:
        """The child's process id, or None before the first image / after close."""
        return None if self._proc is None else self._proc.pid

    def _start(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        parent, child = ctx.Pipe(duplex=True)
        # the model goes through the pipe, not the spawn arguments: multiprocessing writes those
        # while it still holds the child's end, so a child dying early would block that write
        proc = ctx.Process(target=_serve, args=(child,), name="ambidex-render", daemon=True)
        proc.start()
        child.close()
        self._proc, self._conn = proc, parent
        try:
            parent.send(self._model)
        except (BrokenPipeError, OSError) as e:
            self._fail(f"the render process died while starting ({e})")
        self._receive("start", START_TIMEOUT_S)

    def _receive(self, what: str, timeout_s: float) -> Any:
        """The child's next answer; DriverError if it died, hung or failed."""
        if self._conn is None or self._proc is None:
            raise DriverError(f"render process: not running during {what}")
        deadline = time.monotonic() + timeout_s
        while not self._conn.poll(_POLL_S):
            if not self._proc.is_alive():
                self._fail(
                    f"the render process died (exit code {self._proc.exitcode}) during {what}"
                )
            if time.monotonic() > deadline:
                self._fail(f"the render process did not answer {what} within {timeout_s:g} s")
        try:
            kind, value = self._conn.recv()
        except (EOFError, OSError) as e:
            self._proc.join(1.0)
            self._fail(
                f"the render process died (exit code {self._proc.exitcode}: its pipe closed, "
                f"{type(e).__name__}) during {what}"
            )
        if kind == "error":
            raise DriverError(f"render process: {what} failed: {value}")
        return value

    def _fail(self, reason: str) -> None:
        """Mark the child broken (later captures fail at once), stop it, raise the reason."""
        self._broken = reason
        self._stop(grace_s=0.0)
        raise DriverError(f"{reason}; camera images are unavailable until the world is rebuilt")

    def render(
        self,
        camera_id: int,
        width_px: int,
        height_px: int,
        depth: bool,
        qpos: np.ndarray,
        mocap_pos: np.ndarray,
        mocap_quat: np.ndarray,
        geom_rgba: np.ndarray,
        region_px: tuple[int, int, int, int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Draw one image in the child: (RGB uint8 H x W x 3, raw depth float32 H x W or None);
        with ``region_px`` only that rectangle of the colour image (``camera.draw_region``).

        The depth is MuJoCo's, before range clipping and noise (the camera applies those).

        Raises:
            DriverError: the process was closed, died, hung past the timeout or failed to draw.
        """
        with self._lock:
            if self._closed:
                raise DriverError("render process: used after the world was closed")
            if self._broken is not None:
                raise DriverError(f"render process unavailable: {self._broken}")
            if self._proc is None:
                self._start()
            key = (width_px, height_px)
            # the first image of a size also builds the child's renderer (a GL context and its
            # buffers), which takes as long as starting on a loaded machine
            first = key not in self._blocks
            if first:
                self._blocks[key] = shared_memory.SharedMemory(
                    create=True, size=block_bytes(width_px, height_px)
                )
            block = self._blocks[key]
            req = RenderRequest(
                camera_id,
                width_px,
                height_px,
                depth,
                qpos,
                mocap_pos,
                mocap_quat,
                geom_rgba,
                block.name,
                region_px,
            )
            if self._conn is None:
                raise DriverError("render process: not running")
            try:
                self._conn.send(req)
            except (BrokenPipeError, OSError) as e:
                self._fail(f"the render process died (its pipe broke: {e})")
            wait_s = max(self._timeout_s, START_TIMEOUT_S) if first else self._timeout_s
            self._receive(f"camera {camera_id} ({width_px}x{height_px})", wait_s)
            rgb, z = image_views(block.buf, width_px, height_px)
            out = rgb.copy(), (z.copy() if depth else None)
            del rgb, z
            return out

    def _stop(self, grace_s: float) -> None:
        proc, conn = self._proc, self._conn
        self._proc, self._conn = None, None
        if conn is not None:
            with contextlib.suppress(BrokenPipeError, OSError):  # already gone
                conn.send(None)
            conn.close()
        if proc is not None:
            proc.join(grace_s)
            if proc.is_alive():
                proc.terminate()
                proc.join(1.0)
            if proc.is_alive():
                proc.kill()
                proc.join()
            proc.close()

    def close(self) -> None:
        """Stop the child (waits up to 2 s, then terminates it) and free the shared memory."""
        with self._lock:
            self._closed = True
            self._stop(grace_s=2.0)
            for b in self._blocks.values():
                b.close()
                b.unlink()
            self._blocks.clear()
