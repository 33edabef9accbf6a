"""The compiled rigid-body terms against pinocchio, and the hybrid step on them."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from ambidex.servo import ServoInput
from skills.control import dynamics_kernel
from skills.control.hybrid import HybridForceImpedance, HybridParams
from skills.kinematics.model import RobotModel


def _terms(model: RobotModel, frame: str, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, ...]:
    """(M, C, T, J, g) from the compiled kernel."""
    tree = model.kinematic_tree([frame])
    assert tree is not None
    packed = dynamics_kernel.pack(tree, model.body_inertias())
    nv = q.shape[0]
    M, C, J, g = (
        np.full((nv, nv), np.nan),
        np.full((nv, nv), np.nan),
        np.empty((6, nv)),
        np.empty(nv),
    )
    T = np.empty((4, 4))
    dynamics_kernel.servo_terms_packed(q, dq, *packed, M, C, T, J, g, True)
    return M, C, T, J, g


def _check_against_pinocchio(
    model: RobotModel, frame: str, q0: np.ndarray, seed: int, trials: int
) -> None:
    rng = np.random.default_rng(seed)
    fid = model.frame_id(frame)
    for _ in range(trials):
        q = q0 + rng.normal(scale=0.6, size=q0.shape[0])
        dq = rng.normal(scale=1.5, size=q0.shape[0])
        M, C, T, J, g = _terms(model, frame, q, dq)
        U, Cp, Tp, Jp = model.servo_terms(q, dq, fid)
        Mp = np.triu(U) + np.triu(U, 1).T
        np.testing.assert_allclose(M, Mp, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(M, M.T)
        np.testing.assert_allclose(C, Cp, rtol=0, atol=1e-12)
        np.testing.assert_allclose(T, Tp, rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, Jp, rtol=0, atol=1e-12)
        np.testing.assert_allclose(g, model.gravity(q), rtol=0, atol=1e-11)
        assert np.abs(C).max() > 0.1  # a state that moves: C is not trivially zero


def test_panda_terms_equal_pinocchios_on_random_states_at_a_point_of_interest(
    panda_arm: tuple[RobotModel, tuple[str, ...], np.ndarray],
) -> None:
    model, _, q0 = panda_arm
    T = np.eye(4)
    T[:3, 3] = (0.01, -0.02, 0.03)
    _check_against_pinocchio(model.with_frame("poi", "left_tip", T), "poi", q0, seed=1, trials=6)


def test_torso_terms_equal_pinocchios_on_a_branched_tree(
    torso_model: RobotModel, torso_home: np.ndarray
) -> None:
    # the torso's joints carry both arms: a tree, not a chain; the frame is on one branch
    _check_against_pinocchio(torso_model, "right_gripper", torso_home, seed=2, trials=3)


def test_coriolis_matrix_satisfies_dm_dt_equals_c_plus_c_transpose(
    panda_arm: tuple[RobotModel, tuple[str, ...], np.ndarray],
) -> None:
    model, _, q0 = panda_arm
    rng = np.random.default_rng(4)
    dq = rng.normal(size=7)
    h = 1e-6
    Mp, *_ = _terms(model, "left_tip", q0 + h * dq, dq)
    Mm, *_ = _terms(model, "left_tip", q0 - h * dq, dq)
    _, C, *_ = _terms(model, "left_tip", q0, dq)
    np.testing.assert_allclose((Mp - Mm) / (2 * h), C + C.T, atol=1e-7)


def test_pack_rejects_a_frame_out_of_range_and_inertias_of_another_tree(
    panda_arm: tuple[RobotModel, tuple[str, ...], np.ndarray],
) -> None:
    model, _, _ = panda_arm
    tree = model.kinematic_tree(["left_tip"])
    assert tree is not None
    inertias = model.body_inertias()
    with pytest.raises(SkillError, match="frame 1 not in"):
        dynamics_kernel.pack(tree, inertias, frame=1)
    with pytest.raises(SkillError, match="bodies for 7 joints"):
        dynamics_kernel.pack(tree, inertias._replace(masses=inertias.masses[:6]))


@pytest.mark.parametrize("gravity", [False, True])
def test_hybrid_steps_on_the_compiled_terms_equal_the_pinocchio_steps_to_rounding(
    panda_arm: tuple[RobotModel, tuple[str, ...], np.ndarray], gravity: bool
) -> None:
    model, names, q0 = panda_arm
    params = HybridParams(gravity_compensation=gravity)
    compiled = HybridForceImpedance(model, names, "left_tip", params)
    reference = HybridForceImpedance(model, names, "left_tip", params)
    assert compiled.compiled_dynamics
    reference.compiled_dynamics = False
    for ctl in (compiled, reference):
        ctl.set_force(10.0)
        T = ctl.point_pose(q0)
        T[:3, 3] += 0.01 * T[:3, 2]
        ctl.set_target(T)
    rng = np.random.default_rng(5)
    tau_prev = np.zeros(7)
    for k in range(40):  # past several task-inertia refreshes and the observer's start
        q = q0 + 0.01 * rng.normal(size=7)
        dq = 0.2 * rng.normal(size=7)
        inp = ServoInput(k * 1e-3, 1e-3, names, q, dq, tau_prev, tau_prev)
        tau_c, tau_r = compiled.step(inp), reference.step(inp)
        np.testing.assert_allclose(tau_c, tau_r, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(
            compiled.status.point_pose, reference.status.point_pose, rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(
            compiled.observer.state, reference.observer.state, rtol=1e-9, atol=1e-9
        )
        assert compiled.status.rho_frc == pytest.approx(reference.status.rho_frc, abs=1e-9)
        tau_prev = tau_c
    assert abs(compiled.status.contact_force_n) > 0.0
