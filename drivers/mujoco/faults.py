"""Fault hooks of the simulated worlds, configured from scene options (``options["faults"]``).

Each fault is data in the scene options and acts at a time on the simulated clock:

- ``noise``: Gaussian noise on measured joint positions, velocities, torques, F/T wrenches and
  depth images (standard deviations in SI units).
- ``dropouts``: an F/T sensor gives no wrench (absent from ``ServoInput.wrenches``, ``Arm.wrench()``
  is None) or a camera gives black frames with invalid (zero) depth, during a time window.
- ``latency_s``: every measured joint state and wrench reaches controllers and ``Arm.state()``
  this much later (whole servo periods).
- ``slip``: the friction of a held object's geoms drops by a factor (the object slips).
- ``occluders``: a thin grey plate floats in front of a box face (e.g. over its target tag) from a
  time on; it is visual only (no contact).
- ``stuck_joints``: a joint locks at its position (a joint equality constraint turns on).

Example::

    {"faults": {"noise": {"q_std_rad": 1e-4}, "latency_s": 0.01,
                "dropouts": [{"sensor": "left_ft", "start_s": 2.0, "duration_s": 0.5}],
                "slip": {"object": "box", "start_s": 5.0, "friction_scale": 0.1},
                "occluders": [{"object": "box", "face": "+y", "start_s": 0.0}],
                "stuck_joints": [{"joint": "arm_left_joint_4_u", "start_s": 1.0}]}}
"""

from __future__ import annotations

import difflib
from typing import Literal

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import ConfigError


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class NoiseOptions(_Model):
    """Measurement noise standard deviations (0: none)."""

    q_std_rad: float = Field(default=0.0, ge=0.0, description="joint position noise [rad]")
    dq_std_rad_s: float = Field(default=0.0, ge=0.0, description="joint velocity noise [rad/s]")
    tau_std_nm: float = Field(default=0.0, ge=0.0, description="joint torque noise [N m]")
    force_std_n: float = Field(default=0.0, ge=0.0, description="F/T force noise per axis [N]")
    torque_std_nm: float = Field(default=0.0, ge=0.0, description="F/T torque noise per axis [N m]")
    depth_std_m: float = Field(default=0.0, ge=0.0, description="depth image noise [m]")


class _Window(_Model):
    start_s: float = Field(default=0.0, ge=0.0, description="time the fault begins [s]")
    duration_s: float | None = Field(
        default=None, gt=0.0, description="how long it lasts [s]; None: to the end"
    )

    def active(self, t_s: float) -> bool:
        """Whether the fault acts at time ``t_s`` [s]."""
        return t_s >= self.start_s and (
            self.duration_s is None or t_s < self.start_s + self.duration_s
        )


class DropoutOptions(_Window):
    """A sensor (F/T sensor or camera name) that gives nothing during a window."""

    sensor: str = Field(description="F/T sensor or camera name from the robot file")


class SlipOptions(_Window):
    """Friction drop on an object (the held box slips)."""

    object: str = Field(default="box", description="object body name")
    friction_scale: float = Field(
        default=0.1, gt=0.0, le=1.0, description="factor on sliding friction"
    )


class OccluderOptions(_Window):
    """A visual plate in front of an object face."""

    object: str = Field(default="box", description="box body name")
    face: Literal["+x", "-x", "+y", "-y", "+z", "-z"] = Field(
        default="+y", description="face by normal"
    )
    center_on_face_m: tuple[float, float] = Field(
        default=(0.0, 0.0), description="plate centre on the face [m]"
    )
    size_m: float = Field(default=0.08, gt=0.0, le=1.0, description="plate side [m]")
    distance_m: float = Field(
        default=0.03, gt=0.0, le=0.5, description="distance in front of the face [m]"
    )


class StuckJointOptions(_Window):
    """A joint that locks at its position (the window's end releases it)."""

    joint: str = Field(description="joint name")


class FaultOptions(_Model):
    """Every fault of one run."""

    noise: NoiseOptions = Field(default_factory=NoiseOptions)
    dropouts: list[DropoutOptions] = Field(default_factory=list)
    latency_s: float = Field(
        default=0.0, ge=0.0, le=1.0, description="added measurement latency [s]"
    )
    slip: SlipOptions | None = None
    occluders: list[OccluderOptions] = Field(default_factory=list)
    stuck_joints: list[StuckJointOptions] = Field(default_factory=list)


def occluder_geom_name(k: int) -> str:
    """Name of the k-th occluder geom."""
    return f"fault_occluder_{k}"


def stuck_equality_name(joint: str) -> str:
    """Name of the joint-lock equality of a stuck joint."""
    return f"fault_stuck_{joint}"


