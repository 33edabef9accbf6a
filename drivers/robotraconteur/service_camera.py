"""A MuJoCo camera of the served world as a standard ``com.robotraconteur.imaging.Camera``.

Each camera of the robot file is served twice: ``camera_<name>`` whose ``capture_frame`` returns
the colour image (``rgb888``, H x W x 3, row-major, the ``com.robotraconteur.image.Image`` of the
standard) and ``camera_<name>_depth`` whose ``capture_frame`` returns the depth image
(``depth_f32``: distance along the optical axis [m], 0 where invalid). Frames are still captures
(capability ``still``); no streaming or triggering.

A capture takes the camera's snapshot with the world lock held (microseconds: joint positions,
the camera pose...) and renders it outside the lock (in the world's render process by default,
``drivers.mujoco.render_process``), so rendering never stalls the physics thread. The image
shows the world at the snapshot; its header carries the capture's wall time and a frame counter.

``camera_info.calibration``: ``image_size`` [px], ``K`` [px] (OpenCV optical frame: x right,
y down, z forward), zero plumb-bob distortion, and ``camera_pose``: ``T_world_optical`` as a
``NamedPose`` (parent ``world``, frame ``<name>_optical``) **at the time camera_info is read** (a
wrist camera moves with the arm; read it next to the frame).
"""

from __future__ import annotations

import threading
from typing import Any

import mujoco
import numpy as np
import RobotRaconteur as RR  # noqa: N817 - the library's own spelling
from RobotRaconteurCompanion.InfoParser import InfoParser
from RobotRaconteurCompanion.Util.ImageUtil import ImageUtil
from RobotRaconteurCompanion.Util.SensorDataUtil import SensorDataUtil

from ambidex.errors import DriverError
from drivers.mujoco.camera import MujocoCamera


def pose_dict(T: np.ndarray) -> dict[str, dict[str, float]]:
    """A 4x4 homogeneous transform as an info-file ``Pose`` dict (position [m], unit quaternion)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(T[:3, :3]).reshape(9))
    return {
        "orientation": {"w": float(q[0]), "x": float(q[1]), "y": float(q[2]), "z": float(q[3])},
        "position": {"x": float(T[0, 3]), "y": float(T[1, 3]), "z": float(T[2, 3])},
    }


class CameraService:
    """The Camera service object of one simulated camera (colour or depth).

    Args:
        node: the Robot Raconteur node (service types registered).
        camera: the world's camera.
        lock: the world lock (held while the snapshot is taken).
        depth: serve the depth image instead of the colour one.
        device_name: the device identifier's name (the service name).
    """

    def __init__(
        self,
        node: RR.RobotRaconteurNode,
        camera: MujocoCamera,
        lock: threading.Lock,
        depth: bool,
        device_name: str,
    ) -> None:
        self._node = node
        self._camera = camera
        self._lock = lock
        self._depth = depth
        self._parser = InfoParser(node)
        self._images = ImageUtil(node)
        self._headers = SensorDataUtil(node)
        self._device_info = self._parser.ParseInfoDict(
            {
                "device": device_name,
                "manufacturer": "ambidex",
                "model": "MuJoCo offscreen camera",
                "user_description": f"simulated {'depth' if depth else 'colour'} camera "
                f"{camera.name}",
                "implemented_types": ["com.robotraconteur.imaging.Camera"],
            },
            "com.robotraconteur.device.DeviceInfo",
        )
        self._caps = int(node.GetConstants("com.robotraconteur.imaging")["Capabilities"]["still"])
        self._frames = 0

    @property
    def device_info(self) -> Any:
        """Device identification."""
        return self._device_info

    @property
    def capabilities(self) -> int:
        """``still`` only."""
        return self._caps

    @property
    def camera_info(self) -> Any:
        """Intrinsics and the pose in the world now (see the module docstring)."""
        intr = self._camera.intrinsics
        with self._lock:
            T_world_optical = np.array(self._camera.pose())
        info = {
            "device_info": {
                "device": self._device_info.device.name,
                "implemented_types": ["com.robotraconteur.imaging.Camera"],
            },
            "calibration": {
                "image_size": {"width": float(intr.width_px), "height": float(intr.height_px)},
                "K": np.asarray(intr.K, dtype=float).tolist(),
                "distortion_info": {
                    k: float(v)
                    for k, v in zip(("k1", "k2", "p1", "p2", "k3"), intr.dist, strict=True)
                },
                "camera_pose": {
                    "parent_frame": "world",
                    "frame": f"{self._camera.name}_optical",
                    "pose": pose_dict(T_world_optical),
                },
            },
        }
        return self._parser.ParseInfoDict(info, "com.robotraconteur.imaging.camerainfo.CameraInfo")

    def capture_frame(self) -> Any:
        """Render one frame now: ``rgb888`` or ``depth_f32`` [m] (see the module docstring)."""
        with self._lock:
            snapshot = self._camera.snapshot(depth=self._depth)
        try:
            frame = snapshot.render()
        except DriverError as e:
            raise RR.OperationFailedException(f"camera {self._camera.name}: {e}") from e
        if self._depth:
            if frame.depth_m is None:
                raise RR.OperationFailedException(f"camera {self._camera.name}: no depth image")
            image = self._images.array_to_image(
                np.ascontiguousarray(frame.depth_m, dtype=np.float32), "depth_f32"
            )
        else:
            image = self._images.array_to_image(np.ascontiguousarray(frame.rgb), "rgb888")
        self._frames += 1
        image.image_info.data_header = self._headers.FillSensorDataHeader(
            self._device_info, self._frames
        )
        return image

    def _unsupported(self, what: str) -> None:
        raise RR.InvalidOperationException(
            f"camera {self._camera.name}: {what} is not supported; use capture_frame"
        )

    def capture_frame_compressed(self) -> Any:
        """Not supported (raises)."""
        self._unsupported("capture_frame_compressed")

    def trigger(self) -> None:
        """Not supported (raises)."""
        self._unsupported("trigger")

    def start_streaming(self) -> None:
        """Not supported (raises)."""
        self._unsupported("start_streaming")

    def stop_streaming(self) -> None:
        """Not supported (raises)."""
        self._unsupported("stop_streaming")
