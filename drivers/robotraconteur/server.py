"""Serve a MuJoCo world as standard Robot Raconteur services (``ambidex serve``).

:class:`RRWorldServer` builds, on its own Robot Raconteur node (name ``ambidex_<scene>``, the
companion's standard service definitions registered, TCP transport listening on 127.0.0.1 only):

- ``robot``: the world's JointIO as ``com.robotraconteur.robotics.robot.Robot``
  (``drivers.robotraconteur.service_robot``; ``robot_info`` from ``robot_info.py``);
- ``camera_<name>`` / ``camera_<name>_depth``: each camera as ``com.robotraconteur.imaging.Camera``
  (``service_camera.py``);
- ``ft_<name>``: each wrist F/T sensor as ``com.robotraconteur.sensor.WrenchSensor``
  (``service_sensor.py``);

and runs the world's physics on wall time (``wall_clock_loop.py``). Grippers are not served:
the shipped worlds' grippers are rigid palms (``open``/``close`` do nothing), which the standard
``Tool`` (a commanded open/close or position device) does not describe.

Every service is at ``rr+tcp://127.0.0.1:PORT?service=NAME`` (:attr:`RRWorldServer.urls`).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from types import FrameType
from typing import Any

import numpy as np
import RobotRaconteur as RR  # noqa: N817 - the library's own spelling
from RobotRaconteurCompanion.InfoParser import InfoParser
from RobotRaconteurCompanion.StdRobDef import RegisterStdRobDefServiceTypes

from ambidex.errors import AmbidexError, ConfigError, DriverError
from ambidex.session import DEFAULT_DEADMAN_S
from drivers.interfaces import World
from drivers.mujoco.camera import MujocoCamera
from drivers.mujoco.world import MujocoWorld
from drivers.robotraconteur.robot_info import joint_limits_by_name, robot_info_dict
from drivers.robotraconteur.service_camera import CameraService
from drivers.robotraconteur.service_robot import CAPABILITIES, RobotService, check_joint_io
from drivers.robotraconteur.service_sensor import WrenchSensorService
from drivers.robotraconteur.wall_clock_loop import ServoParticipant, WallClockLoop

HOST = "127.0.0.1"
"""The only interface the transport listens on."""

ROBOT_TYPE = "com.robotraconteur.robotics.robot.Robot"
CAMERA_TYPE = "com.robotraconteur.imaging.Camera"
WRENCH_TYPE = "com.robotraconteur.sensor.WrenchSensor"

EXIT_OK = 0
EXIT_RUNTIME = 1


def service_url(port: int, service: str) -> str:
    """``rr+tcp://127.0.0.1:PORT?service=NAME``."""
    return f"rr+tcp://{HOST}:{port}?service={service}"


