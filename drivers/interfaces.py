"""Driver interfaces: arm, gripper, camera, clock, operator-signal sources, robot and world.

Each interface is a small protocol. A robot is a named set of them described by a robot file;
trees name arms, grippers and cameras by those names, never by simulator ids. All poses are 4x4
homogeneous matrices ``T_world_<frame>`` in metres; all times are seconds on the run's clock.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, Self, runtime_checkable

import numpy as np

from ambidex.events import EventSource
from ambidex.frozen import fast_init
from ambidex.servo import CommandMode
from ambidex.session import ControllerHandle, ControllerSpec, MonitorHandle, MonitorSpec

if TYPE_CHECKING:
    from skills.kinematics.model import RobotModel


@dataclass(frozen=True)
class JointLimits:
    """Joint limits of a joint group, each array of shape (n,).

    Attributes:
        q_min: lower position limits [rad].
        q_max: upper position limits [rad].
        dq_max: velocity limits [rad/s].
        tau_max: torque limits [N m].
    """

    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray
    tau_max: np.ndarray


@dataclass(frozen=True)
class ArmState:
    """Measured state of a joint group.

    Attributes:
        stamp_s: time of the measurement [s].
        q: joint positions [rad], shape (n,).
        dq: joint velocities [rad/s], shape (n,).
        tau_measured: measured joint torques [N m], shape (n,).
    """

    stamp_s: float
    q: np.ndarray
    dq: np.ndarray
    tau_measured: np.ndarray


@fast_init  # built once per servo step
@dataclass(frozen=True)
class Measurement:
    """One sample of a JointIO's joints and sensors, taken at ``stamp_s``.

    Arrays are in the JointIO's ``joint_names`` order; a driver hands them out read-only or as
    fresh copies (the servo manager slices them for each session and never writes them).

    Attributes:
        stamp_s: time the sample was taken, on the run's clock [s] (the servo manager's clock).
        q: joint positions [rad or m], shape (n,).
        dq: joint velocities [rad/s or m/s], shape (n,).
        tau: measured joint torques [N m], gravity compensation included where the drive adds
            it (commanded torques where the hardware measures none), shape (n,).
        tau_commanded: the torque the drive applied on the previous period [N m], shape (n,).
        wrenches: F/T sensor name -> wrench (6,) = (force [N], torque [N m]) in world axes at
            the sensor origin, for the sensors that gave a valid reading.
        valid: every F/T sensor of the JointIO -> whether its reading is valid in this sample
            (False: dropped out, absent from ``wrenches``).
    """

    stamp_s: float
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    tau_commanded: np.ndarray
    wrenches: dict[str, np.ndarray] = field(default_factory=dict)
    valid: Mapping[str, bool] = field(default_factory=dict)

    @property
    def missing(self) -> tuple[str, ...]:
        """F/T sensors without a valid reading in this sample."""
        return tuple(name for name, ok in self.valid.items() if not ok)


class JointIO(Protocol):
    """The hardware side of a robot's joints: it only reads and writes, inside a lifecycle.

    Modelled on ros2_control's hardware interface. ``configure`` (unconfigured -> inactive:
    connect, read the first sample), ``activate`` (inactive -> active: writes are executed),
    ``deactivate`` (active -> inactive: the hardware holds on its own, brakes or drive hold),
    ``estop`` (any -> estop: stop now and hold on its own; only ``reset_fault`` leaves it) and
    ``reset_fault`` (fault or estop -> inactive). ``write`` outside ``active`` (or while
    ``fault()`` reports one) raises; the hardware then holds where it is by itself. Nothing above
    a JointIO knows what realises it (MuJoCo, a vendor SDK, a network link).

    A simulated JointIO advances its physics outside this protocol (the world does), so the
    servo manager's ``step`` is exactly one read, the controllers, and one write.
    """

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every joint, in the order of the measurement and command arrays."""

    @property
    def ft_sensors(self) -> tuple[str, ...]:
        """Names of the F/T sensors (keys of ``Measurement.valid``)."""

    @property
    def supported_modes(self) -> frozenset[CommandMode]:
        """Command modes ``write`` accepts."""

    @property
    def dt_s(self) -> float:
        """Servo period [s]: ``read``/``write`` are meant to run once per period."""

    @property
    def lifecycle(self) -> str:
        """``unconfigured``, ``inactive``, ``active`` or ``estop`` (``fault()`` is separate)."""

    def read(self) -> Measurement:
        """The latest sample (the same record until the hardware takes a new one)."""

    def write(self, modes: Sequence[CommandMode], values: np.ndarray) -> None:
        """Command every joint for the next period: ``modes[k]`` says how ``values[k]`` is meant
        (position [rad], velocity [rad/s] or torque [N m] on top of gravity compensation).

        ``modes`` is one mode per joint (a tuple the caller reuses while it does not change, so
        a driver may cache its conversion by identity).

        Raises:
            DriverError: not active, in fault, an unsupported mode, or wrong shapes.
        """

    def fault(self) -> str | None:
        """Why the hardware is in fault (a sentence), or None."""

    def configure(self) -> None:
        """unconfigured -> inactive (idempotent from inactive)."""

    def activate(self) -> None:
        """inactive -> active.

        Raises:
            DriverError: not configured, in estop or in fault.
        """

    def deactivate(self) -> None:
        """active -> inactive (the hardware holds where it is)."""

    def estop(self) -> None:
        """Emergency stop from any state: hold where it is, refuse writes until reset."""

    def reset_fault(self) -> None:
        """fault or estop -> inactive (the fault is cleared)."""


