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
        f0, t0 = int(force.adr[0]), int(torque.adr[0])
        body = int(model.site_bodyid[self._site])
        self.hand_mass_kg = float(model.body_subtreemass[body])
        R = data.site_xmat[self._site].reshape(3, 3)
        com_in_site = R.T @ (data.subtree_com[body] - data.site_xpos[self._site])
        weight = self.hand_mass_kg * np.array(model.opt.gravity, dtype=float)
        # views into the simulation's buffers (fixed for the data's life), read once per call
        self._xmat = data.site_xmat[self._site]
        self._force = data.sensordata[f0 : f0 + 3]
        self._torque = data.sensordata[t0 : t0 + 3]
        self._com_in_site = tuple(com_in_site.tolist())
        self._weight = tuple(weight.tolist())
        self.kernel_index = (self._site, f0, t0)
        """(site id, force sensor address, torque sensor address): ``read``'s inputs in
        ``data.site_xmat`` and ``data.sensordata`` (``fused_period.sample_plain``)."""
        self.kernel_values = (*self._com_in_site, *self._weight)
        """(centre of mass in the site frame [m], hand weight in world axes [N])."""

    def read(self) -> np.ndarray:
        """Environment wrench on the hand, (force [N], torque [N m]) in world axes, shape (6,).

        ``f = -R f_s - w``, ``t = -R t_s - (R c) x w`` (``f_s``, ``t_s`` the parent's wrench on
        the hand in the site frame: the environment's is what balances it together with the
        hand's weight ``w`` at its centre of mass ``c``), on floats: one array per call.
        """
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._xmat.tolist()
        fx, fy, fz = self._force.tolist()
        tx, ty, tz = self._torque.tolist()
        cx, cy, cz = self._com_in_site
        wx, wy, wz = self._weight
        ax = r00 * cx + r01 * cy + r02 * cz
        ay = r10 * cx + r11 * cy + r12 * cz
        az = r20 * cx + r21 * cy + r22 * cz
        return np.array(
            (
                -(r00 * fx + r01 * fy + r02 * fz) - wx,
                -(r10 * fx + r11 * fy + r12 * fz) - wy,
                -(r20 * fx + r21 * fy + r22 * fz) - wz,
                -(r00 * tx + r01 * ty + r02 * tz) - (ay * wz - az * wy),
                -(r10 * tx + r11 * ty + r12 * tz) - (az * wx - ax * wz),
                -(r20 * tx + r21 * ty + r22 * tz) - (ax * wy - ay * wx),
            )
        )
