"""Wrist force/torque sensor: MuJoCo's force/torque sensors read as a calibrated sensor reports.

MuJoCo's ``force``/``torque`` sensors on a site give the interaction wrench between the site's body
(the first body beyond the sensor: the palm) and its parent, in the site frame. A calibrated
industrial F/T sensor with tool compensation reports instead the wrench the *environment* applies
to the tool: the weight of the hand beyond the sensor (mass and centre of mass identified once,
here read from the model at build time) is removed. Dynamic (inertial) forces of the hand remain,
as on a real sensor. Output: (force [N], torque [N m]) in world axes at the sensor origin; a mass
m hanging from the gripper reads force (0, 0, -m g).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ambidex.errors import ConfigError
from skills.operator.vec3 import cross


class WristFtSensor:
    """One wrist F/T sensor.

    Args:
        model: the compiled model (with ``<name>_force`` and ``<name>_torque`` sensors).
        data: the simulation data, after ``mj_forward`` at a configuration.
        name: sensor name (robot file key).
        site: site name of the sensor frame.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, name: str, site: str) -> None:
        self.name = name
        self._data = data
        try:
            self._site = model.site(site).id
            force = model.sensor(f"{name}_force")
            torque = model.sensor(f"{name}_torque")
        except KeyError as e:
            raise ConfigError(f"F/T sensor {name!r}: {e}") from e
        self._f = slice(int(force.adr[0]), int(force.adr[0]) + 3)
        self._t = slice(int(torque.adr[0]), int(torque.adr[0]) + 3)
        body = int(model.site_bodyid[self._site])
        self.hand_mass_kg = float(model.body_subtreemass[body])
        R = data.site_xmat[self._site].reshape(3, 3)
        self._com_in_site = R.T @ (data.subtree_com[body] - data.site_xpos[self._site])
        self._gravity = np.array(model.opt.gravity, dtype=float)
        self._weight = self.hand_mass_kg * self._gravity

    def read(self) -> np.ndarray:
        """Environment wrench on the hand, (force [N], torque [N m]) in world axes, shape (6,)."""
        d = self._data
        R = d.site_xmat[self._site].reshape(3, 3)
        weight = self._weight
        # sensordata is the parent's wrench on the hand (site frame): the environment's is what
        # balances it together with the hand's weight.
        out = np.empty(6)
        out[:3] = -(R @ d.sensordata[self._f]) - weight
        out[3:] = -(R @ d.sensordata[self._t]) - cross(R @ self._com_in_site, weight)
        return out
