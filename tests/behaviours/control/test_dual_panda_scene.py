"""System B skills on the dual_panda scene: human-like reach, hybrid squeeze with the momentum
observer as the force sensor, lift of the 0.78 kg box, and rho_frc letting go 10 cm away.

One scenario (module fixture) runs the skills on the real MuJoCo world, installed on each arm's
1 kHz torque loop exactly as the leaves install them; the tests check what it recorded.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from drivers.scenes import build_world
from skills.control.alignment import minimal_rotation
from skills.control.hybrid import HybridForceImpedance, HybridParams
from skills.control.tracking import PlannedTargets
from skills.planning.human_like import HumanLikePlanner

TIP_RADIUS_M = 0.03  # drivers.descriptions.panda.TIP_RADIUS_M: the apex is the point of interest
SIDES = (("left", 1.0), ("right", -1.0))


def mujoco_tip_force_n(world, side: str) -> float:
    """Normal force of MuJoCo's contacts between one tip and the box [N]."""
    m, d = world.model, world.data
    box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "box")
    tip_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{side}_tip_link")
    f6 = np.zeros(6)
    total = 0.0
    for i in range(d.ncon):
        c = d.contact[i]
        other = c.geom2 if c.geom1 == box else c.geom1 if c.geom2 == box else -1
        if other >= 0 and m.geom_bodyid[other] == tip_body:
            mujoco.mj_contactForce(m, d, i, f6)
            total += abs(f6[0])
    return total


@pytest.fixture(scope="module")
def scenario():
    world = build_world("dual_panda", 1, {"randomize": False})
    robot = world.robot
    T_box = world.object_pose("box")
    half_y = 0.42 / 2  # nominal box extent between the tips
    planner = HumanLikePlanner()
    ctls: dict[str, HybridForceImpedance] = {}
    contacts: dict[str, np.ndarray] = {}
    for side, sgn in SIDES:
        arm = robot.arms[side]
        ctl = HybridForceImpedance(
            robot.model.reduced(arm.joint_names),
            arm.joint_names,
            arm.frames["tip"],
            HybridParams(gravity_compensation=False, tip_offset_m=(0.0, 0.0, TIP_RADIUS_M)),
        )
        ctl.set_force(10.0, enabled=False)
        T0 = ctl.point_pose(arm.state().q)
        z = np.array([0.0, -sgn, 0.0])  # into the box face
        Tc = np.eye(4)
        Tc[:3, :3] = minimal_rotation(T0[:3, 2], z) @ T0[:3, :3]
        Tc[:3, 3] = T_box[:3, 3] + np.array([0.0, sgn * half_y, 0.0])
        T_pre = Tc.copy()
        T_pre[:3, 3] -= 0.08 * z
        plan = planner.plan(T0, T_pre, 2.5)
        arm.install(PlannedTargets(ctl, lambda Ts, c=ctl: c.set_target(Ts[0]), [plan.pose_at], 2.5))
        ctls[side], contacts[side] = ctl, Tc
    out: dict = {}
    world.advance(3.0)
    out["reach_error_m"] = {s: ctls[s].status.position_error_m for s in ctls}
    for side, _ in SIDES:
        ctls[side].set_force(10.0, enabled=True)
        ctls[side].set_target(contacts[side])
        robot.arms[side].install(ctls[side])
    world.advance(2.5)
    out["observer_n"] = {s: ctls[s].status.contact_force_n for s in ctls}
    out["mujoco_n"] = {s: mujoco_tip_force_n(world, s) for s in ctls}
    out["rho"] = {s: (ctls[s].status.rho_imp, ctls[s].status.rho_frc) for s in ctls}
    z0 = world.object_pose("box")[2, 3]
    lifted = {s: ctls[s].target for s in ctls}
    for k in range(200):
        for s in ctls:
            T = lifted[s].copy()
            T[2, 3] += 0.1 * min(1.0, (k + 1) / 150)
            ctls[s].set_target(T)
        world.advance(0.01)
    box_z = []
    for _ in range(100):
        world.advance(0.01)
        box_z.append(world.object_pose("box")[2, 3] - z0)
    out["box_rise_m"] = np.array(box_z)
    out["lift_force_n"] = {s: ctls[s].status.contact_force_n for s in ctls}
    T_away = ctls["left"].target
    ctls["left"].set_contact(T_away[:3, 3])  # the face point the tip pushes on
    T_away[:3, 3] -= 0.10 * T_away[:3, 2]  # pull the left tip 10 cm back off the face
    ctls["left"].set_target(T_away)
    world.advance(1.5)
    st = ctls["left"].status
    out["away"] = (st.contact_distance_m, st.rho_frc, st.force_command_n)
    out["warnings"] = world.warnings()
    yield out
    world.close()


def test_human_like_reach_arrives_at_the_pre_contact_poses(scenario) -> None:
    assert max(scenario["reach_error_m"].values()) < 0.005


def test_hybrid_control_squeezes_at_f_d_10_n_with_the_stiffness_faded_out(scenario) -> None:
    for side, f in scenario["observer_n"].items():
        assert abs(f - 10.0) < 1.0, side
        rho_imp, rho_frc = scenario["rho"][side]
        assert rho_imp < 0.2 and rho_frc > 0.9


def test_observer_force_is_within_1_n_of_mujocos_contact_force_in_a_static_push(scenario) -> None:
    for side, f in scenario["observer_n"].items():
        assert abs(f - scenario["mujoco_n"][side]) < 1.0, (side, f, scenario["mujoco_n"][side])


def test_hybrid_control_holds_the_0_78_kg_box_lifted_by_10_cm(scenario) -> None:
    rise = scenario["box_rise_m"]
    assert rise.min() > 0.08  # lifted and not slipping out during the last second
    assert np.ptp(rise) < 0.01
    for f in scenario["lift_force_n"].values():
        assert 8.0 < f < 14.0


def test_rho_frc_disables_force_control_when_the_tip_is_moved_10_cm_away(scenario) -> None:
    distance_m, rho_frc, force_command_n = scenario["away"]
    assert distance_m > 0.09  # the tip followed its target 10 cm back off the box
    assert rho_frc == 0.0 and force_command_n == 0.0
    assert not scenario["warnings"]
