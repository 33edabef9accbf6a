"""Generalized momentum observer of external joint torques (hybrid paper, eq. 10).

With ``p = M(q) dq`` and the dynamics ``M ddq + C dq + g = tau + tau_ext``, pinocchio's
factorisation ``dM/dt = C + C^T`` gives ``dp/dt = tau + C^T dq - g + tau_ext``. The residual::

    r(t) = K_O ( p(t) - p(0) - integral_0^t (tau + C^T dq - g + r) ds )

follows ``dr/dt = K_O (tau_ext - r)``: a first-order estimate of ``tau_ext`` with bandwidth
``K_O`` [1/s], needing no joint accelerations. Through the pseudo-inverse of the tip Jacobian's
transpose the residual gives the contact wrench at the tip, ``F = (J^T)^+ r`` (the wrench the
environment exerts on the robot, world axes, at the tip), the force measurement where no F/T
sensor exists.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field


class ObserverParams(BaseModel):
    """Momentum-observer parameters.

    ``gain_per_s`` = 100/s (10 ms time constant) follows a squeeze force step within a few
    ticks at 100 Hz and keeps the servo-rate torque noise of the Panda model below 0.1 N at
    the tip (the hybrid paper's K_O is of the same order).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    gain_per_s: float = Field(
        default=100.0, gt=0, le=1000, description="K_O, observer bandwidth on every joint [1/s]"
    )


def contact_wrench(J_tip: np.ndarray, tau_ext: np.ndarray, damping: float = 1e-8) -> np.ndarray:
    """Tip wrench (6,) ``(J^T)^+ tau_ext``: force [N] then torque [N m], world axes at the tip.

    Computed as ``(J J^T + damping I)^-1 J tau_ext``, the pseudo-inverse for a full-rank
    6 x n Jacobian (n >= 6), damped so that it stays bounded near singularities.
    """
    A = J_tip @ J_tip.T
    A.flat[:: A.shape[0] + 1] += damping
    return np.linalg.solve(A, J_tip @ tau_ext)


def contact_force(J_tip: np.ndarray, tau_ext: np.ndarray, rcond: float = 1e-4) -> np.ndarray:
    """Tip force (3,) [N] for a point contact: ``(J_v^T)^+ tau_ext`` with the linear rows only."""
    return np.linalg.pinv(J_tip[:3].T, rcond=rcond) @ tau_ext


class MomentumObserver:
    """Discrete-time generalized momentum observer (eq. 10), Euler-integrated per servo step.

    Internally ``p(0) + integral`` is kept as one running sum (equal to the two terms to
    rounding). The arithmetic is :func:`skills.control.hybrid_kernel.momentum_update`, the
    same compiled function the hybrid controller's servo step runs on :attr:`state`.
    """

    def __init__(self, n_joints: int, params: ObserverParams | None = None) -> None:
        self.params = params or ObserverParams()
        self._n = int(n_joints)
        self.state = np.zeros(2 * self._n + 1)
        """``[base (n), r (n), started]``, updated in place by every step (see
        ``momentum_update``); all zeros: not started."""

    @property
    def residual(self) -> np.ndarray:
        """The latest external-torque estimate r [N m], shape (n,) (a copy)."""
        return self.state[self._n : 2 * self._n].copy()

    def reset(self) -> None:
        """Restart: the next update takes the current momentum as p(0)."""
        self.state[:] = 0.0

    def update(
        self,
        M: np.ndarray,
        C: np.ndarray,
        g: np.ndarray,
        dq: np.ndarray,
        tau: np.ndarray,
        dt_s: float,
    ) -> np.ndarray:
        """One step with the motor torque ``tau`` applied over the last period; returns r.

        Args:
            M: mass matrix (n, n) (its upper triangle is read). C: Coriolis matrix (n, n),
                pinocchio's factorisation. g: gravity torque (n,). dq: joint velocities (n,).
                tau: motor torque (n,) [N m]. dt_s: step [s].

        Returns:
            r [N m], a fresh array (never written by the observer afterwards).
        """
        return self.update_net(M, C, dq, np.asarray(tau, dtype=float) - g, dt_s)

    def update_net(
        self, M: np.ndarray, C: np.ndarray, dq: np.ndarray, tau_net: np.ndarray, dt_s: float
    ) -> np.ndarray:
        """:meth:`update` with ``tau_net = tau - g``, the motor torque not holding up the arm.

        A drive that adds g(q) to the commanded torque itself makes ``tau_net`` the commanded
        torque: the controller then needs no g at all.
        """
        from skills.control.hybrid_kernel import momentum_update  # numba: on first use

        momentum_update(
            np.asarray(M, dtype=float),
            np.asarray(C, dtype=float),
            np.asarray(dq, dtype=float),
            np.asarray(tau_net, dtype=float),
            float(dt_s),
            self.params.gain_per_s,
            self.state,
        )
        return self.residual
