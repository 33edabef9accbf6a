"""Squeeze force control by a generalized damper (Kruse et al., eq. 6).

The squeeze force is the wrench of both wrist F/T sensors projected on the line between them;
its error is integrated into the grippers' position set points along that line::

    s_dot = beta K_f (f_d - f)        beta = beta_in (1.0) pushing in, beta_out (0.3) backing away

with a dead zone of ``dead_zone_n`` around ``f_d`` where the set point holds. ``s`` [m] is how
far each gripper's set point has moved inward (towards the other gripper) since the squeeze
started; the task-space controller adds ``s n_i`` to gripper i's position target, with ``n_i``
the unit vector from gripper i towards the other one. The smaller backing-away gain keeps the
grasp from opening abruptly when the force overshoots (the paper's asymmetry).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import SkillError


class SqueezeParams(BaseModel):
    """Generalized-damper squeeze parameters (SI units).

    ``gain_m_per_n_s`` (K_f) is the set-point rate per newton of force error. The loop gain is
    ``K_f k tau`` with ``k`` the contact-plus-servo stiffness and ``tau`` the interface delay; the
    default keeps it near 0.45 for system A's position interface (k about 1e5 N/m measured in the
    torso scene, tau about 0.15 s: dead time plus lag). It also sets the closing speed before
    contact, ``K_f f_d`` (0.3 mm/s at 10 N), so the palms should start the squeeze a few
    millimetres from the faces. ``beta_out`` < ``beta_in``: the paper's asymmetry, so a force
    overshoot does not open the grasp abruptly.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    force_n: float = Field(
        default=10.0, ge=0, le=200, description="desired squeeze force f_d [N] (Kruse et al.: 10 N)"
    )
    gain_m_per_n_s: float = Field(
        default=3e-5, gt=0, le=1e-2, description="K_f: set-point rate per newton of error [m/(N s)]"
    )
    beta_in: float = Field(default=1.0, gt=0, le=10, description="gain factor pushing in [1]")
    beta_out: float = Field(default=0.3, gt=0, le=10, description="gain factor backing away [1]")
    dead_zone_n: float = Field(
        default=0.3, ge=0, le=20, description="half-width of the force-error dead zone [N]"
    )
    max_offset_m: float = Field(
        default=0.08,
        gt=0,
        le=0.5,
        description="bound on |s|, the set points' travel along the line [m]",
    )


def squeeze_axis(p_left: np.ndarray, p_right: np.ndarray) -> np.ndarray:
    """Unit vector from the left sensor to the right sensor."""
    d = np.asarray(p_right, dtype=float) - np.asarray(p_left, dtype=float)
    n = math.sqrt(float(d @ d))
    if n < 1e-9:
        raise SkillError("squeeze: the two F/T sensors coincide; the squeeze line is undefined")
    return d / n


def release_targets(T_world_palms: Sequence[np.ndarray], distance_m: float) -> list[np.ndarray]:
    """Palm targets (4x4 each) backed off a squeeze by ``distance_m`` [m] each.

    Two palms move apart along the line between them (the first away from the second); a single
    palm backs off along its approach axis (its z). Orientations are kept.

    Raises:
        SkillError: no palm, more than two, the two coincide, or a negative distance.
    """
    if distance_m < 0:
        raise SkillError(f"release: distance must be >= 0 m, got {distance_m}")
    targets = [np.array(T, dtype=float) for T in T_world_palms]
    if len(targets) == 2:
        n = squeeze_axis(targets[0][:3, 3], targets[1][:3, 3])
        targets[0][:3, 3] -= distance_m * n
        targets[1][:3, 3] += distance_m * n
    elif len(targets) == 1:
        targets[0][:3, 3] -= distance_m * targets[0][:3, 2]
    else:
        raise SkillError(f"release: needs one or two palms, got {len(targets)}")
    return targets


def palm_squeeze_forces(
    wrench_left: np.ndarray, wrench_right: np.ndarray, axis: np.ndarray
) -> tuple[float, float]:
    """Compressive force of each sensor along the squeeze line (left, right) [N].

    The object pushes the left gripper along ``-axis`` and the right one along ``+axis``; the
    magnitude of each sensor's force along the line is used, so the sign convention of the
    sensors (force on the hand or by the hand) does not matter for a compressive grasp.
    """
    f_l = abs(float(np.asarray(wrench_left)[:3] @ axis))
    f_r = abs(float(np.asarray(wrench_right)[:3] @ axis))
    return f_l, f_r


def projected_squeeze_force(
    wrench_left: np.ndarray, wrench_right: np.ndarray, axis: np.ndarray
) -> float:
    """Mean compressive force of the two sensors along the squeeze line [N] (see
    :func:`palm_squeeze_forces`)."""
    f_l, f_r = palm_squeeze_forces(wrench_left, wrench_right, axis)
    return 0.5 * (f_l + f_r)


def damper_rate(force_error_n: float, params: SqueezeParams) -> float:
    """Inward set-point rate [m/s] for ``force_error_n = f_d - f`` (dead zone, asymmetric gain)."""
    if abs(force_error_n) <= params.dead_zone_n:
        return 0.0
    beta = params.beta_in if force_error_n > 0 else params.beta_out
    return beta * params.gain_m_per_n_s * force_error_n


class GeneralizedDamperSqueeze:
    """Integrates the squeeze force error into an inward set-point offset ``s`` [m] (eq. 6)."""

    def __init__(self, params: SqueezeParams | None = None) -> None:
        self.params = params or SqueezeParams()
        self._force_n = self.params.force_n
        self._offset_m = 0.0
        self._last_force_n = float("nan")
        self._frozen = False

    @property
    def frozen(self) -> bool:
        """Whether the integrator is stopped (zero squeeze increment)."""
        return self._frozen

    def freeze(self) -> None:
        """Stop integrating: the set point holds where it is (the safe state of a squeeze)."""
        self._frozen = True

    def resume(self) -> None:
        """Integrate the force error again."""
        self._frozen = False

    @property
    def offset_m(self) -> float:
        """Inward set-point travel of each gripper since the start [m]."""
        return self._offset_m

    @property
    def force_n(self) -> float:
        """The desired squeeze force [N]."""
        return self._force_n

    @property
    def measured_force_n(self) -> float:
        """The projected force of the latest update [N] (NaN before the first)."""
        return self._last_force_n

    def set_force(self, force_n: float) -> None:
        """Retarget the desired squeeze force [N] while running."""
        if force_n < 0:
            raise SkillError(f"squeeze force must be >= 0, got {force_n}")
        self._force_n = float(force_n)
        self._frozen = False

    def reset(self, offset_m: float = 0.0) -> None:
        """Restart the integrator at ``offset_m`` [m]."""
        self._offset_m = float(offset_m)

    def commit(self, measured_force_n: float, offset_m: float) -> None:
        """Take an :meth:`update` computed elsewhere with this law and these parameters (the
        compiled DLS step, ``skills.control.dls_kernel``): the force it saw [N] and the offset
        it integrated to [m]."""
        self._last_force_n = float(measured_force_n)
        self._offset_m = float(offset_m)

    def update(self, measured_force_n: float, dt_s: float) -> float:
        """One servo period: integrate the force error, return the new offset [m]."""
        self._last_force_n = float(measured_force_n)
        if self._frozen:
            return self._offset_m
        p = self.params
        rate = damper_rate(self._force_n - measured_force_n, p)
        self._offset_m = min(p.max_offset_m, max(-p.max_offset_m, self._offset_m + rate * dt_s))
        return self._offset_m
