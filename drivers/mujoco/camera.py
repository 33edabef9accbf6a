"""MuJoCo RGB-D cameras: offscreen rendering on the CPU, intrinsics and the optical-frame pose.

Images come from ``mujoco.Renderer`` (one per image size and thread, shared by the cameras of a
world) with shadows off and no multisampling, which makes osmesa rendering about 20x faster
(measured in the first session; docs/architecture.md), and built-in cylinders with fewer stacks
where that changes no outline (``shading_stacks``).

A capture has two halves so that rendering (5-12 ms) can leave the tick: ``snapshot`` copies,
on the caller's thread, what the image depends on (joint positions, mocap poses, geom colours
that faults switch, the camera pose, the dropout state and a noise generator drawn from the
run's) in microseconds; ``CameraSnapshot.render`` draws it on any thread with that thread's own
renderer and model copy (GL contexts are per thread under osmesa). The image shows the state at
the snapshot, whatever the simulation did since, so results do not depend on thread timing.
``capture`` is both halves at once; ``CameraSnapshot.render_region`` draws only a rectangle of
the colour image (a region of interest, ``draw_region``: the fill shrinks with it). By default
(scene option ``render: process``) the pixels are drawn in the world's render process
(``drivers.mujoco.render_process``), because osmesa holds the GIL while it draws and a render
thread would stall the tick; ``render: thread`` draws on the calling thread instead. Both run
``draw_snapshot`` and give bit-identical images.
Depth is the distance along the optical axis in metres (``float32``); pixels beyond the camera's
range or on the background read 0 (invalid), as on an RGB-D sensor. A camera's depth error model
(``drivers.mujoco.depth_model``: a structured-light camera's axial noise with its incidence-angle
term, grazing pixels invalid, 16-bit mm quantisation; scene option ``depth_model``) is applied
after rendering, with a generator per image drawn at the snapshot from the camera's own, seeded
one (the fault options' Gaussian ``depth_std_m`` is added on top). The optical frame is the
OpenCV one (x right, y down, z forward); a MuJoCo camera looks along its -z with y up, so
``R_world_optical = R_world_mjcam @ diag(1, -1, -1)``. MuJoCo renders a pinhole image whose
optical axis passes through the image centre: ``fx = fy = (H / 2) / tan(fovy / 2)``,
``cx = (W - 1) / 2``, ``cy = (H - 1) / 2`` (pixel centres at integer coordinates).
"""

from __future__ import annotations

import atexit
import copy
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from ambidex.errors import DriverError
from drivers.interfaces import CameraIntrinsics, PixelRegion, RGBDFrame
from drivers.mujoco.depth_model import (
    Calibration,
    DepthModelOptions,
    apply_depth_model,
    draw_calibration,
)
from drivers.mujoco.faults import FaultInjector
from drivers.mujoco.render_process import RenderProcess

RENDER_MODES = ("process", "thread")
"""Where snapshots are drawn: the world's render process (default) or the calling thread."""

MJCAM_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0])
"""``R_optical_mjcam``: flips y and z between the OpenCV optical frame and a MuJoCo camera."""


def intrinsics_from_fovy(width_px: int, height_px: int, fovy_deg: float) -> CameraIntrinsics:
    """Pinhole intrinsics of a MuJoCo camera with vertical field of view ``fovy_deg``."""
    f = 0.5 * height_px / np.tan(np.deg2rad(fovy_deg) / 2)
    K = np.array([[f, 0.0, (width_px - 1) / 2], [0.0, f, (height_px - 1) / 2], [0.0, 0.0, 1.0]])
    K.setflags(write=False)
    return CameraIntrinsics(width_px=width_px, height_px=height_px, K=K)


