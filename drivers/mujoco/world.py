"""MujocoWorld: a compiled scene with its robot drivers, advanced servo period by servo period.

``advance(duration_s)`` runs whole servo periods; each switches the time-dependent faults, runs
the servo manager's step (read the JointIO, every session once, write) and then the drive and the
physics steps of that period (``drivers.mujoco.joint_io``). Periods that need nothing of Python
run as compiled batches of the same steps (``drivers.mujoco.servo_batch``; bit for bit).
Everything random (object poses, sizes, noise) is drawn from the scene's seed, and MuJoCo is
deterministic on one thread, so two worlds built with the same scene, seed and options pass
through identical states.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence

import mujoco
import numpy as np

from ambidex.errors import ConfigError, DriverError
from ambidex.session import DEFAULT_DEADMAN_S
from drivers.descriptions import Description
from drivers.interfaces import Arm, Camera, Gripper
from drivers.managed_arm import ManagedArm
from drivers.managed_robot import JointLimit, ManagedRobot, group_limits
from drivers.mujoco.assembly import actuator_name, driven_joints, joint_gains, look_at
from drivers.mujoco.camera import MujocoCamera, RendererPool, intrinsics_from_fovy
from drivers.mujoco.drives import ImpedanceDrive, PositionDrive
from drivers.mujoco.faults import FaultInjector, FaultOptions
from drivers.mujoco.ft_sensor import WristFtSensor
from drivers.mujoco.gripper import ContactMonitor, ServoHand
from drivers.mujoco.industrial import DeadTimeLagGenerator
from drivers.mujoco.joint_io import MujocoJointIO
from drivers.mujoco.servo_batch import ServoBatch
from drivers.rigid_gripper import RigidGripper
from drivers.robot_file import RobotFile
from drivers.servo_manager import ServoManager
from drivers.world_streams import NoOperatorStreams
from skills.kinematics.model import RobotModel

_FATAL_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)
_FATAL_INDEX = np.array([int(w) for w in _FATAL_WARNINGS])


_PERIOD_HOOKS = (ServoManager.step, MujocoJointIO.actuate, MujocoJointIO.simulate)
"""A servo period's calls as defined (a batch runs them compiled)."""


def _unobserved(*hooks: Callable[[], None]) -> bool:
    """Whether a period's calls are the classes' own: a test or bench that wraps one of them
    (to probe contacts after each physics step, to time ``mj_step``) gets every period in
    Python, where its wrapper runs."""
    return all(getattr(h, "__func__", None) is f for h, f in zip(hooks, _PERIOD_HOOKS, strict=True))