class Arm(Protocol):
    """A named group of joints commanded together at one servo rate.

    An arm may carry named frames by role: ``gripper`` (palm or tool centre point), ``tip``,
    ``camera``, ``ft`` (force/torque sensor). Joint groups that span several arms (system A's
    torso joint plus both arms) are arms too, declared as groups in the robot file.
    """

    @property
    def name(self) -> str: ...
    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def limits(self) -> JointLimits: ...
    @property
    def mode(self) -> CommandMode: ...
    @property
    def servo_rate_hz(self) -> float: ...
    @property
    def frames(self) -> Mapping[str, str]:
        """Frame name by role (``gripper``, ``tip``, ``camera``, ``ft``)."""

    @property
    def home(self) -> np.ndarray:
        """Home configuration from the robot file [rad] (read-only)."""

    def state(self) -> ArmState:
        """The latest measured joint state."""

    def wrench(self) -> np.ndarray | None:
        """Wrist wrench (force [N], torque [N m]) in the world frame, or None without a sensor."""

    def frame_pose(self, frame: str) -> np.ndarray:
        """Pose ``T_world_frame`` of a named frame at the measured configuration."""

    def open_session(self, spec: ControllerSpec) -> ControllerHandle:
        """Open a controller session on this group from the next servo step.

        A session on joints that another session drives replaces that session for the
        overlapping joints (it reports ``replaced``; its other joints hold where they are).

        Raises:
            SessionError: unknown kind, invalid parameters, a command mode the hardware cannot
                execute, a frame the arm lacks, or the manager is not active.
        """

    def attach_monitor(self, spec: MonitorSpec) -> MonitorHandle:
        """Evaluate ``spec`` at servo rate on whatever sessions drive this group's joints.

        Raises:
            SessionError: the monitor cannot be evaluated on this arm at all (e.g. a slip
                monitor on an arm with no force sensing), naming what is missing.
        """

    def hold(self) -> ControllerHandle:
        """Safe state: hold the current measured position (zero velocity, gravity compensated).

        Opens a ``hold`` session on the group and returns its handle.
        """

    def command_position(self, q: np.ndarray) -> ControllerHandle:
        """Track a constant joint position setpoint [rad] (a ``constant`` session).

        Raises:
            SessionError: wrong size, not finite, or outside the limits.
        """

    def command_velocity(self, dq: np.ndarray) -> ControllerHandle:
        """Track a constant joint velocity [rad/s] (a ``constant`` session)."""

    def command_torque(self, tau: np.ndarray) -> ControllerHandle:
        """Apply a constant joint torque [N m] (torque-controlled robots only).

        Raises:
            SessionError: the hardware takes no torque commands.
        """


@dataclass(frozen=True)
class GripperState:
    """State of a gripper or multi-finger hand.

    Attributes:
        stamp_s: time of the measurement [s].
        q: finger joint positions [rad or m], shape (m,).
        in_contact: whether any finger touches an object.
        contact_force_n: total normal contact force on the fingers [N].
    """

    stamp_s: float
    q: np.ndarray
    in_contact: bool
    contact_force_n: float