def _headless_backend() -> None:
    """Use osmesa when there is no display, even if ``mujoco`` was imported before this package.

    MuJoCo picks its GL backend from ``MUJOCO_GL`` when ``mujoco`` is first imported; a program
    that imported it before ``drivers.mujoco`` set the variable would get GLFW, which needs a
    display. Only then is the backend switched (an explicit ``MUJOCO_GL`` is always respected).
    """
    from mujoco.rendering.classic import gl_context

    chosen = getattr(gl_context, "_MUJOCO_GL", "")
    if chosen == "" and not os.environ.get("DISPLAY") and os.environ.get("MUJOCO_GL") == "osmesa":
        from mujoco.osmesa import GLContext

        gl_context.GLContext = GLContext  # type: ignore[attr-defined]
        gl_context._MUJOCO_GL = "osmesa"  # type: ignore[attr-defined]


def _new_renderer(model: mujoco.MjModel, width_px: int, height_px: int) -> mujoco.Renderer:
    """An offscreen renderer with shadows and reflections off (on the calling thread)."""
    _headless_backend()
    try:
        r = mujoco.Renderer(model, height=height_px, width=width_px)
    except Exception as e:  # the GL backends raise assorted errors
        raise DriverError(
            f"cannot create a {width_px}x{height_px} MuJoCo renderer (MUJOCO_GL="
            f"{os.environ.get('MUJOCO_GL')!r}; headless rendering needs Debian "
            f"libosmesa6): {e}"
        ) from e
    r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    return r


SHADING_STACKS = 4
"""Stacks of MuJoCo's built-in cylinders in the renderers' model copy where no geom's outline
depends on them (``shading_stacks``); MuJoCo's default is 16 [count]."""

_STACKED_OUTLINES = (
    int(mujoco.mjtGeom.mjGEOM_SPHERE),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID),
)
"""Built-in geoms whose outline the stacks shape (a sphere's latitude rings)."""

_VISIBLE_SITE_GROUPS = np.flatnonzero(mujoco.MjvOption().sitegroup)
"""Site groups the renderers draw (``update_scene`` with MuJoCo's default ``MjvOption``: 0-2)."""


def shading_stacks(model: mujoco.MjModel) -> int:
    """The stacks the renderers draw ``model``'s built-in geoms with: ``SHADING_STACKS`` when it
    has no sphere, capsule or ellipsoid, neither as a geom nor as a drawn site (groups
    ``_VISIBLE_SITE_GROUPS``; the frames' sites are in group 4), else the model's own.

    A cylinder's side is straight along its axis, so its stacks only subdivide flat quads
    (where the fixed-function pipeline interpolates the per-vertex lighting); spheres'
    stacks shape their outline. Every stack is triangles for the software rasteriser to set
    up: system A's wrist cameras see the other arm's 17 cylinders (28 slices x 16 stacks
    each), and 4 stacks draw a region of interest 12 % cheaper and a full frame 15 % (2026-12-18,
    106 region and 120 full frames of A seed 1: every region pixel the same, 5 pixels a full
    frame one grey level apart on the arms' shading; in the task a region look 10.5 -> 8.0-8.5
    CPU-ms, and A's recordings of seeds 1-10 are byte-identical). In general the shading
    moves by a grey level or two, and a single pixel on a cylinder's outline can flip (the
    same edge rasterised from other end points).
    """
    drawn_sites = model.site_type[np.isin(model.site_group, _VISIBLE_SITE_GROUPS)]
    if (
        np.isin(model.geom_type, _STACKED_OUTLINES).any()
        or np.isin(drawn_sites, _STACKED_OUTLINES).any()
    ):
        return int(model.vis.quality.numstacks)
    return min(SHADING_STACKS, int(model.vis.quality.numstacks))


