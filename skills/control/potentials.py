"""Repelling potential fields for the task-space controller (Kruse et al., eq. 4).

Each potential is zero in the feasible region and grows quadratically outside it, so it leaves
the task untouched where nothing is near a limit. The controller adds ``-gamma * grad_q U`` to its
joint rates, with ``gamma_q`` for joint-space and ``gamma_p`` for task-space potentials.

- :class:`JointLimitPotential`: joints closer than ``margin_rad`` to a limit.
- :class:`VirtualWall`: a frame origin closer than ``margin_m`` to a plane given by a centre point
  and its inward normal (the feasible side is where the normal points).
- :class:`KeepInView`: a wrist camera whose optical axis is more than ``max_angle_rad`` away from
  the direction to a tag.

The closed-form pieces (``*_potential`` functions on points and directions) are separate from the
classes that chain them through a frame Jacobian, so tests can check each gradient against
finite differences.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ambidex.errors import SkillError


class KinematicsModel(Protocol):
    """The part of ``skills.kinematics.model.RobotModel`` the potentials use."""

    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray: ...
    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray: ...


@dataclass(frozen=True)
class PotentialTerm:
    """Value and joint-space gradient of one potential.

    Attributes:
        value: U(q) [m^2 or rad^2 or 1].
        gradient: dU/dq over the model's velocity vector, shape (nv,).
    """

    value: float
    gradient: np.ndarray


class Potential(Protocol):
    """A repelling potential evaluated at a full model configuration."""

    @property
    def gain(self) -> float:
        """gamma: weight of ``-grad U`` in the joint rates [1/s]."""

    def compute(self, q: np.ndarray, model: KinematicsModel) -> PotentialTerm:
        """Value and gradient at ``q`` (the model's full configuration)."""


def joint_limit_potential(
    q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, margin_rad: float
) -> tuple[float, np.ndarray]:
    """``U = 1/2 sum(max(0, q - (q_max - m))^2 + max(0, (q_min + m) - q)^2)`` and ``dU/dq``."""
    upper = np.maximum(0.0, q - (q_max - margin_rad))
    lower = np.maximum(0.0, (q_min + margin_rad) - q)
    return 0.5 * float(upper @ upper + lower @ lower), upper - lower


def wall_potential(
    p: np.ndarray, centre: np.ndarray, normal: np.ndarray, margin_m: float
) -> tuple[float, np.ndarray]:
    """``U = 1/2 max(0, m - n.(p - c))^2`` and ``dU/dp`` for a unit inward normal ``n``."""
    depth = max(0.0, margin_m - float(normal @ (p - centre)))
    return 0.5 * depth * depth, -depth * normal


def view_potential(
    T_world_camera: np.ndarray, target: np.ndarray, cos_max: float
) -> tuple[float, np.ndarray]:
    """Keep-in-view penalty and its gradient with respect to the camera twist.

    With ``z`` the optical axis, ``u`` the unit vector from the camera to the target at range
    ``r`` and ``f = z.u``: ``U = 1/2 max(0, cos_max - f)^2``. The twist ``(v, omega)`` (world axes,
    at the camera origin) changes ``f`` at ``df = (-(I - u u^T) z / r).v + (z x u).omega``.

    Returns:
        ``(U, dU/dtwist)`` with the gradient of shape (6,) (linear then angular).
    """
    z = T_world_camera[:3, 2]
    d = target - T_world_camera[:3, 3]
    r = math.sqrt(float(d @ d))
    if r < 1e-9:
        return 0.0, np.zeros(6)
    u = d / r
    f = float(z @ u)
    depth = max(0.0, cos_max - f)
    if depth == 0.0:
        return 0.0, np.zeros(6)
    grad_f = np.concatenate([-(z - f * u) / r, np.cross(z, u)])
    return 0.5 * depth * depth, -depth * grad_f


def _zero_term(n: int, cache: dict[int, PotentialTerm] | None = None) -> PotentialTerm:
    """The zero term over ``n`` joints (read-only gradient; one per size in ``cache``)."""
    term = None if cache is None else cache.get(n)
    if term is None:
        grad = np.zeros(n)
        grad.setflags(write=False)
        term = PotentialTerm(0.0, grad)
        if cache is not None:
            cache[n] = term
    return term


class JointLimitPotential:
    """Penalty on joints within ``margin_rad`` of their limits (gamma_q)."""

    def __init__(
        self,
        q_min: np.ndarray,
        q_max: np.ndarray,
        margin_rad: float = 0.1,
        gain: float = 10.0,
    ) -> None:
        """Args:
        q_min: lower limits over the model's full configuration [rad].
        q_max: upper limits [rad].
        margin_rad: width of the band inside each limit where the penalty acts [rad].
        gain: gamma_q [1/s].
        """
        if margin_rad < 0 or gain < 0:
            raise SkillError(f"margin_rad and gain must be >= 0, got {margin_rad}, {gain}")
        self._q_min = np.array(q_min, dtype=float)
        self._q_max = np.array(q_max, dtype=float)
        self._margin = float(margin_rad)
        self._gain = float(gain)
        # the band's inner edges as floats: a step away from every band needs no numpy
        self._bands = tuple(
            zip(
                (self._q_min + self._margin).tolist(),
                (self._q_max - self._margin).tolist(),
                strict=True,
            )
        )
        self._zero = _zero_term(self._q_min.shape[0])

    @property
    def gain(self) -> float:
        return self._gain

    def compute(self, q: np.ndarray, model: KinematicsModel) -> PotentialTerm:
        for x, (lo, hi) in zip(q.tolist(), self._bands, strict=True):
            if x > hi or x < lo:
                value, grad = joint_limit_potential(q, self._q_min, self._q_max, self._margin)
                return PotentialTerm(value, grad)
        return self._zero


class VirtualWall:
    """Penalty on a frame origin within ``margin_m`` of (or beyond) a plane (gamma_p)."""

    def __init__(
        self,
        frame: str,
        centre_m: np.ndarray,
        inward_normal: np.ndarray,
        margin_m: float = 0.05,
        gain: float = 10.0,
    ) -> None:
        """Args:
        frame: the model frame whose origin the wall repels.
        centre_m: a point on the wall, world frame [m].
        inward_normal: normal pointing into the feasible region (normalised here).
        margin_m: distance inside the wall where the penalty starts [m].
        gain: gamma_p [1/s].
        """
        n = np.asarray(inward_normal, dtype=float)
        norm = float(np.linalg.norm(n))
        if norm < 1e-9:
            raise SkillError(f"wall for {frame!r}: inward normal must be nonzero, got {n}")
        if margin_m < 0 or gain < 0:
            raise SkillError(f"wall for {frame!r}: margin and gain must be >= 0")
        self.frame = frame
        self._centre = np.array(centre_m, dtype=float)
        self._normal = n / norm
        self._margin = float(margin_m)
        self._gain = float(gain)
        self._plane = (*self._normal.tolist(), float(self._normal @ self._centre))
        self._zeros: dict[int, PotentialTerm] = {}

    @property
    def gain(self) -> float:
        return self._gain

    def signed_distance(self, p: np.ndarray) -> float:
        """Distance of ``p`` from the wall [m], positive on the feasible side."""
        return float(self._normal @ (np.asarray(p) - self._centre))

    def compute(self, q: np.ndarray, model: KinematicsModel) -> PotentialTerm:
        p = model.frame_pose(q, self.frame)[:3, 3]
        nx, ny, nz, nc = self._plane
        px, py, pz = p.tolist()
        if nx * px + ny * py + nz * pz - nc >= self._margin:  # the feasible side, off the band
            return _zero_term(q.shape[0], self._zeros)
        value, grad_p = wall_potential(p, self._centre, self._normal, self._margin)
        if value == 0.0:
            return _zero_term(q.shape[0], self._zeros)
        J = model.frame_jacobian(q, self.frame)
        return PotentialTerm(value, J[:3].T @ grad_p)


class KeepInView:
    """Penalty on a camera whose optical axis points more than ``max_angle_rad`` off a target."""

    def __init__(
        self,
        camera_frame: str,
        target_m: np.ndarray,
        max_angle_rad: float = 0.35,
        gain: float = 1.0,
    ) -> None:
        """Args:
        camera_frame: model frame of the optical axis (z forward).
        target_m: point to keep in view, world frame [m] (retarget with ``set_target``).
        max_angle_rad: half-angle of the cone where the penalty is zero [rad].
        gain: gamma_p [1/s].
        """
        if not 0.0 < max_angle_rad < np.pi:
            raise SkillError(f"max_angle_rad must be in (0, pi), got {max_angle_rad}")
        self.frame = camera_frame
        self._target = np.array(target_m, dtype=float)
        self._target_xyz = tuple(self._target.tolist())
        self._cos_max = float(np.cos(max_angle_rad))
        self._gain = float(gain)
        self._zeros: dict[int, PotentialTerm] = {}

    @property
    def gain(self) -> float:
        return self._gain

    def set_target(self, target_m: np.ndarray) -> None:
        """Retarget to a new point in the world [m] (copied)."""
        self._target = np.array(target_m, dtype=float)
        self._target_xyz = tuple(self._target.tolist())

    @property
    def target_xyz(self) -> tuple[float, ...]:
        """The point kept in view, world frame [m] (a new tuple after each ``set_target``)."""
        return self._target_xyz

    def compute(self, q: np.ndarray, model: KinematicsModel) -> PotentialTerm:
        T = model.frame_pose(q, self.frame)
        # inside the cone (or at the camera): zero, decided on floats as view_potential does
        (_, _, zx, px), (_, _, zy, py), (_, _, zz, pz), _ = T.tolist()
        tx, ty, tz = self._target_xyz
        dx, dy, dz = tx - px, ty - py, tz - pz
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        if r < 1e-9 or (zx * dx + zy * dy + zz * dz) / r >= self._cos_max:
            return _zero_term(q.shape[0], self._zeros)
        value, grad_twist = view_potential(T, self._target, self._cos_max)
        if value == 0.0:
            return _zero_term(q.shape[0], self._zeros)
        J = model.frame_jacobian(q, self.frame)
        return PotentialTerm(value, J.T @ grad_twist)


class WallParams(BaseModel):
    """A virtual wall: a point on it and the normal pointing into the allowed side."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    centre_m: tuple[float, float, float] = Field(..., description="a point on the wall [m]")
    inward_normal: tuple[float, float, float] = Field(
        ..., description="normal towards the allowed side (normalised when used) [1]"
    )

    @model_validator(mode="after")
    def _normal_is_nonzero(self) -> WallParams:
        if math.hypot(*self.inward_normal) < 1e-9:
            raise ValueError(f"inward_normal must be nonzero, got {self.inward_normal}")
        return self


class PotentialParams(BaseModel):
    """The repelling potentials of a task-space controller (Kruse et al., eq. 4).

    gamma_q = 10 / s and a 0.1 rad band keep the joints off their limits without disturbing the
    task elsewhere; gamma_p = 20 / s with a 3 cm band keeps every gripper above the table.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    joint_margin_rad: float = Field(
        default=0.1,
        ge=0,
        le=1,
        description="band inside each joint limit where the penalty acts [rad]",
    )
    gamma_q: float = Field(
        default=10.0, ge=0, description="weight of the joint-limit potential [1/s]"
    )
    walls: tuple[WallParams, ...] = Field(
        default=(), description="virtual walls for every task frame"
    )
    wall_margin_m: float = Field(
        default=0.03,
        ge=0,
        le=0.5,
        description="distance inside a wall where its penalty starts [m]",
    )
    gamma_p: float = Field(default=20.0, ge=0, description="weight of the wall potentials [1/s]")


class KeepInViewParams(BaseModel):
    """Keep-the-target-in-view potential of each wrist camera (:class:`KeepInView`)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    max_angle_rad: float = Field(
        default=0.5, gt=0, lt=3.1, description="half-angle of the camera cone with no penalty [rad]"
    )
    gamma: float = Field(
        default=1.0, ge=0, description="weight of the keep-in-view potential [1/s]"
    )


def build_potentials(
    params: PotentialParams, q_min: np.ndarray, q_max: np.ndarray, frames: tuple[str, ...]
) -> list[Potential]:
    """Joint-limit and wall potentials (each wall on every frame in ``frames``).

    Args:
        params: the potentials' parameters.
        q_min: lower limits over the model's full configuration [rad].
        q_max: upper limits [rad].
        frames: the model frames the walls repel (the task frames).
    """
    out: list[Potential] = []
    if params.gamma_q > 0:
        out.append(JointLimitPotential(q_min, q_max, params.joint_margin_rad, params.gamma_q))
    for wall in params.walls:
        for frame in frames:
            out.append(
                VirtualWall(
                    frame,
                    np.array(wall.centre_m),
                    np.array(wall.inward_normal),
                    params.wall_margin_m,
                    params.gamma_p,
                )
            )
    return out


KERNEL_ROW_WIDTH = 11
"""Columns of a potential's row for ``skills.control.dls_kernel.dls_step``."""


def kernel_rows(
    potentials: Sequence[Potential], frame_rows: Mapping[str, int], n_joints: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The potentials as rows of the compiled DLS step (``skills.control.dls_kernel`` module
    docstring), in order, with the joint-limit band's inner edges ``(rows, band_lo, band_hi)``.

    Args:
        potentials: the controller's potentials.
        frame_rows: the kernel's row of each frame the potentials name.
        n_joints: the model's configuration size (the band edges' length without a joint-limit
            potential).

    Returns:
        None when a potential is of another type, a frame has no row, or there are two
        joint-limit potentials (the kernel takes one band): the caller evaluates them in Python.
    """
    from skills.control.dls_kernel import JOINT_LIMIT, VIEW, WALL

    rows = np.zeros((len(potentials), KERNEL_ROW_WIDTH))
    band_lo = band_hi = np.zeros(n_joints)
    limits = 0
    for row, pot in zip(rows, potentials, strict=True):
        row[1] = pot.gain
        if isinstance(pot, JointLimitPotential):
            limits += 1
            row[0] = JOINT_LIMIT
            band_lo = np.array([lo for lo, _ in pot._bands])
            band_hi = np.array([hi for _, hi in pot._bands])
            if limits > 1 or band_lo.shape != (n_joints,):
                return None
        elif isinstance(pot, VirtualWall) and pot.frame in frame_rows:
            row[0], row[2] = WALL, frame_rows[pot.frame]
            row[3:6], row[6:9] = pot._centre, pot._normal
            row[9], row[10] = pot._margin, pot._plane[3]
        elif isinstance(pot, KeepInView) and pot.frame in frame_rows:
            row[0], row[2] = VIEW, frame_rows[pot.frame]
            row[3:6], row[6] = pot.target_xyz, pot._cos_max
        else:
            return None
    return rows, band_lo, band_hi