class RRWorldServer:
    """A MuJoCo world's robot, cameras and F/T sensors on a Robot Raconteur node (context manager).

    Args:
        world: the built world (the server runs its physics; nothing else may advance it).
        scene: the scene name (node name ``ambidex_<scene>``).
        port: TCP port on 127.0.0.1 (0: any free port; see :attr:`port`).

    Raises:
        ConfigError: the world's drive cannot take position and velocity commands, or the
            port cannot be listened on.
    """

    def __init__(self, world: MujocoWorld, scene: str, port: int) -> None:
        if not 0 <= port <= 65535:
            raise ConfigError(f"--port: {port} is not a TCP port (0-65535)")
        try:
            check_joint_io(world.io)
        except AmbidexError as e:
            raise ConfigError(f"scene {scene}: {e}") from e
        self.world = world
        self.scene = scene
        self._requested_port = port
        self.lock = threading.Lock()
        self.node = RR.RobotRaconteurNode()
        self.node.SetNodeName(f"ambidex_{scene}")
        self.node.Init()
        RegisterStdRobDefServiceTypes(self.node)
        self.services: dict[str, Any] = {}
        self._types: dict[str, str] = {}
        self._build_services()
        self.loop = WallClockLoop(world.io, world.now_s, self._participants, self.lock)
        self.robot.skipped_periods = lambda: self.loop.overruns
        self._transport: RR.TcpTransport | None = None
        self.port = port

    def _build_services(self) -> None:
        world, node = self.world, self.node
        io = world.io
        rf = world.robot_file
        arms = world.robot.arms
        limits = joint_limits_by_name({n: (a.joint_names, a.limits) for n, a in arms.items()})
        home = dict(zip(io.joint_names, np.asarray(io.read().q, dtype=float), strict=True))
        info_dict = robot_info_dict(
            world.model, rf, io.joint_names, limits, home, CAPABILITIES,
            f"ambidex_{self.scene}_robot",
        )  # fmt: skip
        robot_info = InfoParser(node).ParseInfoDict(
            info_dict, "com.robotraconteur.robotics.robot.RobotInfo"
        )
        robot_info.extended = {
            "servo_rate_hz": RR.VarValue(float(rf.servo_rate_hz), "double"),
            "command_mode": RR.VarValue(str(rf.command_mode.value), "string"),
        }
        flange_sites = [
            world.model.site(c["flange_identifier"]).id if "flange_identifier" in c else -1
            for c in info_dict["chains"]
        ]
        data = world.data

        identity = np.tile(np.eye(4), (len(flange_sites), 1, 1))

        def tcp_poses() -> np.ndarray:
            T = identity.copy()
            for k, sid in enumerate(flange_sites):
                if sid >= 0:
                    T[k, :3, :3] = data.site_xmat[sid].reshape(3, 3)
                    T[k, :3, 3] = data.site_xpos[sid]
            return T

        deadman = world.manager.deadman_s or DEFAULT_DEADMAN_S
        robot = RobotService(node, io, robot_info, self.lock, deadman, tcp_poses)
        self.robot = robot
        self._add("robot", ROBOT_TYPE, robot)
        participants: list[ServoParticipant] = [robot]
        for name, cam in world.robot.cameras.items():
            if not isinstance(cam, MujocoCamera):
                raise ConfigError(f"camera {name}: not a MuJoCo camera ({type(cam).__name__})")
            for depth, service in ((False, f"camera_{name}"), (True, f"camera_{name}_depth")):
                self._add(service, CAMERA_TYPE, CameraService(node, cam, self.lock, depth, service))
        for name, spec in rf.ft_sensors.items():
            sensor = WrenchSensorService(node, name, spec.frame, rf.servo_rate_hz, f"ft_{name}")
            self._add(f"ft_{name}", WRENCH_TYPE, sensor)
            participants.append(sensor)
        self._participants = participants

    def _add(self, name: str, type_name: str, obj: Any) -> None:
        self.services[name] = obj
        self._types[name] = type_name

    @property
    def urls(self) -> dict[str, str]:
        """Service name -> ``rr+tcp://127.0.0.1:PORT?service=NAME``."""
        return {name: service_url(self.port, name) for name in self.services}

    def start(self) -> None:
        """Listen on 127.0.0.1:PORT, register every service, start the physics thread, and
        (with ``render: process``) draw every camera once so the render process runs before a
        client asks (``MujocoWorld.warm_cameras``: no noise drawn).

        Raises:
            ConfigError: the port cannot be listened on.
        """
        transport = RR.TcpTransport(self.node)
        try:
            transport.StartServer(self._requested_port, True)  # localhost only
        except Exception as e:
            raise ConfigError(
                f"--port {self._requested_port}: cannot listen on {HOST} ({e}); pick a free port"
            ) from e
        self.node.RegisterTransport(transport)
        self._transport = transport
        # the physics thread must get the GIL back within a fraction of a servo period when a
        # Robot Raconteur thread runs Python (the default switch interval is 5 ms)
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.1 * self.world.servo_dt_s))
        self.port = int(transport.GetListenPort())
        for name, obj in self.services.items():
            self.node.RegisterService(name, self._types[name], obj)
        self.loop.start()
        if self.world.options.get("render") == "process":
            # the render process takes seconds to start (longer than a client's request timeout
            # on a loaded machine): start it and draw every camera now, so the services are
            # ready when announced. Unlocked: the images are discarded, so a state copied while
            # the physics thread steps cannot matter. An error is left for the first
            # capture_frame to report.
            with contextlib.suppress(DriverError):
                self.world.warm_cameras()

    def close(self) -> None:
        """Stop the physics thread, shut the node down (clients see the connection close),
        close the world (renderers, render process)."""
        self.loop.stop()
        self.node.Shutdown()
        self.world.close()

    def __enter__(self) -> RRWorldServer:
        try:
            self.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def serve_world(world: World, scene: str, port: int | None) -> int:
    """Serve a built world until SIGINT/SIGTERM (``ambidex serve SCENE --protocol robotraconteur``).

    Prints one line ``serving robotraconteur URL URL ...`` (one URL per service) once every
    service answers. Exit 0 on a signal, 1 when the physics thread died (its error on stderr).
    The world is closed on return.

    Raises:
        ConfigError: no or a bad port, or a world that is not a MuJoCo world (``ambidex``
            exits 2).
    """
    if port is None or not isinstance(world, MujocoWorld):
        world.close()
        if port is None:
            raise ConfigError("--protocol robotraconteur needs --port PORT (on 127.0.0.1)")
        raise ConfigError(f"scene '{scene}' is not a MuJoCo world; it cannot be served")
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        server = RRWorldServer(world, scene, port)
    except BaseException:
        world.close()
        raise
    with server:
        print("serving robotraconteur " + " ".join(server.urls.values()), flush=True)
        while not stop.wait(0.2):
            if not server.loop.alive():
                break
    loop = server.loop
    print(
        f"robotraconteur world {scene} stopped after {loop.periods} servo periods "
        f"({loop.overruns} skipped)",
        file=sys.stderr,
    )
    if loop.error is not None:
        print(f"the physics thread failed: {loop.error}", file=sys.stderr)
        return EXIT_RUNTIME
    return EXIT_OK
