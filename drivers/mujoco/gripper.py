"""Grippers and hands: rigid three-finger palms (system A) and position-servoed hands (system C)."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from ambidex.errors import DriverError
from drivers.interfaces import GripperState


class ContactMonitor:
    """Normal contact force between a set of bodies and everything that is not the robot.

    Args:
        model: compiled model.
        data: simulation data.
        bodies: the gripper's bodies (fingers, palm).
        robot_bodies: every body of the robot (contacts among them do not count).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        bodies: Sequence[str],
        robot_bodies: Sequence[int],
    ) -> None:
        self._model = model
        self._data = data
        self._bodies = {model.body(b).id for b in bodies}
        self._robot = set(robot_bodies)
        self._geom_body = [int(b) for b in model.geom_bodyid]  # geom id -> body id
        self._f = np.zeros(6)

    def normal_force_n(self) -> float:
        """Total normal force on the gripper's bodies from non-robot geoms [N].

        The contacts' geom pairs are read as one array (``contact.geom``) instead of one
        contact struct per contact (2 us each: a served world reads both palms every step),
        and the forces summed in contact order."""
        data = self._data
        if data.ncon == 0:
            return 0.0
        total = 0.0
        body, mine, robot = self._geom_body, self._bodies, self._robot
        for i, (g1, g2) in enumerate(data.contact.geom.tolist()):
            b1, b2 = body[g1], body[g2]
            if (b1 in mine and b2 not in robot) or (b2 in mine and b1 not in robot):
                mujoco.mj_contactForce(self._model, data, i, self._f)
                total += float(self._f[0])
        return total


class ServoHand:
    """A multi-finger hand with one position servo per finger joint (torque-limited, so a closing
    finger stops on contact).

    Args:
        name: hand name.
        model: compiled model.
        data: simulation data.
        joints: finger joint names.
        actuator_ids: the finger servos, in ``joints`` order.
        q_open: open configuration [rad].
        q_closed: closed configuration [rad].
        contacts: contact monitor of the hand's bodies.
    """

    def __init__(
        self,
        name: str,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        joints: Sequence[str],
        actuator_ids: np.ndarray,
        q_open: np.ndarray,
        q_closed: np.ndarray,
        contacts: ContactMonitor,
    ) -> None:
        self._name = name
        self._data = data
        self._joints = tuple(joints)
        self._qadr = np.array([model.jnt_qposadr[model.joint(j).id] for j in joints], dtype=int)
        lo = np.array([model.jnt_range[model.joint(j).id][0] for j in joints])
        hi = np.array([model.jnt_range[model.joint(j).id][1] for j in joints])
        self._lo, self._hi = lo, hi
        self._act = np.asarray(actuator_ids, dtype=int)
        self._open = np.clip(np.asarray(q_open, dtype=float), lo, hi)
        self._closed = np.clip(np.asarray(q_closed, dtype=float), lo, hi)
        self._contacts = contacts

    @property
    def name(self) -> str:
        """Hand name."""
        return self._name

    @property
    def finger_joint_names(self) -> tuple[str, ...]:
        """Finger joints, in the order of configurations."""
        return self._joints

    def open(self) -> None:
        """Servo every finger to the open configuration."""
        self._data.ctrl[self._act] = self._open

    def close(self) -> None:
        """Servo every finger to the closed configuration (fingers stop on contact)."""
        self._data.ctrl[self._act] = self._closed

    def move(self, q: np.ndarray) -> None:
        """Servo the fingers to ``q`` [rad] (clipped to the joint limits).

        Raises:
            DriverError: wrong size or not finite.
        """
        target = np.asarray(q, dtype=float)
        if target.shape != (len(self._joints),) or not np.all(np.isfinite(target)):
            raise DriverError(
                f"hand {self._name}: configuration needs {len(self._joints)} finite values, "
                f"got {np.shape(q)}"
            )
        self._data.ctrl[self._act] = np.clip(target, self._lo, self._hi)

    def state(self) -> GripperState:
        """Finger positions and contact."""
        f = self._contacts.normal_force_n()
        return GripperState(
            stamp_s=float(self._data.time),
            q=self._data.qpos[self._qadr].copy(),
            in_contact=f > 0.0,
            contact_force_n=f,
        )
