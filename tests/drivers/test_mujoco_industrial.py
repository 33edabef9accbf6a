"""System A's controller emulation: dead time, first-order lag, rate limit of position commands."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.mujoco.industrial import DeadTimeLagGenerator
from drivers.scenes import build_world


def test_generator_delays_a_step_by_the_dead_time_then_lags_it() -> None:
    dt, dead, tau = 0.002, 0.12, 0.03
    gen = DeadTimeLagGenerator(np.zeros(1), dt, dead, tau, np.array([100.0]))
    out = np.array([gen.step(np.ones(1))[0] for _ in range(200)])
    first = int(np.flatnonzero(out > 0)[0])
    assert first * dt == pytest.approx(
        dead, abs=1e-9
    )  # the step reaches the output after 60 periods
    # one time constant after the dead time the lag has covered 1 - 1/e of the step
    assert out[first - 1 + round(tau / dt)] == pytest.approx(1 - np.exp(-1), abs=1e-9)


def test_generator_limits_the_reference_velocity() -> None:
    gen = DeadTimeLagGenerator(np.zeros(1), 0.002, 0.0, 0.0, np.array([0.5]))
    out = np.array([gen.step(np.ones(1))[0] for _ in range(10)])
    np.testing.assert_allclose(np.diff(out), 0.5 * 0.002)


@pytest.mark.parametrize("dead_time_s", [0.10, 0.15])
def test_simulated_joint_starts_moving_one_dead_time_after_a_step_command(
    dead_time_s: float,
) -> None:
    options = {"dead_time_s": dead_time_s, "lag_time_constant_s": 0.02}
    with build_world("torso_dual_arm", seed=0, options=options) as world:
        torso = world.robot.arms["torso"]
        world.advance(0.1)
        t0 = world.now_s()
        q0 = torso.state().q[0]
        torso.command_position(np.array([q0 + 0.05]))
        moved_at = None
        for _ in range(150):
            world.advance(0.002)
            if abs(torso.state().q[0] - q0) > 1e-4:
                moved_at = world.now_s() - t0
                break
        assert moved_at is not None
        # the reference changes at the dead time; the stiff servo follows within a few ms
        assert dead_time_s <= moved_at <= dead_time_s + 0.012
        world.advance(0.5)
        assert torso.state().q[0] == pytest.approx(q0 + 0.05, abs=1e-3)