class MujocoWorld(NoOperatorStreams):
    """A simulated robot plus its surroundings.

    Args:
        name: scene name.
        spec: the finished scene spec (robot, objects, cameras, fault elements).
        description: the robot description the spec was built from.
        robot_file: the validated robot file.
        model: pinocchio model of the description.
        limits: limits of every driven joint.
        objects: names of the object bodies ``object_pose`` answers for.
        faults: fault options.
        seed: the scene seed (noise generator).
        options: the scene options as given (kept for the record).
        on_compiled: called with the model and data after the robot is put at home and before
            the drivers are built (e.g. to place objects relative to the robot).
    """

    def __init__(
        self,
        name: str,
        spec: mujoco.MjSpec,
        description: Description,
        robot_file: RobotFile,
        model: RobotModel,
        limits: Mapping[str, JointLimit],
        objects: Sequence[str],
        faults: FaultOptions,
        seed: int,
        options: Mapping[str, object] | None = None,
        on_compiled: Callable[[mujoco.MjModel, mujoco.MjData], None] | None = None,
        deadman_s: float | None = DEFAULT_DEADMAN_S,
    ) -> None:
        self._name = name
        self.options = dict(options or {})
        try:
            self.model = spec.compile()
        except ValueError as e:
            raise ConfigError(f"scene {name}: MuJoCo could not compile the model: {e}") from e
        self.data = mujoco.MjData(self.model)
        self.description = description
        self.robot_file = robot_file
        self._objects = tuple(objects)
        self._object_ids = {obj: self._body(obj) for obj in self._objects}
        """Body id per object (checked here; ``object_pose`` looks ids up, not names)."""
        home = dict(description.q_home) | dict(robot_file.home)
        for joint, q in home.items():
            jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, joint)
            if jid < 0:
                raise ConfigError(f"scene {name}: home names unknown joint {joint!r}")
            self.data.qpos[self.model.jnt_qposadr[jid]] = q
        for k in range(self.model.nu):  # position servos start at rest where the joints are
            if self.model.actuator_biastype[k] == mujoco.mjtBias.mjBIAS_AFFINE:
                jid = self.model.actuator_trnid[k, 0]
                self.data.ctrl[k] = self.data.qpos[self.model.jnt_qposadr[jid]]
        if on_compiled is not None:
            mujoco.mj_kinematics(self.model, self.data)
            on_compiled(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        self._pin = model
        self._pin_qadr = np.array(
            [self.model.jnt_qposadr[self.model.joint(j).id] for j in model.joint_names], dtype=int
        )
        self._deadman_s = deadman_s
        self._build_drivers(robot_file, limits, faults, seed)
        self._remainder_s = 0.0
        self._warned = [0] * len(_FATAL_WARNINGS)
        self.batch: ServoBatch | None = ServoBatch(self.model, self.data, self.manager, self.io)
        """Runs eligible servo periods as compiled batches (``drivers.mujoco.servo_batch``);
        set it to None to run every period in Python (the reference the tests compare with)."""

    def _build_drivers(
        self, rf: RobotFile, limits: Mapping[str, JointLimit], faults: FaultOptions, seed: int
    ) -> None:
        m, d = self.model, self.data
        joints = driven_joints(rf)
        act = np.array([m.actuator(actuator_name(j)).id for j in joints], dtype=int)
        dof = np.array([m.jnt_dofadr[m.joint(j).id] for j in joints], dtype=int)
        lim = group_limits(limits, joints)
        dt = rf.servo_dt_s
        injector = FaultInjector(m, d, faults, np.random.default_rng([seed, 1]), dt)
        drive: PositionDrive | ImpedanceDrive
        if rf.drive.kind == "impedance":
            kp, kv = joint_gains(rf)
            drive = ImpedanceDrive(d, act, dof, dt, kp, kv, lim.tau_max)
        else:
            generator = None
            if rf.drive.kind == "industrial":
                q0 = d.qpos[[m.jnt_qposadr[m.joint(j).id] for j in joints]]
                generator = DeadTimeLagGenerator(
                    q0, dt, rf.drive.dead_time_s, rf.drive.lag_time_constant_s, lim.dq_max
                )
            drive = PositionDrive(d, act, dof, dt, lim.q_min, lim.q_max, generator)
        sensors = {n: WristFtSensor(m, d, n, s.frame) for n, s in rf.ft_sensors.items()}
        self.io = MujocoJointIO(m, d, joints, drive, sensors, injector, dt, rf.substeps)
        self.manager = ServoManager(self.io, deadman_s=self._deadman_s)
        self._io_in_pin = self._pin.joint_index(joints)
        by_frame = {s.frame: n for n, s in rf.ft_sensors.items()}
        arms: dict[str, Arm] = {}
        for gname, group in rf.groups.items():
            names = tuple(group.joints)
            arms[gname] = ManagedArm(
                gname,
                names,
                self.manager,
                self.io,
                group_limits(limits, names),
                rf.command_mode,
                group.frames,
                by_frame,
                self.frame_pose,
                self.q_model,
                self._pin,
                d.qpos[[m.jnt_qposadr[m.joint(j).id] for j in names]].copy(),
            )
        robot_body_ids = [b for b in range(1, m.nbody) if self._is_robot_body(b)]
        grippers: dict[str, Gripper] = {}
        for gname, g in rf.grippers.items():
            contacts = ContactMonitor(m, d, g.bodies, robot_body_ids)
            if g.kind == "rigid":
                grippers[gname] = RigidGripper(
                    gname, contacts.normal_force_n, lambda: float(d.time)
                )
            else:
                ids = np.array([m.actuator(actuator_name(j)).id for j in g.joints], dtype=int)
                grippers[gname] = ServoHand(
                    gname, m, d, g.joints, ids, np.array(g.open), np.array(g.closed), contacts
                )
        self.renderers = RendererPool(m, mode=str(self.options.get("render", "thread")))
        cameras: dict[str, Camera] = {}
        for cname, c in rf.cameras.items():
            intr = intrinsics_from_fovy(c.width_px, c.height_px, c.fovy_deg)
            pose: Callable[[], np.ndarray]
            if c.frame is not None:
                pose = functools.partial(self.frame_pose, c.frame)
            else:
                T_fixed = look_at(c.position_m or (0, 0, 0), c.look_at_m or (1, 0, 0))
                pose = T_fixed.copy
            cameras[cname] = MujocoCamera(
                cname, d, m.camera(cname).id, intr, c.far_m, self.renderers, pose, injector
            )
        self._robot = ManagedRobot(rf, arms, grippers, cameras, self._pin)

    def _is_robot_body(self, body: int) -> bool:
        return self.model.body(body).name in set(self._pin.link_names)

    def _body(self, name: str) -> int:
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid < 0:
            raise DriverError(
                f"scene {self._name}: no object {name!r}; objects are {list(self._objects)}"
            )
        return bid

    @property
    def name(self) -> str:
        """Scene name."""
        return self._name

    @property
    def robot(self) -> ManagedRobot:
        """The robot's drivers."""
        return self._robot

    @property
    def objects(self) -> tuple[str, ...]:
        """Names of the scene's objects."""
        return self._objects

    @property
    def servo_dt_s(self) -> float:
        """Servo period [s]."""
        return self.io.dt_s

    @property
    def deadman_s(self) -> float | None:
        """The servo watchdog's time [s]: every arm holds this long after the last keep-alive
        (None: no watchdog; scene option ``deadman_s``)."""
        return self._deadman_s

    def now_s(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    def q_model(self) -> np.ndarray:
        """The whole robot's configuration in the model's joint order [rad]: driven joints as
        measured (noise, latency), the others (fingers, passive joints) as simulated."""
        q = self.data.qpos[self._pin_qadr].copy()
        q[self._io_in_pin] = self.io.read().q
        return q

    def frame_pose(self, frame: str) -> np.ndarray:
        """``T_world_frame`` of a named frame or link at the measured joint configuration."""
        return self._pin.frame_pose(self.q_model(), frame)

    def advance(self, duration_s: float) -> None:
        """Run the servo loop and physics for ``duration_s`` [s] in whole servo periods.

        A remainder shorter than one period carries over to the next call. Eligible periods
        run as compiled batches (``world.batch``), the others and any a batch stops at one by
        one in Python.

        Raises:
            DriverError: the simulation became unstable (MuJoCo reported bad accelerations).
        """
        if duration_s < 0:
            raise DriverError(f"cannot advance by a negative duration {duration_s} s")
        total = duration_s + self._remainder_s
        io = self.io
        n = int(np.floor(total / io.dt_s + 1e-9))
        self._remainder_s = max(0.0, total - n * io.dt_s)
        data, update = self.data, io.faults.update
        step, actuate, simulate = self.manager.step, io.actuate, io.simulate
        batch = (
            self.batch.run
            if self.batch is not None and _unobserved(step, actuate, simulate)
            else None
        )
        # batches that may run nothing before the rest of this call runs in Python: the first
        # period of a session opened on this tick runs in Python, the second may batch
        empty = 2
        k = 0
        while k < n:
            if batch is not None:
                # as many periods as one compiled batch runs; the one it stopped at in Python
                ran = batch(n - k)
                k += ran
                if k == n:
                    break
                if ran == 0:
                    empty -= 1
                    if empty == 0:
                        batch = None
            update(float(data.time))
            step()
            actuate()
            simulate()
            k += 1
        io.faults.update(self.now_s())  # what is observed between ticks is "now"
        # sample the measurement of now here, so its noise is drawn before anything a tick
        # draws (camera noise) whoever reads it first: a served world sends it in every step
        # reply and must draw in the same order as in-process
        io.read()
        # one indexing of the warnings' counters (a list of three struct wrappers cost 30 us)
        counts = self.data.warning.number[_FATAL_INDEX].tolist()
        if any(c > w for c, w in zip(counts, self._warned, strict=True)):
            self._warned = counts
            bad = [w.name for w, c in zip(_FATAL_WARNINGS, counts, strict=True) if c]
            raise DriverError(
                f"scene {self._name}: simulation unstable at t={self.now_s():.3f} s ({bad})"
            )

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far, by name (empty when there were none)."""
        return {
            mujoco.mjtWarning(i).name: int(self.data.warning[i].number)
            for i in range(len(self.data.warning))
            if self.data.warning[i].number
        }

    def keepalive(self) -> None:
        """The executive is alive now (once per tick); arms and feeds the servo watchdog."""
        self.manager.keepalive(self.now_s())

    @property
    def ground_truth(self) -> MujocoGroundTruth:
        """The simulator's true object poses, for metrics and tests only."""
        return MujocoGroundTruth(self)

    def object_pose(self, name: str) -> np.ndarray:
        """Ground-truth ``T_world_object`` [m]; for metrics and tests, never for control."""
        bid = self._object_ids.get(name)
        if bid is None:
            raise DriverError(
                f"scene {self._name}: no object {name!r}; objects are {list(self._objects)}"
            )
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[bid].reshape(3, 3)
        T[:3, 3] = self.data.xpos[bid]
        return T

    def warm_cameras(self) -> None:
        """Draw every camera once, discarded, on the calling thread (``MujocoCamera.warm``): the
        GL contexts (or the render process) exist before the first capture. A served real-time
        world calls it on its render thread before serving, because building them on the first
        capture held the GIL, and so the servo loop, for up to 270 ms."""
        for camera in self._robot.cameras.values():
            camera.warm()  # type: ignore[attr-defined]

    def close(self) -> None:
        """Deactivate the servo manager (the drive holds) and release the renderers."""
        self.manager.deactivate()
        self.renderers.close()

    def __enter__(self) -> MujocoWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MujocoGroundTruth:
    """Ground truth of a MuJoCo world (``drivers.interfaces.GroundTruth``): metrics, tests.

    Args:
        world: the world it reads.
    """

    def __init__(self, world: MujocoWorld) -> None:
        self._world = world

    @property
    def objects(self) -> tuple[str, ...]:
        """Names of the scene's objects."""
        return self._world.objects

    def object_pose(self, name: str) -> np.ndarray:
        """True ``T_world_object`` [m].

        Raises:
            DriverError: no such object.
        """
        return self._world.object_pose(name)