class ThreadRenderers:
    """What one thread renders snapshots with: its own model copy, data and renderers.

    Args:
        model: the world's model (copied: faults change its colours while workers render;
            drawn with ``shading_stacks``).
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = copy.copy(model)
        self.model.vis.quality.numstacks = shading_stacks(model)
        self.data = mujoco.MjData(self.model)
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}

    def get(self, width_px: int, height_px: int) -> mujoco.Renderer:
        """This thread's renderer for ``width_px`` x ``height_px`` images."""
        key = (width_px, height_px)
        if key not in self._renderers:
            self._renderers[key] = _new_renderer(self.model, width_px, height_px)
        return self._renderers[key]

    def close(self) -> None:
        """Release the renderers' GL contexts."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


def draw_snapshot(
    mine: ThreadRenderers,
    camera_id: int,
    width_px: int,
    height_px: int,
    qpos: np.ndarray,
    mocap_pos: np.ndarray,
    mocap_quat: np.ndarray,
    geom_rgba: np.ndarray,
    rgb_out: np.ndarray,
    depth_out: np.ndarray | None,
    region_px: PixelRegion | None = None,
) -> None:
    """Draw the state of a snapshot with ``mine`` into ``rgb_out`` (uint8, H x W x 3) and, if
    given, MuJoCo's raw depth into ``depth_out`` (float32, H x W) [m along the optical axis].

    With ``region_px`` only that rectangle of the colour image is drawn (``draw_region``) and
    the rest of ``rgb_out`` is 0; no depth then. The one drawing routine of both render paths
    (thread and process), so they agree bit for bit.
    """
    m, d = mine.model, mine.data
    d.qpos[:] = qpos
    d.mocap_pos[:] = mocap_pos
    d.mocap_quat[:] = mocap_quat
    m.geom_rgba[:] = geom_rgba
    # positions and cameras of the snapshot's qpos (mj_step leaves those of the state before
    # its last integration in the live data)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_camlight(m, d)
    r = mine.get(width_px, height_px)
    r.update_scene(d, camera=camera_id)
    if region_px is not None:
        if depth_out is not None:
            raise DriverError("a region of interest is drawn in colour only (depth_out given)")
        draw_region(r, width_px, height_px, region_px, rgb_out)
        return
    r.render(out=rgb_out)
    if depth_out is not None:
        r.enable_depth_rendering()
        try:
            r.render(out=depth_out)  # same scene as the colour image
        finally:
            r.disable_depth_rendering()


def draw_region(
    r: mujoco.Renderer,
    width_px: int,
    height_px: int,
    region_px: PixelRegion,
    rgb_out: np.ndarray,
) -> None:
    """Draw only columns ``u0:u1`` and rows ``v0:v1`` of the scene ``r`` holds into ``rgb_out``
    (uint8, H x W x 3; 0 outside the region).

    The scene's projection is narrowed to the region (an off-centre frustum whose pixels are
    the full image's) and drawn into a viewport of the region's size, so the fill, which is
    most of a software render, shrinks with the region's area. A pixel of the region shows what
    the full image shows there up to the rasteriser's rounding: on system A's wrist frames
    0.01 % of the pixels differ, all on geometry edges.
    """
    u0, v0, u1, v1 = region_px
    if not (0 <= u0 < u1 <= width_px and 0 <= v0 < v1 <= height_px):
        raise DriverError(
            f"region {list(region_px)} is not inside the {width_px}x{height_px} image "
            "(u0 < u1 <= width, v0 < v1 <= height, all >= 0)"
        )
    w, h = u1 - u0, v1 - v0
    scn = r.scene
    full = scn.camera[0]
    bottom, top = full.frustum_bottom, full.frustum_top
    px = (top - bottom) / height_px  # frustum units per pixel at the near plane
    half = full.frustum_width if full.frustum_width > 0 else 0.5 * width_px * px
    left = full.frustum_center - half
    for cam in scn.camera:  # both eyes of the (mono) scene: MuJoCo averages them
        cam.frustum_center = left + 0.5 * (u0 + u1) * px
        cam.frustum_width = 0.5 * w * px
        # image rows run down, GL's up: row v is at height_px - v from the bottom
        cam.frustum_bottom = bottom + (height_px - v1) * px
        cam.frustum_top = bottom + (height_px - v0) * px
    rect = mujoco.MjrRect(0, 0, w, h)
    buf = np.empty((h, w, 3), dtype=np.uint8)
    # mujoco.Renderer has no call for a smaller viewport: its context and GL context are used
    # as its own render() uses them
    if r._gl_context:
        r._gl_context.make_current()
    mujoco.mjr_render(rect, scn, r._mjr_context)
    mujoco.mjr_readPixels(buf, None, rect, r._mjr_context)
    rgb_out[:] = 0
    rgb_out[v0:v1, u0:u1] = buf[::-1]  # GL's rows start at the bottom


class RendererPool:
    """Offscreen renderers for a model: one per image size, and one set per rendering thread,
    or the world's render process that draws snapshots.

    Args:
        model: the world's compiled model.
        mode: ``thread`` (default: drawn on the calling thread, e.g. the job worker) or
            ``process`` (snapshots drawn in a child process started on the first capture). The
            realtime demo measured no fewer overruns with the process (docs/architecture.md,
            "Work off the tick"), and spawning it costs 1.7 s.

    Raises:
        DriverError: an unknown ``mode`` (the message lists ``RENDER_MODES``).
    """

    def __init__(self, model: mujoco.MjModel, mode: str = "thread") -> None:
        if mode not in RENDER_MODES:
            raise DriverError(f"unknown render mode {mode!r}; choose one of {list(RENDER_MODES)}")
        self.mode = mode
        self._process = RenderProcess(model) if mode == "process" else None
        self._model = model
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._local = threading.local()
        self._threads: list[ThreadRenderers] = []
        self._lock = threading.Lock()
        self._exit_hook = False

    @property
    def model(self) -> mujoco.MjModel:
        """The model rendered."""
        return self._model

    def get(self, width_px: int, height_px: int) -> mujoco.Renderer:
        """The renderer for ``width_px`` x ``height_px`` images."""
        key = (width_px, height_px)
        if key not in self._renderers:
            r = _new_renderer(self._model, width_px, height_px)
            self._at_exit()
            self._renderers[key] = r
        return self._renderers[key]

    def for_thread(self) -> ThreadRenderers:
        """The calling thread's renderers and model copy (made on its first call)."""
        mine: ThreadRenderers | None = getattr(self._local, "renderers", None)
        if mine is None:
            mine = ThreadRenderers(self._model)
            self._local.renderers = mine
            with self._lock:
                self._threads.append(mine)
            self._at_exit()
        return mine

    def _at_exit(self) -> None:
        with self._lock:
            if not self._exit_hook:
                atexit.register(self.close)  # GL contexts must go before the interpreter does
                self._exit_hook = True

    @property
    def process(self) -> RenderProcess | None:
        """The render process (``process`` mode), or None."""
        return self._process

    def draw(
        self,
        camera_id: int,
        width_px: int,
        height_px: int,
        depth: bool,
        qpos: np.ndarray,
        mocap_pos: np.ndarray,
        mocap_quat: np.ndarray,
        geom_rgba: np.ndarray,
        region_px: PixelRegion | None = None,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Draw a snapshot's state: (RGB uint8 H x W x 3, raw depth float32 [m] or None); with
        ``region_px`` only that rectangle of the colour image (``draw_region``).

        Raises:
            DriverError: the render process died, hung or was closed; a region with depth.
        """
        if self._process is not None:
            return self._process.render(
                camera_id,
                width_px,
                height_px,
                depth,
                qpos,
                mocap_pos,
                mocap_quat,
                geom_rgba,
                region_px,
            )
        rgb = np.empty((height_px, width_px, 3), dtype=np.uint8)
        z = np.empty((height_px, width_px), dtype=np.float32) if depth else None
        draw_snapshot(
            self.for_thread(),
            camera_id,
            width_px,
            height_px,
            qpos,
            mocap_pos,
            mocap_quat,
            geom_rgba,
            rgb,
            z,
            region_px,
        )
        return rgb, z

    def close(self) -> None:
        """Stop the render process and release every renderer's GL context (after the threads
        that render have stopped)."""
        if self._process is not None:
            self._process.close()
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
        with self._lock:
            threads, self._threads = self._threads, []
        for t in threads:
            t.close()
        self._local = threading.local()


class MujocoCamera:
    """A rendered RGB-D camera, fixed in the world or mounted on the robot.

    Args:
        name: camera name from the robot file.
        data: the simulation data.
        camera_id: MuJoCo camera id.
        intrinsics: the camera's intrinsics.
        far_m: depth range [m].
        pool: the world's renderers.
        pose: ``T_world_camera`` of the optical frame now (kinematics for a wrist camera).
        faults: dropouts and depth noise.
    """

    def __init__(
        self,
        name: str,
        data: mujoco.MjData,
        camera_id: int,
        intrinsics: CameraIntrinsics,
        far_m: float,
        pool: RendererPool,
        pose: Callable[[], np.ndarray],
        faults: FaultInjector,
    ) -> None:
        self._name = name
        self._data = data
        self._cam = camera_id
        self._intr = intrinsics
        self._far = far_m
        self._pool = pool
        self._pose = pose
        self._faults = faults
        self._depth_model = DepthModelOptions(model="ideal")
        self._depth_rng = np.random.default_rng(0)
        self._calibration = draw_calibration(self._depth_model, self._depth_rng)

    def set_depth_model(self, options: DepthModelOptions, seed: int) -> None:
        """Use the ``options`` depth error model from now on, its noise seeded by ``seed`` (with
        the camera's name, so two cameras of a scene draw different noise). Called once, when
        the scene is built: the camera's calibration errors are drawn here."""
        self._depth_model = options
        name_key = int.from_bytes(self._name.encode()[:8].ljust(8, b"\0"), "little")
        self._depth_rng = np.random.default_rng([seed, name_key])
        self._calibration = draw_calibration(options, self._depth_rng)

    @property
    def calibration(self) -> Calibration:
        """This camera's calibration errors (true state; for tests and metrics)."""
        return self._calibration

    @property
    def depth_model(self) -> DepthModelOptions:
        """The depth error model of this camera's images."""
        return self._depth_model

    @property
    def name(self) -> str:
        """Camera name."""
        return self._name

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """Pinhole intrinsics."""
        return self._intr

    def pose(self) -> np.ndarray:
        """``T_world_camera`` of the optical frame (x right, y down, z forward), as calibrated
        (with the depth model's extrinsic error; ``rendered_pose`` is the true one)."""
        T = self._pose()
        if self._depth_model.model == "ideal":
            return T
        return T @ self._calibration.T_true_reported

    def rendered_pose(self) -> np.ndarray:
        """The optical-frame pose the renderer uses (true state; for tests and metrics)."""
        mujoco.mj_kinematics(self._pool.model, self._data)
        mujoco.mj_camlight(self._pool.model, self._data)
        T = np.eye(4)
        T[:3, :3] = self._data.cam_xmat[self._cam].reshape(3, 3) @ MJCAM_FROM_OPTICAL
        T[:3, 3] = self._data.cam_xpos[self._cam]
        return T

    def snapshot(self, depth: bool = True) -> CameraSnapshot:
        """Copy what an image of now depends on (microseconds); render it later, anywhere
        (``render``, or ``render_region`` for a rectangle of a colour image)."""
        m, d = self._pool.model, self._data
        t = float(d.time)
        std = self._faults.options.noise.depth_std_m
        return CameraSnapshot(
            camera=self,
            stamp_s=t,
            depth=depth,
            dropped=self._faults.dropped(self._name, t),
            qpos=d.qpos.copy(),
            mocap_pos=d.mocap_pos.copy(),
            mocap_quat=d.mocap_quat.copy(),
            geom_rgba=m.geom_rgba.copy(),
            T_world_camera=self.pose(),
            noise=self._faults.spawn_rng() if depth and std > 0 else None,
            depth_noise=(
                np.random.default_rng(int(self._depth_rng.integers(2**63)))
                if depth and self._depth_model.model != "ideal"
                else None
            ),
        )

    def warm(self) -> None:
        """Draw the current state once and discard it, on the calling thread: builds that
        thread's (or the render process's) renderer for this image size, so the first real
        capture does not. Draws nothing from the camera's noise generators (images after it are
        the ones they would have been)."""
        m, d = self._pool.model, self._data
        w, h = self._intr.width_px, self._intr.height_px
        self._pool.draw(
            self._cam, w, h, True, d.qpos.copy(), d.mocap_pos.copy(), d.mocap_quat.copy(),
            m.geom_rgba.copy(),
        )  # fmt: skip

    def capture(self, depth: bool = True) -> RGBDFrame:
        """Render one frame now (black with zero depth while the camera has dropped out)."""
        return self.snapshot(depth).render()

    def _render(self, snap: CameraSnapshot, region_px: PixelRegion | None = None) -> RGBDFrame:
        w, h = self._intr.width_px, self._intr.height_px
        if region_px is not None and snap.depth:
            raise DriverError(
                f"camera '{self._name}': a region of interest is drawn in colour only; take "
                "the snapshot with depth=False"
            )
        if snap.dropped:
            return RGBDFrame(
                stamp_s=snap.stamp_s,
                rgb=np.zeros((h, w, 3), dtype=np.uint8),
                depth_m=np.zeros((h, w), dtype=np.float32) if snap.depth else None,
                intrinsics=self._intr,
                T_world_camera=snap.T_world_camera,
            )
        rgb, z = self._pool.draw(
            self._cam,
            w,
            h,
            snap.depth,
            snap.qpos,
            snap.mocap_pos,
            snap.mocap_quat,
            snap.geom_rgba,
            region_px,
        )
        depth_m: np.ndarray | None = None
        if z is not None:
            z[~(z < self._far)] = 0.0
            if snap.depth_noise is not None:
                z = apply_depth_model(
                    z,
                    self._intr.K,
                    self._depth_model,
                    snap.depth_noise,
                    self._calibration.depth_scale,
                )
            if snap.noise is not None:
                valid = z > 0
                std = self._faults.options.noise.depth_std_m
                z[valid] += snap.noise.normal(0.0, std, int(valid.sum())).astype(np.float32)
            depth_m = z
        return RGBDFrame(
            stamp_s=snap.stamp_s,
            rgb=rgb,
            depth_m=depth_m,
            intrinsics=self._intr,
            T_world_camera=snap.T_world_camera,
        )


@dataclass(frozen=True)
class CameraSnapshot:
    """The state one image shows, copied at ``stamp_s``; ``render`` draws it on any thread.

    Attributes:
        camera: the camera it belongs to.
        stamp_s: simulated time of the snapshot [s] (the frame's stamp).
        depth: whether the frame has a depth image.
        dropped: the camera had dropped out (the frame is black, depth 0).
        qpos: joint positions of the whole model [rad, m], shape (nq,).
        mocap_pos: mocap body positions [m], shape (nmocap, 3).
        mocap_quat: mocap body orientations (w, x, y, z), shape (nmocap, 4).
        geom_rgba: geom colours (faults switch occluders on by their alpha), shape (ngeom, 4).
        T_world_camera: optical-frame pose at the snapshot (4x4) [m].
        noise: the fault options' Gaussian depth noise generator of this image, or None.
        depth_noise: the depth error model's generator of this image, or None (ideal depth).
    """

    camera: MujocoCamera
    stamp_s: float
    depth: bool
    dropped: bool
    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    geom_rgba: np.ndarray
    T_world_camera: np.ndarray
    noise: np.random.Generator | None
    depth_noise: np.random.Generator | None = None

    def render(self) -> RGBDFrame:
        """The frame of the snapshot, rendered on the calling thread."""
        return self.camera._render(self)

    def render_region(self, region_px: PixelRegion) -> RGBDFrame:
        """The colour frame of the snapshot with only ``region_px`` (u0, v0, u1, v1) [px] drawn
        and 0 elsewhere (``draw_region``), on the calling thread.

        Raises:
            DriverError: a snapshot with depth, or a region outside the image.
        """
        return self.camera._render(self, region_px)
