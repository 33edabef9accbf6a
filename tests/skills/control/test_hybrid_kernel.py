"""The compiled hybrid step's parts against their numpy formulations on the Panda model."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.control import hybrid_kernel
from skills.control.hybrid import cosine_step, task_inertia
from skills.kinematics.model import RobotModel


def _upper_only(M: np.ndarray) -> np.ndarray:
    """M with garbage below the diagonal, as pinocchio's crba leaves its buffer."""
    U = M.copy()
    U[np.tril_indices(M.shape[0], -1)] = 1e6
    return U


def test_task_inertia_equals_the_numpy_formulas_reading_only_the_upper_triangle(
    panda_arm: tuple[RobotModel, tuple[str, ...], np.ndarray],
) -> None:
    model, _, q0 = panda_arm
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = q0 + rng.normal(scale=0.3, size=7)
        M, J = model.mass_matrix(q), model.frame_jacobian(q, "left_tip")
        A = J @ np.linalg.solve(M, J.T) + 1e-6 * np.eye(6)
        w, V = np.linalg.eigh(A)
        Lam = (V / w) @ V.T
        ti = task_inertia(_upper_only(M), J)
        np.testing.assert_allclose(ti.inertia, Lam, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ti.inertia_sqrt, (V / np.sqrt(w)) @ V.T, rtol=1e-9, atol=1e-9)
        N = np.eye(7) - J.T @ Lam @ J @ np.linalg.inv(M)
        np.testing.assert_allclose(ti.nullspace, N, atol=1e-9)
        np.testing.assert_allclose(
            ti.jacobian_pinv_t, np.linalg.solve(J @ J.T + 1e-8 * np.eye(6), J), atol=1e-9
        )


def test_task_inertia_refuses_a_mass_matrix_that_is_not_positive_definite() -> None:
    M = np.eye(7)
    M[3, 3] = -1.0
    with pytest.raises(SkillError, match="not positive definite"):
        task_inertia(M, np.eye(6, 7))


def test_momentum_update_equals_eq_10_in_numpy(
    panda_arm: tuple[RobotModel, tuple[str, ...], np.ndarray],
) -> None:
    model, _, q0 = panda_arm
    rng = np.random.default_rng(7)
    state = np.zeros(15)
    base, r, q, dt, K = np.zeros(7), np.zeros(7), q0.copy(), 1e-3, 100.0
    for k in range(40):
        dq = rng.normal(size=7)
        M, C = model.mass_matrix(q), model.coriolis(q, dq)
        tau_net = rng.normal(size=7)
        hybrid_kernel.momentum_update(_upper_only(M), C, dq, tau_net, dt, K, state)
        if k == 0:
            base = M @ dq
        else:
            base = base + dt * (tau_net + C.T @ dq + r)
            r = K * (M @ dq - base)
        np.testing.assert_allclose(state[7:14], r, rtol=1e-10, atol=1e-10)
        q = q + dt * dq


def test_the_compiled_cosine_step_is_the_documented_one() -> None:
    for s in (-1.0, 0.0, 0.25, 0.5, 0.9, 1.0, 3.0):
        assert hybrid_kernel.cosine_step(s) == cosine_step(s)