def add_fault_elements(
    spec: mujoco.MjSpec, faults: FaultOptions, face_poses: dict[str, dict[str, np.ndarray]]
) -> None:
    """Add the occluder plates and stuck-joint equalities (inactive) to a spec.

    Args:
        spec: the scene spec, objects already added.
        faults: the fault options.
        face_poses: object name -> face -> ``T_object_face`` (4x4) of its boxes' faces.

    Raises:
        ConfigError: an occluder names an unknown object or a stuck joint an unknown joint.
    """
    for k, occ in enumerate(faults.occluders):
        if occ.object not in face_poses or spec.body(occ.object) is None:
            raise ConfigError(
                f"faults.occluders[{k}].object: unknown box {occ.object!r}; "
                f"boxes are {sorted(face_poses)}"
            )
        T = face_poses[occ.object][occ.face]
        u, v = occ.center_on_face_m
        pos = T[:3, 3] + T[:3, 0] * u + T[:3, 1] * v + T[:3, 2] * occ.distance_m
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).ravel())
        spec.body(occ.object).add_geom(
            name=occluder_geom_name(k),
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[occ.size_m / 2, occ.size_m / 2, 0.002],
            pos=pos.tolist(),
            quat=quat.tolist(),
            rgba=[0.4, 0.4, 0.4, 1.0],
            contype=0,
            conaffinity=0,
            mass=0.0,
            density=0.0,
        )
    for k, stuck in enumerate(faults.stuck_joints):
        if spec.joint(stuck.joint) is None:
            joints = [j.name for j in spec.joints if j.type != mujoco.mjtJoint.mjJNT_FREE]
            close = difflib.get_close_matches(stuck.joint, joints, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise ConfigError(
                f"faults.stuck_joints[{k}].joint: unknown joint {stuck.joint!r}; {hint}"
                f"joints: {', '.join(joints)}"
            )
        spec.add_equality(
            name=stuck_equality_name(stuck.joint),
            type=mujoco.mjtEq.mjEQ_JOINT,
            name1=stuck.joint,
            active=False,
            solref=[0.004, 1.0],  # a stiff lock: the drive's full torque deflects it < 2 mrad
            solimp=[0.99, 0.999, 0.001, 0.5, 2.0],
        )


class FaultInjector:
    """Applies the faults to a running simulation.

    Args:
        model: the compiled model (with the elements of :func:`add_fault_elements`).
        data: the simulation data.
        faults: the fault options.
        rng: the run's noise generator (seeded by the scene).
        servo_dt_s: servo period [s] (latency is rounded to whole periods).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        faults: FaultOptions,
        rng: np.random.Generator,
        servo_dt_s: float,
    ) -> None:
        self.options = faults
        self._model = model
        self._data = data
        self._rng = rng
        self.latency_steps = round(faults.latency_s / servo_dt_s)
        self._slip_geoms: np.ndarray = np.zeros(0, dtype=int)
        self._slip_friction = np.zeros((0, 3))
        self._slip_priority: np.ndarray = np.zeros(0, dtype=int)
        self._slip_on = False
        if faults.slip is not None:
            try:
                body = model.body(faults.slip.object).id
            except KeyError as e:
                raise ConfigError(
                    f"faults.slip.object: unknown object {faults.slip.object!r}"
                ) from e
            self._slip_geoms = np.flatnonzero(model.geom_bodyid == body)
            self._slip_friction = model.geom_friction[self._slip_geoms].copy()
            self._slip_priority = model.geom_priority[self._slip_geoms].copy()
        self._occluders = [
            model.geom(occluder_geom_name(k)).id for k in range(len(faults.occluders))
        ]
        self._stuck = [
            (
                model.equality(stuck_equality_name(s.joint)).id,
                int(model.jnt_qposadr[model.joint(s.joint).id]),
                s,
            )
            for s in faults.stuck_joints
        ]
        self._timed = faults.slip is not None or bool(self._occluders) or bool(self._stuck)
        """Whether any fault switches with time (else ``update`` has nothing to do)."""
        self.update(data.time)

    @property
    def timed(self) -> bool:
        """Whether any fault switches with time (``update`` has something to do)."""
        return self._timed

    def update(self, t_s: float) -> None:
        """Switch time-dependent faults on or off for time ``t_s`` [s] (once per servo period)."""
        if not self._timed:
            return
        slip = self.options.slip
        if slip is not None and slip.active(t_s) != self._slip_on:
            self._slip_on = slip.active(t_s)
            scale = slip.friction_scale if self._slip_on else 1.0
            self._model.geom_friction[self._slip_geoms, 0] = self._slip_friction[:, 0] * scale
            # MuJoCo takes the larger friction of two touching geoms of equal priority: while
            # slipping, the object's geoms take priority so that their lowered friction counts
            priority = int(self._model.geom_priority.max()) + 1
            self._model.geom_priority[self._slip_geoms] = (
                priority if self._slip_on else self._slip_priority
            )
        for gid, occ in zip(self._occluders, self.options.occluders, strict=True):
            self._model.geom_rgba[gid, 3] = 1.0 if occ.active(t_s) else 0.0
        for eq, qadr, stuck in self._stuck:
            on = stuck.active(t_s)
            if on and not self._data.eq_active[eq]:
                self._model.eq_data[eq, :5] = [self._data.qpos[qadr], 0.0, 0.0, 0.0, 0.0]
            self._data.eq_active[eq] = on

    def dropped(self, sensor: str, t_s: float) -> bool:
        """Whether ``sensor`` gives nothing at time ``t_s`` [s]."""
        if not self.options.dropouts:
            return False
        return any(d.sensor == sensor and d.active(t_s) for d in self.options.dropouts)

    def spawn_rng(self) -> np.random.Generator:
        """A generator seeded by one draw of the run's, for noise added on another thread."""
        return np.random.default_rng(int(self._rng.integers(2**63)))

    def noisy(self, values: np.ndarray, std: float) -> np.ndarray:
        """``values`` plus Gaussian noise of standard deviation ``std`` (a copy)."""
        out = np.array(values, dtype=float)
        if std > 0:
            out += self._rng.normal(0.0, std, out.shape)
        return out
