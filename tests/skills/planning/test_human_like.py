"""fPCA planner: boundary conditions, basis file, extraction."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.planning.fpca import (
    DEFAULT_BASIS_PATH,
    build_default_basis,
    extract_basis,
    load_basis,
    minimum_jerk_training_set,
    save_basis,
)
from skills.planning.human_like import BoundaryState, HumanLikePlanner, solve_axis


@pytest.mark.parametrize("duration_s", [0.6, 1.5, 4.0])
def test_planner_meets_position_velocity_and_acceleration_boundaries_to_1e_9(
    duration_s: float,
) -> None:
    planner = HumanLikePlanner()
    T0, T1 = np.eye(4), np.eye(4)
    T0[:3, 3] = [0.4, 0.2, 0.9]
    T1[:3, 3] = [0.6, -0.25, 1.2]
    v1 = np.array([0.0, 0.05, -0.02])
    plan = planner.plan(T0, T1, duration_s, goal_velocity=v1)
    for t, p, v in ((0.0, T0[:3, 3], np.zeros(3)), (duration_s, T1[:3, 3], v1)):
        s = plan.sample(t)
        np.testing.assert_allclose(s.position, p, atol=1e-9, rtol=0)
        np.testing.assert_allclose(s.velocity, v, atol=1e-9, rtol=0)
        np.testing.assert_allclose(s.acceleration, 0.0, atol=1e-9, rtol=0)


def test_planned_reach_is_bell_shaped_and_monotone() -> None:
    planner = HumanLikePlanner()
    T1 = np.eye(4)
    T1[:3, 3] = [0.3, 0.0, 0.0]
    plan = planner.plan(np.eye(4), T1, 1.2)
    t = np.linspace(0.0, 1.2, 241)
    v = plan.axis_values(t, 1)[0]
    assert np.all(v >= -1e-3)  # no reversal
    assert 0.3 < t[np.argmax(v)] / 1.2 < 0.6  # human reaches peak near mid-movement


def test_shipped_basis_is_the_documented_synthetic_extraction() -> None:
    shipped = load_basis(DEFAULT_BASIS_PATH)
    assert "NOT human data" in shipped.source
    rebuilt = build_default_basis()
    np.testing.assert_allclose(shipped.coefficients, rebuilt.coefficients, atol=1e-10)
    assert shipped.n_components == 5


def test_extraction_recovers_the_mean_and_orders_components_by_variance(tmp_path) -> None:
    data = minimum_jerk_training_set(n=60, seed=3)
    basis = extract_basis(data, source="test")
    assert np.all(np.diff(basis.eigenvalues) <= 0)
    tau = np.linspace(0, 1, 200)
    mean_samples = np.mean([x for _, x in data], axis=0)
    np.testing.assert_allclose(basis.evaluate(tau)[0], mean_samples, atol=2e-3)
    # unit L2 norm of every principal function
    fine = np.linspace(0, 1, 4001)
    vals = basis.evaluate(fine)[1:]
    np.testing.assert_allclose(np.trapezoid(vals**2, fine, axis=1), 1.0, rtol=1e-3)
    save_basis(basis, tmp_path / "b.npz")
    np.testing.assert_allclose(load_basis(tmp_path / "b.npz").coefficients, basis.coefficients)
    with pytest.raises(SkillError):
        extract_basis(data[:3])


def test_solver_rejects_a_nonpositive_duration() -> None:
    with pytest.raises(SkillError):
        solve_axis(load_basis(), BoundaryState(0.0), BoundaryState(1.0), 0.0)


def test_servo_rate_pose_lookup_matches_the_exact_plan() -> None:
    T1 = np.eye(4)
    T1[:3, 3] = [0.3, -0.2, 0.25]
    plan = HumanLikePlanner().plan(np.eye(4), T1, 2.0)
    for t in np.linspace(0.0, 2.0, 37):
        np.testing.assert_allclose(plan.pose_at(t), plan.sample(t).pose, atol=1e-6)
    np.testing.assert_allclose(plan.pose_at(2.0)[:3, 3], T1[:3, 3], atol=1e-9)
