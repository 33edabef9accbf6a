"""MuJoCo RGB-D cameras: offscreen rendering on the CPU, intrinsics and the optical-frame pose.

Images come from ``mujoco.Renderer`` (one per image size, shared by the cameras of a world) with
shadows off and no multisampling, which makes osmesa rendering about 20x faster (FIELD_NOTES).
Depth is the distance along the optical axis in metres (``float32``); pixels beyond the camera's
range or on the background read 0 (invalid), as on an RGB-D sensor. The optical frame is the
OpenCV one (x right, y down, z forward); a MuJoCo camera looks along its -z with y up, so
``R_world_optical = R_world_mjcam @ diag(1, -1, -1)``. MuJoCo renders a pinhole image whose
optical axis passes through the image centre: ``fx = fy = (H / 2) / tan(fovy / 2)``,
``cx = (W - 1) / 2``, ``cy = (H - 1) / 2`` (pixel centres at integer coordinates).
"""

from __future__ import annotations

import atexit
import os
from collections.abc import Callable

import mujoco
import numpy as np

from ambidex.errors import DriverError
from drivers.interfaces import CameraIntrinsics, RGBDFrame
from drivers.mujoco.faults import FaultInjector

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


class RendererPool:
    """One offscreen renderer per image size for a model (created on first use)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self._model = model
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}

    @property
    def model(self) -> mujoco.MjModel:
        """The model rendered."""
        return self._model

    def get(self, width_px: int, height_px: int) -> mujoco.Renderer:
        """The renderer for ``width_px`` x ``height_px`` images."""
        key = (width_px, height_px)
        if key not in self._renderers:
            _headless_backend()
            try:
                r = mujoco.Renderer(self._model, height=height_px, width=width_px)
            except Exception as e:  # the GL backends raise assorted errors
                raise DriverError(
                    f"cannot create a {width_px}x{height_px} MuJoCo renderer (MUJOCO_GL="
                    f"{os.environ.get('MUJOCO_GL')!r}; headless rendering needs Debian "
                    f"libosmesa6): {e}"
                ) from e
            if not self._renderers:
                atexit.register(self.close)  # GL contexts must go before the interpreter does
            r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            self._renderers[key] = r
        return self._renderers[key]

    def close(self) -> None:
        """Release every renderer's GL context."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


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

    @property
    def name(self) -> str:
        """Camera name."""
        return self._name

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """Pinhole intrinsics."""
        return self._intr

    def pose(self) -> np.ndarray:
        """``T_world_camera`` of the optical frame (x right, y down, z forward)."""
        return self._pose()

    def rendered_pose(self) -> np.ndarray:
        """The optical-frame pose the renderer uses (true state; for tests and metrics)."""
        mujoco.mj_kinematics(self._pool.model, self._data)
        mujoco.mj_camlight(self._pool.model, self._data)
        T = np.eye(4)
        T[:3, :3] = self._data.cam_xmat[self._cam].reshape(3, 3) @ MJCAM_FROM_OPTICAL
        T[:3, 3] = self._data.cam_xpos[self._cam]
        return T

    def capture(self, depth: bool = True) -> RGBDFrame:
        """Render one frame now (black with zero depth while the camera has dropped out)."""
        w, h = self._intr.width_px, self._intr.height_px
        t = float(self._data.time)
        if self._faults.dropped(self._name, t):
            return RGBDFrame(
                stamp_s=t,
                rgb=np.zeros((h, w, 3), dtype=np.uint8),
                depth_m=np.zeros((h, w), dtype=np.float32) if depth else None,
                intrinsics=self._intr,
                T_world_camera=self.pose(),
            )
        r = self._pool.get(w, h)
        # mj_step leaves positions of the state before its last integration: bring them (and the
        # cameras) up to qpos so the image shows the present; this does not change the dynamics.
        mujoco.mj_kinematics(self._pool.model, self._data)
        mujoco.mj_camlight(self._pool.model, self._data)
        r.update_scene(self._data, camera=self._cam)
        rgb = r.render().copy()
        depth_m: np.ndarray | None = None
        if depth:
            r.enable_depth_rendering()
            z = r.render().astype(np.float32)  # same scene as the colour image
            r.disable_depth_rendering()
            z[~(z < self._far)] = 0.0
            std = self._faults.options.noise.depth_std_m
            if std > 0:
                valid = z > 0
                z[valid] = self._faults.noisy(z[valid], std).astype(np.float32)
            depth_m = z
        return RGBDFrame(
            stamp_s=t, rgb=rgb, depth_m=depth_m, intrinsics=self._intr, T_world_camera=self.pose()
        )
