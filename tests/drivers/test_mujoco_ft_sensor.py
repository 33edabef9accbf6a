"""Wrist F/T sensors read the environment's wrench, hand weight compensated, in world axes."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.mujoco.scenes import HANGING_MASS_DROP_M
from drivers.scenes import build_world

G = 9.81


@pytest.mark.parametrize(("arm", "mass_kg"), [("left", 2.0), ("right", 0.5)])
def test_ft_sensor_reads_a_hanging_mass_within_2_percent(arm: str, mass_kg: float) -> None:
    options = {"hanging_mass_kg": mass_kg, "hanging_mass_arm": arm}
    with build_world("torso_dual_arm", seed=0, options=options) as world:
        world.advance(1.0)
        w = world.robot.arms[arm].wrench()
        assert w is not None
        weight = mass_kg * G
        assert w[2] == pytest.approx(-weight, rel=0.02)
        assert np.linalg.norm(w[:2]) < 0.02 * weight
        # The weight hangs at the gripper frame: torque = r x F about the sensor origin.
        r = (
            world.robot.arms[arm].frame_pose(f"{arm}_gripper")[:3, 3]
            - world.robot.arms[arm].frame_pose(f"{arm}_ft")[:3, 3]
        )
        np.testing.assert_allclose(
            w[3:], np.cross(r, [0.0, 0.0, -weight]), atol=0.02 * weight * 0.2
        )
        other = world.robot.arms["right" if arm == "left" else "left"].wrench()
        assert other is not None and np.linalg.norm(other) < 0.05
        assert world.object_pose("calibration_mass")[2, 3] == pytest.approx(
            world.robot.arms[arm].frame_pose(f"{arm}_gripper")[2, 3] - HANGING_MASS_DROP_M, abs=2e-3
        )


def test_ft_sensor_reads_zero_when_the_hand_touches_nothing() -> None:
    with build_world("torso_dual_arm", seed=0) as world:
        world.advance(0.5)
        for arm in ("left", "right"):
            w = world.robot.arms[arm].wrench()
            assert w is not None and np.linalg.norm(w) < 0.05


def test_robots_without_sensors_report_no_wrench() -> None:
    with build_world("dual_panda", seed=0) as world:
        assert world.robot.arms["left"].wrench() is None


def test_a_group_with_two_sensors_reports_the_larger_wrench() -> None:
    with build_world("torso_dual_arm", seed=0, options={"hanging_mass_kg": 1.0}) as world:
        world.advance(0.5)
        both = world.robot.arms["both"]
        assert set(both.wrenches()) == {"left_ft", "right_ft"}
        np.testing.assert_allclose(both.wrench(), world.robot.arms["left"].wrench())


def test_the_float_read_equals_the_matrix_formula_of_tool_compensation() -> None:
    """``read`` on floats is ``f = -R f_s - m g``, ``t = -R t_s - (R c) x m g`` as matrices."""
    with build_world("torso_dual_arm", seed=0, options={"hanging_mass_kg": 1.0}) as world:
        world.advance(0.3)
        model, data = world.model, world.data
        for name in ("left_ft", "right_ft"):
            sensor = world.io._sensors[name]
            site = sensor._site
            R = data.site_xmat[site].reshape(3, 3)
            body = int(model.site_bodyid[site])
            c = np.array(sensor._com_in_site)  # the hand's centre of mass in the site frame
            weight = float(model.body_subtreemass[body]) * model.opt.gravity
            f_s = data.sensor(f"{name}_force").data
            t_s = data.sensor(f"{name}_torque").data
            expected = np.r_[-(R @ f_s) - weight, -(R @ t_s) - np.cross(R @ c, weight)]
            np.testing.assert_allclose(sensor.read(), expected, rtol=0, atol=1e-9)
