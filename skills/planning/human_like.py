"""Human-like Cartesian point-to-point planner from an fPCA basis (hybrid paper, eq. 11).

Per Cartesian axis, ``x(t) = x_bar + S0(tau) + sum_{i=1..5} alpha_i S_i(tau)`` with
``tau = t / T``. The six unknowns ``(x_bar, alpha_1..alpha_5)`` come from the 6 x 6 linear
boundary-value system: position, velocity and acceleration at ``t = 0`` and ``t = T``
(velocities scale by ``1/T``, accelerations by ``1/T^2``). The basis is a data file
(:mod:`skills.planning.fpca`); the orientation follows a minimum-jerk geodesic between the start
and goal orientations. :class:`MinimumJerkPlan` is the straight-line minimum-jerk reach (Flash
and Hogan 1985) with the same interface, for short guarded moves (the final touch of a squeeze).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.spatial.transform import Rotation

from ambidex.errors import SkillError
from skills.control.orientation import (
    matrix_from_rotation_vector,
    rodrigues_rows,
    rotation_vector,
)
from skills.planning.fpca import FunctionalBasis, default_basis

TABLE_DT_S = 1e-3
"""Resolution of the position table behind :meth:`HumanLikePlan.pose_at` [s]."""


def minimum_jerk(s: float) -> float:
    """The minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` on ``s`` clipped to [0, 1]."""
    s = min(1.0, max(0.0, s))
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


@dataclass(frozen=True)
class BoundaryState:
    """Position [m], velocity [m/s] and acceleration [m/s^2] of one axis at one end."""

    position: float
    velocity: float = 0.0
    acceleration: float = 0.0


def boundary_system(basis: FunctionalBasis, duration_s: float) -> np.ndarray:
    """The 6 x 6 matrix of the BVP: rows (x(0), x(T), v(0), v(T), a(0), a(T)), columns
    (x_bar, alpha_1..alpha_5)."""
    if basis.n_components != 5:
        raise SkillError(
            f"the planner needs 5 principal functions, the basis has {basis.n_components}"
        )
    return _system(_ends(basis), duration_s)


def _ends(basis: FunctionalBasis) -> tuple[np.ndarray, ...]:
    """``d^k S_i / d tau^k`` at ``tau = 0, 1`` for k = 0, 1, 2: shapes (6, 2)."""
    return tuple(basis.evaluate(np.array([0.0, 1.0]), d) for d in range(3))


def _system(ends: tuple[np.ndarray, ...], duration_s: float) -> np.ndarray:
    """:func:`boundary_system` from the basis values at the ends (:func:`_ends`)."""
    A = np.zeros((6, 6))
    for d in range(3):
        A[2 * d : 2 * d + 2, 1:] = ends[d][1:].T / duration_s**d
    A[0:2, 0] = 1.0
    return A


def solve_axis(
    basis: FunctionalBasis, start: BoundaryState, goal: BoundaryState, duration_s: float
) -> np.ndarray:
    """``(x_bar, alpha_1..alpha_5)`` for one axis (shape (6,))."""
    if duration_s <= 0:
        raise SkillError(f"planner: duration must be > 0, got {duration_s}")
    A = boundary_system(basis, duration_s)
    b = np.array(
        [
            start.position,
            goal.position,
            start.velocity,
            goal.velocity,
            start.acceleration,
            goal.acceleration,
        ]
    )
    for d in range(3):
        s0 = basis.evaluate(np.array([0.0, 1.0]), d)[0] / duration_s**d
        b[2 * d : 2 * d + 2] -= s0
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError as e:
        raise SkillError("planner: the fPCA basis gives a singular boundary system") from e


@dataclass(frozen=True)
class CartesianSample:
    """Planned state at one time: position (3,) [m], velocity (3,) [m/s],
    acceleration (3,) [m/s^2], and the pose (4x4)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    pose: np.ndarray


class HumanLikePlan:
    """A planned reach: per-axis weights and the orientation geodesic."""

    def __init__(
        self,
        basis: FunctionalBasis,
        weights: np.ndarray,
        duration_s: float,
        R_start: np.ndarray,
        R_goal: np.ndarray,
    ) -> None:
        self._basis = basis
        self.weights = np.array(weights)  # (3, 6): per axis (x_bar, alpha_1..5)
        self.weights.setflags(write=False)
        self.duration_s = float(duration_s)
        self._R0 = np.array(R_start, dtype=float)
        self._rotvec = rotation_vector(self._R0.T @ np.asarray(R_goal, dtype=float))
        self._rotation = _Geodesic(self._R0, self._rotvec)
        self._table: np.ndarray | None = None
        self._rows: list[list[float]] = []  # the table's rows as floats
        self._vtable: np.ndarray | None = None
        self._table_t = np.zeros(0)

    def axis_values(self, t_s: np.ndarray | float, derivative: int = 0) -> np.ndarray:
        """d^k x / dt^k of the three axes at times ``t_s``: shape (3, len(t))."""
        tau = np.clip(np.atleast_1d(np.asarray(t_s, dtype=float)) / self.duration_s, 0.0, 1.0)
        S = self._basis.evaluate(tau, derivative) / self.duration_s**derivative
        out = self.weights[:, 1:] @ S[1:] + S[0][None, :]
        if derivative == 0:
            out += self.weights[:, :1]
        return out

    def pose_at(self, t_s: float) -> np.ndarray:
        """The planned pose (4x4) at ``t_s`` (clamped to [0, T]) for servo loops.

        Positions come from a table of the exact path at ``TABLE_DT_S`` with linear
        interpolation (error below 1e-7 m for reaching motions); :meth:`sample` is exact. The
        interpolation is taken on floats (numpy's elementwise operations, the same floats), the
        rotation by :class:`_Geodesic`; the result is a new array.
        """
        if self._table is None:
            n = max(2, int(np.ceil(self.duration_s / TABLE_DT_S)) + 1)
            self._table_t = np.linspace(0.0, self.duration_s, n)
            self._table = self.axis_values(self._table_t, 0).T.copy()
            self._rows = self._table.tolist()
        rows = self._rows
        s = min(max(t_s / self.duration_s, 0.0), 1.0)
        u = s * (len(rows) - 1)
        k = min(int(u), len(rows) - 2)
        a = u - k
        b = 1.0 - a
        (x0, y0, z0), (x1, y1, z1) = rows[k], rows[k + 1]
        s = 10 * s**3 - 15 * s**4 + 6 * s**5
        return _pose(self._rotation.rows_at(s), b * x0 + a * x1, b * y0 + a * y1, b * z0 + a * z1)

    def velocity_at(self, t_s: float) -> np.ndarray:
        """The planned linear velocity (3,) [m/s] at ``t_s`` (zero outside [0, T]).

        From a table at ``TABLE_DT_S`` with linear interpolation, like :meth:`pose_at`.
        """
        if t_s < 0.0 or t_s > self.duration_s:
            return np.zeros(3)
        if self._vtable is None:
            n = max(2, int(np.ceil(self.duration_s / TABLE_DT_S)) + 1)
            self._vtable = self.axis_values(np.linspace(0.0, self.duration_s, n), 1).T.copy()
        u = t_s / self.duration_s * (self._vtable.shape[0] - 1)
        k = min(int(u), self._vtable.shape[0] - 2)
        a = u - k
        return np.asarray((1.0 - a) * self._vtable[k] + a * self._vtable[k + 1])

    def samples(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact poses (m, 4, 4) and linear velocities (m, 3) [m/s] at times ``t_s`` (m,) [s]
        (clamped to [0, T]; velocity zero outside), vectorised for sending a plan as samples."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        poses = _geodesic(self._R0, self._rotvec, _minimum_jerk_array(t / self.duration_s))
        poses[:, :3, 3] = self.axis_values(t, 0).T
        v = self.axis_values(t, 1).T
        v[(t < 0.0) | (t > self.duration_s)] = 0.0
        return poses, v

    def sample(self, t_s: float) -> CartesianSample:
        """Planned state at ``t_s`` (clamped to [0, T])."""
        p = self.axis_values(t_s, 0)[:, 0]
        v = self.axis_values(t_s, 1)[:, 0]
        a = self.axis_values(t_s, 2)[:, 0]
        s = min(max(t_s / self.duration_s, 0.0), 1.0)
        s = 10 * s**3 - 15 * s**4 + 6 * s**5
        T = np.eye(4)
        T[:3, :3] = self._R0 @ matrix_from_rotation_vector(s * self._rotvec)
        T[:3, 3] = p
        return CartesianSample(p, v, a, T)


class HumanLikePlanner:
    """Plans reaches with the fPCA basis (default: the shipped synthetic basis, read once per
    process)."""

    def __init__(self, basis: FunctionalBasis | None = None) -> None:
        self.basis = basis if basis is not None else default_basis()
        if self.basis.n_components != 5:
            raise SkillError(
                f"the planner needs 5 principal functions, the basis has {self.basis.n_components}"
            )
        self._ends = _ends(self.basis)

    def plan(
        self,
        T_start: np.ndarray,
        T_goal: np.ndarray,
        duration_s: float,
        start_velocity: np.ndarray | None = None,
        goal_velocity: np.ndarray | None = None,
    ) -> HumanLikePlan:
        """A reach from ``T_start`` to ``T_goal`` (4x4) in ``duration_s`` [s].

        Velocities [m/s] default to rest; accelerations at both ends are zero.
        """
        if duration_s <= 0:
            raise SkillError(f"planner: duration must be > 0, got {duration_s}")
        v0 = np.zeros(3) if start_velocity is None else np.asarray(start_velocity, dtype=float)
        v1 = np.zeros(3) if goal_velocity is None else np.asarray(goal_velocity, dtype=float)
        p0, p1 = np.asarray(T_start)[:3, 3], np.asarray(T_goal)[:3, 3]
        # the three axes' boundary-value systems share A: one solve with three right-hand
        # sides (rows x(0), x(T), v(0), v(T), a(0), a(T); accelerations zero at both ends)
        b = np.zeros((6, 3))
        b[0], b[1], b[2], b[3] = p0, p1, v0, v1
        for d in range(3):
            b[2 * d : 2 * d + 2] -= (self._ends[d][0] / duration_s**d)[:, None]
        try:
            weights = np.linalg.solve(_system(self._ends, duration_s), b).T
        except np.linalg.LinAlgError as e:
            raise SkillError("planner: the fPCA basis gives a singular boundary system") from e
        return HumanLikePlan(
            self.basis, weights, duration_s, np.asarray(T_start)[:3, :3], np.asarray(T_goal)[:3, :3]
        )


def _minimum_jerk_array(s: np.ndarray) -> np.ndarray:
    """:func:`minimum_jerk` on an array of ``s``."""
    s = np.clip(s, 0.0, 1.0)
    return np.asarray(s**3 * (10.0 - 15.0 * s + 6.0 * s**2))


def _geodesic(R0: np.ndarray, rotvec: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Poses (m, 4, 4) with rotations ``R0 exp(s_i rotvec)`` and zero translation."""
    T = np.zeros((s.size, 4, 4))
    T[:, 3, 3] = 1.0
    T[:, :3, :3] = R0 @ Rotation.from_rotvec(s[:, None] * rotvec[None, :]).as_matrix()
    return T


_Rows = tuple[tuple[float, float, float], ...]


class _Geodesic:
    """Rotations ``R0 exp(s r)`` along a plan's geodesic (``R0`` 3x3, ``r`` the rotation vector
    [rad] from the start to the goal orientation), as rows of floats.

    ``exp`` is Rodrigues on floats (:func:`rodrigues_rows`, what
    :func:`matrix_from_rotation_vector` computes) and the product ``R0 exp(.)`` stays numpy's
    3x3 matmul, so the rows are the bits of ``R0 @ matrix_from_rotation_vector(s * r)``. When
    ``r`` is exactly zero (what the hybrid leaves' pure translations give: ``R0^T R0`` comes out
    symmetric to the bit, its vector part zero), ``s r`` is the same signed zeros for every
    finite ``s >= +0``: the product is the same every time and is computed once. Any other ``r``
    (however small) takes the full formula.
    """

    def __init__(self, R0: np.ndarray, rotvec: np.ndarray) -> None:
        self._R0 = R0
        self._r = tuple(np.asarray(rotvec, dtype=float).reshape(3).tolist())
        self._fixed: _Rows | None = None
        if not any(self._r):
            self._fixed = self._product(*self._r)

    def rows_at(self, s: float) -> _Rows:
        """Rows of ``R0 exp(s r)`` for the profile value ``s``."""
        if self._fixed is not None and math.isfinite(s) and math.copysign(1.0, s) > 0.0:
            return self._fixed
        rx, ry, rz = self._r
        return self._product(s * rx, s * ry, s * rz)

    def _product(self, rx: float, ry: float, rz: float) -> _Rows:
        """Rows of ``R0 @ exp([rx, ry, rz])``."""
        R = self._R0 @ np.array(rodrigues_rows(rx, ry, rz))
        return tuple(tuple(row) for row in R.tolist())


def _pose(rows: _Rows, x: float, y: float, z: float) -> np.ndarray:
    """The 4x4 pose with rotation ``rows`` and translation ``(x, y, z)`` [m] (a new array)."""
    (a, b, c), (d, e, f), (g, h, i) = rows
    return np.array(((a, b, c, x), (d, e, f, y), (g, h, i, z), (0.0, 0.0, 0.0, 1.0)), dtype=float)


class MinimumJerkPlan:
    """Straight-line minimum-jerk motion between two poses, orientation along the geodesic."""

    def __init__(self, T_start: np.ndarray, T_goal: np.ndarray, duration_s: float) -> None:
        """Args:
        T_start: start pose (4x4, copied).
        T_goal: goal pose (4x4, copied).
        duration_s: duration [s] (> 0).
        """
        if duration_s <= 0:
            raise SkillError(f"minimum-jerk plan: duration must be > 0, got {duration_s}")
        self.duration_s = float(duration_s)
        self._p0 = np.array(T_start, dtype=float)[:3, 3]
        self._dp = np.array(T_goal, dtype=float)[:3, 3] - self._p0
        self._R0 = np.array(T_start, dtype=float)[:3, :3]
        self._rotvec = rotation_vector(self._R0.T @ np.asarray(T_goal, dtype=float)[:3, :3])
        self._p0_floats = tuple(self._p0.tolist())
        self._dp_floats = tuple(self._dp.tolist())
        self._rotation = _Geodesic(self._R0, self._rotvec)

    def pose_at(self, t_s: float) -> np.ndarray:
        """The pose (4x4, a new array) at ``t_s`` (clamped to [0, T]).

        Servo leaves ask every tick: the translation ``p0 + s dp`` is taken on floats (numpy's
        elementwise operations, the same floats) and the rotation by :class:`_Geodesic`.
        """
        s = minimum_jerk(t_s / self.duration_s)
        (x0, y0, z0), (dx, dy, dz) = self._p0_floats, self._dp_floats
        return _pose(self._rotation.rows_at(s), x0 + s * dx, y0 + s * dy, z0 + s * dz)

    def velocity_at(self, t_s: float) -> np.ndarray:
        """The linear velocity (3,) [m/s] at ``t_s`` (zero outside [0, T])."""
        u = t_s / self.duration_s
        if u <= 0.0 or u >= 1.0:
            return np.zeros(3)
        rate = 30.0 * u**2 * (1.0 - u) ** 2 / self.duration_s
        dx, dy, dz = self._dp_floats
        return np.array((rate * dx, rate * dy, rate * dz))

    def samples(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Poses (m, 4, 4) and linear velocities (m, 3) [m/s] at times ``t_s`` (m,) [s]."""
        u = np.asarray(t_s, dtype=float).reshape(-1) / self.duration_s
        poses = _geodesic(self._R0, self._rotvec, _minimum_jerk_array(u))
        poses[:, :3, 3] = self._p0 + _minimum_jerk_array(u)[:, None] * self._dp
        rate = np.where((u > 0.0) & (u < 1.0), 30.0 * u**2 * (1.0 - u) ** 2 / self.duration_s, 0.0)
        return poses, rate[:, None] * self._dp[None, :]


class GuardedApproachParams(BaseModel):
    """A guarded move onto a contact (:class:`GuardedApproachPlan`).

    The creep speed of 2 cm/s touches the soft tips at under 1.5 f_d for f_d = 10 N; starting
    1.5 cm short and going 3 cm past covers the few millimetres a one-view box estimate is off.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    duration_s: float = Field(
        default=1.0, gt=0, le=10, description="minimum-jerk time to where the creep starts [s]"
    )
    near_m: float = Field(
        default=0.015, ge=0, le=0.1, description="creep starts this far short [m]"
    )
    speed_m_s: float = Field(
        default=0.02, gt=0, le=0.2, description="creep speed along the normal [m/s]"
    )
    overshoot_m: float = Field(
        default=0.03, ge=0, le=0.1, description="creep ends this far past the contact [m]"
    )


class GuardedApproachPlan:
    """A guarded move onto a contact: minimum jerk to a point ``near_m`` short of it, then a
    constant creep at ``speed_m_s`` along the contact's z axis, up to ``overshoot_m`` past it.

    The creep is meant to be stopped by touch detection (the caller's); the slow, steady speed
    makes the touch gentle wherever the real surface lies within the creep.
    """

    def __init__(
        self,
        T_start: np.ndarray,
        T_contact: np.ndarray,
        duration_s: float,
        near_m: float = 0.015,
        speed_m_s: float = 0.02,
        overshoot_m: float = 0.03,
    ) -> None:
        """Args:
        T_start: start pose (4x4).
        T_contact: contact pose (4x4), z into the surface.
        duration_s: duration of the minimum-jerk part [s] (> 0).
        near_m: where the creep starts, short of the contact along z [m] (>= 0).
        speed_m_s: creep speed [m/s] (> 0).
        overshoot_m: how far past the contact the creep goes [m] (>= 0).
        """
        if speed_m_s <= 0 or near_m < 0 or overshoot_m < 0:
            raise SkillError(
                f"guarded approach: need speed > 0, near >= 0, overshoot >= 0; got "
                f"{speed_m_s}, {near_m}, {overshoot_m}"
            )
        self._z = np.array(T_contact, dtype=float)[:3, 2]
        self._T_near = np.array(T_contact, dtype=float)
        self._T_near[:3, 3] -= near_m * self._z
        self._move = MinimumJerkPlan(T_start, self._T_near, duration_s)
        self._speed = float(speed_m_s)
        self.creep_start_s = float(duration_s)
        self.duration_s = self.creep_start_s + (near_m + overshoot_m) / self._speed

    @classmethod
    def from_params(
        cls, T_start: np.ndarray, T_contact: np.ndarray, params: GuardedApproachParams
    ) -> GuardedApproachPlan:
        """The plan from a start pose to a contact pose (4x4 each) with ``params``."""
        return cls(
            T_start,
            T_contact,
            params.duration_s,
            params.near_m,
            params.speed_m_s,
            params.overshoot_m,
        )

    def pose_at(self, t_s: float) -> np.ndarray:
        """The pose (4x4) at ``t_s`` (clamped to [0, T])."""
        if t_s <= self.creep_start_s:
            return self._move.pose_at(t_s)
        T = self._T_near.copy()
        T[:3, 3] += self._speed * (min(t_s, self.duration_s) - self.creep_start_s) * self._z
        return T

    def velocity_at(self, t_s: float) -> np.ndarray:
        """The linear velocity (3,) [m/s] at ``t_s`` (zero outside [0, T])."""
        if t_s <= self.creep_start_s:
            return self._move.velocity_at(t_s)
        if t_s >= self.duration_s:
            return np.zeros(3)
        return np.asarray(self._speed * self._z)

    def samples(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Poses (m, 4, 4) and linear velocities (m, 3) [m/s] at times ``t_s`` (m,) [s]."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        poses, v = self._move.samples(t)
        creep = t > self.creep_start_s
        travel = self._speed * (np.minimum(t[creep], self.duration_s) - self.creep_start_s)
        poses[creep] = self._T_near
        poses[creep, :3, 3] += travel[:, None] * self._z[None, :]
        v[creep] = 0.0
        v[creep & (t < self.duration_s)] = self._speed * self._z
        return poses, v
