"""System B on the dual_panda scene: human-like reach, hybrid squeeze with the momentum
observer as the force sensor, lift of the 0.78 kg box, and rho_frc letting go 10 cm away.

One scenario (module fixture) ticks the leaves (reach_contacts, hybrid_squeeze,
hybrid_move_object) on the real MuJoCo world, the controllers running on each arm's 1 kHz
torque loop; the perception role is played by writing the box's face contacts to
``/box/contacts``. The tests check what it recorded.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours.control.common import installed_hybrid
from behaviours.control.hybrid_move_object import HybridMoveObject, HybridMoveObjectParams
from behaviours.control.hybrid_squeeze import HybridSqueeze, HybridSqueezeParams
from behaviours.control.reach_contacts import ReachContacts, ReachContactsParams
from drivers.scenes import build_world
from tests.behaviours.control.harness import Harness, set_key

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


@dataclass(frozen=True)
class Contact:
    """What the point-cloud leaf writes per arm on ``/box/contacts`` (perception's role)."""

    point_world: np.ndarray
    normal_world: np.ndarray


@pytest.fixture(scope="module")
def scenario():
    py_trees.blackboard.Blackboard.clear()
    world = build_world("dual_panda", 1, {"randomize": False})
    h = Harness(world)
    robot = world.robot
    T_box = world.object_pose("box")
    half_y = 0.42 / 2  # nominal box extent between the tips
    set_key(
        "/box/contacts",
        {
            side: Contact(
                T_box[:3, 3] + np.array([0.0, sgn * half_y, 0.0]), np.array([0, -sgn, 0.0])
            )
            for side, sgn in SIDES
        },
    )
    out: dict = {}
    reach = ReachContacts("reach", ReachContactsParams(standoff_m=0.08, duration_s=2.5))
    squeeze = HybridSqueeze("squeeze", HybridSqueezeParams(force_n=10.0, settle_s=0.5))
    lift = HybridMoveObject("lift", HybridMoveObjectParams(displacement_m=(0.0, 0.0, 0.10)))
    h.setup(reach, squeeze, lift)
    out["reach"] = h.run([reach], 5.0, until=lambda st: st[0] is not Status.RUNNING)
    out["squeeze"] = h.run([squeeze], 5.0, until=lambda st: st[0] is not Status.RUNNING)
    ctls = {s: installed_hybrid(robot.arms[s]) for s, _ in SIDES}
    h.run([], 1.0)  # static push: both tips pressing, the box resting on the table
    out["observer_n"] = {s: ctls[s].status.contact_force_n for s in ctls}
    out["mujoco_n"] = {s: mujoco_tip_force_n(world, s) for s in ctls}
    out["rho"] = {s: (ctls[s].status.rho_imp, ctls[s].status.rho_frc) for s in ctls}
    z0 = world.object_pose("box")[2, 3]
    out["lift"] = h.run([lift], 4.0, until=lambda st: st[0] is not Status.RUNNING)
    box_z: list[float] = []
    h.run([], 1.0, each=lambda _: box_z.append(world.object_pose("box")[2, 3] - z0))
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
    py_trees.blackboard.Blackboard.clear()


def test_human_like_reach_arrives_at_the_pre_contact_poses(scenario) -> None:
    assert scenario["reach"] == [Status.SUCCESS]


def test_hybrid_control_squeezes_at_f_d_10_n_with_the_stiffness_faded_out(scenario) -> None:
    assert scenario["squeeze"] == [Status.SUCCESS]
    for side, f in scenario["observer_n"].items():
        assert abs(f - 10.0) < 1.0, side
        rho_imp, rho_frc = scenario["rho"][side]
        assert rho_imp < 0.2 and rho_frc > 0.9


def test_observer_force_is_within_1_n_of_mujocos_contact_force_in_a_static_push(scenario) -> None:
    for side, f in scenario["observer_n"].items():
        assert abs(f - scenario["mujoco_n"][side]) < 1.0, (side, f, scenario["mujoco_n"][side])


def test_hybrid_control_holds_the_0_78_kg_box_lifted_by_10_cm(scenario) -> None:
    assert scenario["lift"] == [Status.SUCCESS]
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
