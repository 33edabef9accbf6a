"""Hybrid force/impedance: adaptive factors, J_cr, force regulation on a simulated contact."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ambidex.servo import ServoInput
from skills.control.hybrid import (
    HybridForceImpedance,
    HybridParams,
    rho_frc,
    rho_imp,
    shift_jacobian,
)
from skills.kinematics.model import RobotModel


def test_adaptive_factors_follow_their_distances() -> None:
    assert rho_imp(0.05, 0.01) == 1.0 and rho_imp(0.0, 0.01) == 0.0
    assert 0.0 < rho_imp(0.005, 0.01) < 1.0
    assert rho_frc(0.0, 0.05) == 1.0 and rho_frc(0.10, 0.05) == 0.0
    assert rho_frc(0.025, 0.05) == pytest.approx(0.5)


def test_point_of_interest_jacobian_matches_finite_differences(
    panda_arm: tuple[RobotModel, tuple[str, ...], np.ndarray],
) -> None:
    model, _, q0 = panda_arm
    r_tip = np.array([0.0, 0.05, 0.2])

    def point(q: np.ndarray) -> np.ndarray:
        T = model.frame_pose(q, "left_tip")
        return T[:3, 3] + T[:3, :3] @ r_tip

    T = model.frame_pose(q0, "left_tip")
    Jcr = shift_jacobian(model.frame_jacobian(q0, "left_tip"), T[:3, :3] @ r_tip)
    h = 1e-6
    fd = np.array([(point(q0 + h * e) - point(q0 - h * e)) / (2 * h) for e in np.eye(7)]).T
    np.testing.assert_allclose(Jcr[:3], fd, atol=1e-7)


def _simulate(
    model: RobotModel,
    names: tuple[str, ...],
    q0: np.ndarray,
    ctl: HybridForceImpedance,
    wall_depth_m: float | None,
    seconds: float,
) -> list[float]:
    """Pinocchio forward dynamics at 1 kHz with a stiff spring wall ahead of the tip."""
    pm, pd = model.pin_model, model.pin_model.createData()
    T0 = model.frame_pose(q0, "left_tip")
    z0, p0 = T0[:3, 2].copy(), T0[:3, 3].copy()
    q, dq, tau_prev, dt = q0.copy(), np.zeros(7), model.gravity(q0), 1e-3
    forces = []
    for k in range(int(seconds / dt)):
        T = model.frame_pose(q, "left_tip")
        J = model.frame_jacobian(q, "left_tip")
        f = 0.0
        if wall_depth_m is not None:
            pen = float((T[:3, 3] - p0) @ z0) - wall_depth_m
            f = 5000.0 * max(0.0, pen) + (
                50.0 * max(0.0, float(J[:3] @ dq @ z0)) if pen > 0 else 0.0
            )
        forces.append(f)
        tau_ext = J[:3].T @ (-f * z0)
        inp = ServoInput(k * dt, dt, names, q.copy(), dq.copy(), tau_prev, tau_prev)
        tau = ctl.step(inp)
        tau_prev = tau
        dq = dq + pin.aba(pm, pd, q, dq, tau + tau_ext) * dt
        q = q + dq * dt
    return forces


def test_hybrid_regulates_the_contact_force_to_f_d_against_a_wall(
    panda_arm: tuple[RobotModel, tuple[str, ...], np.ndarray],
) -> None:
    model, names, q0 = panda_arm
    ctl = HybridForceImpedance(model, names, "left_tip", HybridParams(force_n=10.0))
    T = model.frame_pose(q0, "left_tip")
    target = T.copy()
    target[:3, 3] += 0.02 * T[:3, 2]  # contact target 2 cm ahead, the wall 1.5 cm ahead
    ctl.set_target(target)
    forces = _simulate(model, names, q0, ctl, 0.015, 3.0)
    tail = np.array(forces[-500:])
    assert abs(tail.mean() - 10.0) < 1.0
    assert abs(ctl.status.contact_force_n - 10.0) < 1.0  # the observer agrees with the wall


def test_rho_frc_disables_force_control_when_the_tip_is_10_cm_away(
    panda_arm: tuple[RobotModel, tuple[str, ...], np.ndarray],
) -> None:
    model, names, q0 = panda_arm
    ctl = HybridForceImpedance(model, names, "left_tip")
    T = model.frame_pose(q0, "left_tip")
    target = T.copy()
    target[:3, 3] += 0.10 * T[:3, 2]
    ctl.set_target(target)
    z = np.zeros(7)
    ctl.step(ServoInput(0.0, 1e-3, names, q0, z, model.gravity(q0), model.gravity(q0)))
    assert ctl.status.rho_frc == 0.0 and ctl.status.force_command_n == 0.0
    assert ctl.status.rho_imp == 1.0
    near = T.copy()
    near[:3, 3] += 0.001 * T[:3, 2]
    ctl.set_target(near)
    ctl.step(ServoInput(1e-3, 1e-3, names, q0, z, model.gravity(q0), model.gravity(q0)))
    assert ctl.status.rho_frc > 0.99 and ctl.status.force_command_n > 9.0
