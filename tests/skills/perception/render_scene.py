"""Small MuJoCo scenes for perception tests: a table, objects, a fixed RGB-D camera.

``SimCamera`` is the driver's ``MujocoCamera`` (CPU rendering, shadows off, optical frame x right,
y down, z forward, linear depth [m] with 0 where invalid, Gaussian depth noise from the fault
options) on a test scene, plus what a test needs beyond the driver: colour noise and random
depth dropout.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from drivers.interfaces import RGBDFrame
from drivers.mujoco.assembly import look_at
from drivers.mujoco.camera import (
    MJCAM_FROM_OPTICAL,
    MujocoCamera,
    RendererPool,
    intrinsics_from_fovy,
)
from drivers.mujoco.faults import FaultInjector, FaultOptions, NoiseOptions


def base_spec(table_top_z_m: float | None = 0.75, table_size_m: float = 1.6) -> mujoco.MjSpec:
    """An empty scene with a light, a grey floor and optionally a table whose top is at z."""
    spec = mujoco.MjSpec()
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.4, 0.4, 0.4]
    spec.visual.map.znear = 0.01
    spec.visual.quality.offsamples = 0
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


def add_camera(
    spec: mujoco.MjSpec, name: str, eye: np.ndarray, target: np.ndarray, fovy_deg: float = 58.0
) -> None:
    """A fixed camera at ``eye`` looking at ``target`` [m] (image x horizontal)."""
    R = look_at(eye, target)[:3, :3] @ MJCAM_FROM_OPTICAL
    spec.worldbody.add_camera(name=name, pos=list(eye), xyaxes=[*R[:, 0], *R[:, 1]], fovy=fovy_deg)


class SimCamera(MujocoCamera):
    """A fixed camera of a test scene with optional colour noise and depth dropout.

    Args:
        model: the compiled scene.
        data: its data (after ``mj_forward``).
        name: camera name in the scene.
        width_px: image width [px].
        height_px: image height [px].
        rgb_noise: standard deviation of the colour noise [8-bit levels].
        depth_noise_m: standard deviation of the depth noise on valid pixels [m].
        dropout: probability that a depth pixel reads 0 (invalid).
        seed: seed of both noise streams.
        pool: renderers to share with the scene's other cameras (creating one costs about
            0.1 s on the CPU); None: the camera makes and closes its own.
    """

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
        pool: RendererPool | None = None,
    ) -> None:
        cam_id = model.camera(name).id
        self._own_pool = pool is None
        faults = FaultOptions(noise=NoiseOptions(depth_std_m=depth_noise_m))
        super().__init__(
            name,
            data,
            cam_id,
            intrinsics_from_fovy(width_px, height_px, float(model.cam_fovy[cam_id])),
            far_m=0.99 * model.vis.map.zfar * model.stat.extent,
            pool=RendererPool(model) if pool is None else pool,
            pose=self.rendered_pose,
            faults=FaultInjector(model, data, faults, np.random.default_rng([seed, 1]), 1e-3),
        )
        self._rgb_noise, self._dropout = rgb_noise, dropout
        self._rng = np.random.default_rng(seed)

    def capture(self, depth: bool = True) -> RGBDFrame:
        """Render one frame, then add the colour noise and the depth dropout."""
        frame = super().capture(depth)
        rgb, depth_m = frame.rgb, frame.depth_m
        if self._rgb_noise > 0:
            noisy = rgb + self._rng.normal(0.0, self._rgb_noise, rgb.shape)
            rgb = np.clip(noisy, 0, 255).astype(np.uint8)
        if depth_m is not None and self._dropout > 0:
            depth_m = depth_m.copy()
            depth_m[self._rng.random(depth_m.shape) < self._dropout] = 0.0
        return dataclasses.replace(frame, rgb=rgb, depth_m=depth_m)

    def close(self) -> None:
        """Release the renderers' GL contexts, unless the pool is shared."""
        if self._own_pool:
            self._pool.close()


def compile_scene(spec: mujoco.MjSpec) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile and run forward kinematics once."""
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def place_mocap_body(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    name: str,
    pos_m: Sequence[float] | np.ndarray,
    quat: Sequence[float] | np.ndarray,
) -> None:
    """Move the mocap body ``name`` to ``pos_m`` [m] and ``quat`` (w, x, y, z), then run FK.

    One compiled scene (and one renderer) then serves many object poses.
    """
    mocap = model.body_mocapid[model.body(name).id]
    if mocap < 0:
        raise ValueError(f"body {name!r} is not a mocap body")
    data.mocap_pos[mocap] = pos_m
    data.mocap_quat[mocap] = quat
    mujoco.mj_forward(model, data)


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
