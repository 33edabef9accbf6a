"""Small MuJoCo scenes for perception tests: a table, objects, a fixed RGB-D camera.

``SimCamera`` renders with MuJoCo's CPU renderer (shadows off, no multisampling) and returns
``RGBDFrame``s in the optical frame (x right, y down, z forward) with optional image noise,
depth noise and depth dropout. The depth of MuJoCo's ``Renderer`` is already linear z-depth
[m] along the optical axis (it undoes the OpenGL projection); pixels at the far clip become 0.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

import mujoco
import numpy as np

from drivers.interfaces import CameraIntrinsics, RGBDFrame

R_MJCAM_OPTICAL = np.diag([1.0, -1.0, -1.0])
"""MuJoCo cameras look along -z with y up; the optical frame looks along +z with y down."""


def base_spec(table_top_z_m: float | None = 0.75, table_size_m: float = 1.6) -> mujoco.MjSpec:
    """An empty scene with a light, a grey floor and optionally a table whose top is at z."""
    spec = mujoco.MjSpec()
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.4, 0.4, 0.4]
    spec.visual.map.znear = 0.01
    spec.worldbody.add_light(
        pos=[0.5, 0.5, 3.0], dir=[-0.2, -0.2, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1], rgba=[0.3, 0.3, 0.32, 1]
    )
    if table_top_z_m is not None:
        h = table_size_m / 2
        spec.worldbody.add_geom(
            name="table",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[h, h, table_top_z_m / 2],
            pos=[0, 0, table_top_z_m / 2],
            rgba=[0.45, 0.35, 0.25, 1],
        )
    return spec


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Optical-frame rotation (z towards ``target``, x horizontal, y down) at ``eye``."""
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def add_camera(
    spec: mujoco.MjSpec, name: str, eye: np.ndarray, target: np.ndarray, fovy_deg: float = 58.0
) -> None:
    """A fixed camera at ``eye`` looking at ``target`` [m]."""
    R = look_at(eye, target) @ R_MJCAM_OPTICAL
    spec.worldbody.add_camera(name=name, pos=list(eye), xyaxes=[*R[:, 0], *R[:, 1]], fovy=fovy_deg)


class SimCamera:
    """A fixed MuJoCo camera as a ``drivers.interfaces.Camera`` (renders on ``capture``)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        name: str,
        width_px: int = 640,
        height_px: int = 480,
        rgb_noise: float = 0.0,
        depth_noise_m: float = 0.0,
        dropout: float = 0.0,
        seed: int = 0,
    ) -> None:
        self._model, self._data, self._name = model, data, name
        self._cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
        model.vis.quality.offsamples = 0
        self._renderer = mujoco.Renderer(model, height_px, width_px)
        fy = 0.5 * height_px / np.tan(np.deg2rad(model.cam_fovy[self._cam_id]) / 2)
        K = np.array([[fy, 0, (width_px - 1) / 2], [0, fy, (height_px - 1) / 2], [0, 0, 1]])
        self._intrinsics = CameraIntrinsics(width_px, height_px, K)
        self._rgb_noise, self._depth_noise, self._dropout = rgb_noise, depth_noise_m, dropout
        self._rng = np.random.default_rng(seed)

    @property
    def name(self) -> str:
        return self._name

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def pose(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self._data.cam_xmat[self._cam_id].reshape(3, 3) @ R_MJCAM_OPTICAL
        T[:3, 3] = self._data.cam_xpos[self._cam_id]
        return T

    def capture(self, depth: bool = True) -> RGBDFrame:
        r = self._renderer
        r.update_scene(self._data, camera=self._name)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        rgb = r.render().copy()
        if self._rgb_noise > 0:
            noisy = rgb + self._rng.normal(0.0, self._rgb_noise, rgb.shape)
            rgb = np.clip(noisy, 0, 255).astype(np.uint8)
        depth_m = None
        if depth:
            r.enable_depth_rendering()
            r.update_scene(self._data, camera=self._name)
            d = r.render().astype(np.float32)
            r.disable_depth_rendering()
            far = self._model.vis.map.zfar * self._model.stat.extent
            d[d >= 0.99 * far] = 0.0
            if self._depth_noise > 0:
                d += self._rng.normal(0.0, self._depth_noise, d.shape).astype(np.float32) * (d > 0)
            if self._dropout > 0:
                d[self._rng.random(d.shape) < self._dropout] = 0.0
            depth_m = d
        return RGBDFrame(self._data.time, rgb, depth_m, self._intrinsics, self.pose())

    def close(self) -> None:
        self._renderer.close()


def compile_scene(spec: mujoco.MjSpec) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile and run forward kinematics once."""
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def body_pose(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    """Ground-truth ``T_world_body``."""
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    T = np.eye(4)
    T[:3, :3] = data.xmat[i].reshape(3, 3)
    T[:3, 3] = data.xpos[i]
    return T


def rotation_angle_rad(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle of the rotation between two orientations [rad]."""
    c = (np.trace(R_a.T @ R_b) - 1) / 2
    return float(np.arccos(np.clip(c, -1.0, 1.0)))