class Gripper(Protocol):
    """A gripper or multi-finger hand attached to an arm."""

    @property
    def name(self) -> str: ...
    @property
    def finger_joint_names(self) -> tuple[str, ...]: ...

    def open(self) -> None:
        """Move every finger to its open configuration."""

    def close(self) -> None:
        """Move every finger to its closed configuration (stops on contact)."""

    def move(self, q: np.ndarray) -> None:
        """Move the fingers to a configuration [rad or m]."""

    def state(self) -> GripperState: ...


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a camera.

    Attributes:
        width_px: image width [px].
        height_px: image height [px].
        K: 3x3 camera matrix [px] (optical frame: x right, y down, z forward).
        dist: distortion coefficients (OpenCV order), zeros for the simulation.
    """

    width_px: int
    height_px: int
    K: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))


@dataclass(frozen=True)
class RGBDFrame:
    """One camera capture.

    Attributes:
        stamp_s: capture time [s].
        rgb: uint8 image, shape (H, W, 3).
        depth_m: float32 depth along the optical axis [m], shape (H, W); 0 where invalid.
        intrinsics: the camera's intrinsics.
        T_world_camera: pose of the optical frame (x right, y down, z forward) in the world.
    """

    stamp_s: float
    rgb: np.ndarray
    depth_m: np.ndarray | None
    intrinsics: CameraIntrinsics
    T_world_camera: np.ndarray


class FrameSnapshot(Protocol):
    """What one camera image will show, copied when it was taken; render it on any thread."""

    @property
    def stamp_s(self) -> float:
        """Time of the snapshot (the frame's stamp) [s]."""

    def render(self) -> RGBDFrame:
        """The frame of the snapshot (on the calling thread; the state at the snapshot)."""


PixelRegion = tuple[int, int, int, int]
"""A rectangle of an image, (u0, v0, u1, v1) [px]: columns u0:u1, rows v0:v1 (ends excluded)."""


@runtime_checkable
class RegionSnapshot(Protocol):
    """A snapshot that can draw only a rectangle of its colour image (a region of interest),
    which costs a software renderer about the region's share of the frame (MuJoCo cameras)."""

    def render_region(self, region_px: PixelRegion) -> RGBDFrame:
        """The colour frame with only ``region_px`` drawn, 0 elsewhere (no depth)."""


class Camera(Protocol):
    """A fixed or arm-mounted RGB(-D) camera."""

    @property
    def name(self) -> str: ...
    @property
    def intrinsics(self) -> CameraIntrinsics: ...

    def pose(self) -> np.ndarray:
        """``T_world_camera`` of the optical frame now (from the arm's kinematics if mounted)."""

    def capture(self, depth: bool = True) -> RGBDFrame:
        """Render or read one frame."""

    def snapshot(self, depth: bool = True) -> FrameSnapshot:
        """Take a frame now and render (or decode) it later, off the tick; cheap to call."""


class Clock(Protocol):
    """The run's clock: simulated or wall time."""

    def now_s(self) -> float:
        """Current time [s]."""


@dataclass(frozen=True)
class SkeletonFrame:
    """One skeleton tracker frame in the operator's (tracker's) frame.

    Attributes:
        stamp_s: time [s].
        joints_m: canonical joint name -> position (3,) [m] in the tracker frame.
        confidence: canonical joint name -> confidence in [0, 1].
    """

    stamp_s: float
    joints_m: Mapping[str, np.ndarray]
    confidence: Mapping[str, float]


@dataclass(frozen=True)
class EmgChunk:
    """A block of multi-channel EMG samples.

    Attributes:
        stamp_s: time of the first sample [s].
        rate_hz: sampling rate [Hz].
        samples: raw EMG [V or mV, as the source says], shape (n_samples, n_channels).
        channels: channel names, e.g. ("flexor", "extensor").
    """

    stamp_s: float
    rate_hz: float
    samples: np.ndarray
    channels: tuple[str, ...]


class SkeletonSource(Protocol):
    """A stream of skeleton frames."""

    def read(self, now_s: float) -> Sequence[SkeletonFrame]:
        """Every frame produced since the last call, up to ``now_s`` [s], oldest first."""


class EmgSource(Protocol):
    """A stream of EMG samples."""

    def read(self, now_s: float) -> Sequence[EmgChunk]:
        """Every chunk produced since the last call, up to ``now_s`` [s], oldest first."""


class Robot(Protocol):
    """A named set of drivers described by a robot file."""

    @property
    def name(self) -> str: ...
    @property
    def arms(self) -> Mapping[str, Arm]:
        """Arms and joint groups by name (e.g. ``left``, ``right``, ``both``)."""

    @property
    def grippers(self) -> Mapping[str, Gripper]: ...
    @property
    def cameras(self) -> Mapping[str, Camera]: ...
    @property
    def model(self) -> RobotModel:
        """Pinocchio model of the whole robot, built from the same description as the scene."""


class GroundTruth(Protocol):
    """What only a simulator knows: true object poses. For metrics and tests, never to act or
    decide (``tests/test_layers.py`` keeps ``behaviours`` from reading it)."""

    @property
    def objects(self) -> tuple[str, ...]:
        """Names of the objects ``object_pose`` answers for."""

    def object_pose(self, name: str) -> np.ndarray:
        """Ground-truth ``T_world_object`` [m]."""


class World(Protocol):
    """What the runner advances between ticks: a robot plus its surroundings.

    ``advance`` runs the servo manager of every JointIO (each session once per servo
    period) and the physics in between, deterministically for a given seed.
    """

    @property
    def name(self) -> str: ...
    @property
    def robot(self) -> Robot: ...
    @property
    def skeleton(self) -> SkeletonSource | None: ...
    @property
    def emg(self) -> EmgSource | None: ...
    @property
    def event_sources(self) -> Sequence[EventSource]:
        """Sources the world contributes to the event bus (operator decoders, fault monitors)."""

    def now_s(self) -> float:
        """Simulated time [s]."""

    def advance(self, duration_s: float) -> None:
        """Advance servo loops and physics by ``duration_s`` [s] (whole servo periods)."""

    def keepalive(self) -> None:
        """The executive is alive (sent once per tick).

        The servo manager's watchdog freezes every session (arms hold, squeezes frozen) when no
        keep-alive arrived for its ``deadman_s`` (default 0.1 s), measured on the world's clock.
        """

    @property
    def ground_truth(self) -> GroundTruth | None:
        """Simulator ground truth, for metrics and tests only (None on real robots)."""

    def close(self) -> None:
        """Release every resource (renderers, sessions, processes)."""

    def __enter__(self) -> Self:
        """Use the world as a context manager; ``close`` runs on exit."""

    def __exit__(self, *exc: object) -> None:
        """Close the world."""


@runtime_checkable
class SteppingAhead(Protocol):
    """A world that advances in another process and can step while the executive works on.

    ``begin_advance(d)`` starts what ``advance(d)`` does (with the pending keep-alive and
    setpoints) and returns at once; ``finish_advance()`` waits for it and takes the new state.
    In between, reads (arm states, statuses, ground truth, ``now_s``) still see the state
    before the advance, and any request to the world first finishes the pending step, so the
    world sees every message in the order of ``keepalive(); advance(d)``. The runner overlaps
    the step with a tick's recording and job waits (``executive/runner.py``). In-process worlds
    do not implement it (their ``advance`` runs on the tick's thread).
    """

    @property
    def steps_ahead(self) -> bool:
        """Whether ``begin_advance`` may be used now (a lock-step world; real time: False)."""

    def begin_advance(self, duration_s: float) -> None:
        """Start advancing by ``duration_s`` [s] (whole servo periods) without waiting.

        Raises:
            DriverError: negative duration, a step already pending, or the world is lost.
        """

    def finish_advance(self) -> None:
        """Wait for the step ``begin_advance`` started and take its state (no-op if none).

        Raises:
            DriverError: the world's refusal or no reply (``SessionError``: the world is lost).
        """


@runtime_checkable
class WorldObserver(Protocol):
    """An event source that watches the world it runs against (a simulated operator).

    The runner calls ``bind_world`` once, before the first poll; a source that cannot watch that
    world (no ground truth, an object or arm it needs is missing) raises ``ConfigError`` there.
    """

    def bind_world(self, world: World) -> None:
        """Take the world to watch."""
